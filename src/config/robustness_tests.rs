//! Property tests of the parsers on seeded random input (our ChaCha8 streams, so a failure
//! reproduces from its case number): arbitrary input never panics, and what parses
//! round-trips.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::units::parse_unit;
use crate::config::{LoadOptions, parse};
use crate::stochastic::model::Model;

/// A random string of `tokens`.
fn random_text(rng: &mut ChaCha8Rng, tokens: &[&str], max_len: usize) -> String {
    let n = rng.random_range(0..=max_len);
    (0..n)
        .map(|_| tokens[rng.random_range(0..tokens.len())])
        .collect()
}

#[test]
fn model_strings_never_panic_and_round_trip() {
    let tokens = [
        "WN", "QN", "RW", "DR", "GM", "AR1", "AR", "2", "3", "6", "*", "+", " ", "x", "gm", "-",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut parsed = 0;
    for case in 0..20_000 {
        let s = random_text(&mut rng, &tokens, 12);
        if let Ok(m) = Model::parse(&s) {
            parsed += 1;
            // The canonical string parses back to the same model.
            assert_eq!(Model::parse(&m.to_string()), Ok(m), "case {case}: {s:?}");
        }
    }
    // The generator reaches valid models too, not only errors.
    assert!(parsed > 500, "{parsed}");
}

#[test]
fn unit_strings_never_panic_and_scale_consistently() {
    let tokens = [
        "deg", "rad", "m", "s", "h", "g", "mg", "/", "√", "^", "1.5", "2", "0.5", "(", ")", " ",
        "·", "*", "-", "µ", "Hz",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let mut parsed = 0;
    for _ in 0..20_000 {
        let s = random_text(&mut rng, &tokens, 8);
        if let Ok(u) = parse_unit(&s) {
            parsed += 1;
            assert!(
                u.factor.is_finite() && u.factor > 0.0,
                "{s:?}: {}",
                u.factor
            );
        }
    }
    assert!(parsed > 100, "{parsed}");
}

/// The shipped pipelines that need no data files.
const NO_DATA: [&str; 2] = [
    include_str!("../../pipelines/demo.toml"),
    include_str!("../../pipelines/nav-sim.toml"),
];

#[test]
fn mutated_pipelines_never_panic() {
    let inserts = [
        "=", "[", "]", "\"", "{", "}", ",", "\n", "x", "1e309", "-1", "#", "deg",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(47);
    let dir = std::path::Path::new(".");
    for case in 0..1_500 {
        let base = NO_DATA[case % NO_DATA.len()];
        let mut text: Vec<char> = base.chars().collect();
        for _ in 0..rng.random_range(1..4) {
            let at = rng.random_range(0..text.len());
            match rng.random_range(0..3) {
                0 => {
                    text.remove(at);
                }
                1 => {
                    let ins = inserts[rng.random_range(0..inserts.len())];
                    for (k, c) in ins.chars().enumerate() {
                        text.insert(at + k, c);
                    }
                }
                _ => text.truncate(at),
            }
        }
        let text: String = text.into_iter().collect();
        // Either a pipeline or located diagnostics; never a panic.
        let _ = parse(&text, "fuzz.toml", dir, &LoadOptions::default());
    }
}

#[test]
fn valid_pipelines_round_trip_through_toml() {
    let dir = std::path::Path::new(".");
    for text in NO_DATA {
        let first = parse(text, "p.toml", dir, &LoadOptions::default()).unwrap();
        // Re-serialised (comments and layout gone), the same document validates to the same
        // pipeline.
        let table: toml::Table = text.parse().unwrap();
        let again = toml::to_string(&table).unwrap();
        let mut second = parse(&again, "p.toml", dir, &LoadOptions::default()).unwrap();
        second.source_blake3.clone_from(&first.source_blake3);
        assert_eq!(format!("{first:?}"), format!("{second:?}"));
    }
}
