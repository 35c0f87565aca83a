//! The paper's experiment (`pipelines/paper.toml`) at full scale: a 4 h, 100 Hz static log of
//! a simulated 3GM+WN+RW MEMS IMU ranked over `paper-44` by the WIC, and a 30-minute drive
//! with a 200 Hz IMU and three GNSS outages through the 15-state ACF filter and the filter
//! built from the selected model, and its study at 20 realisations (the shipped 50 take
//! about 2 CPU-minutes). It runs in every `cargo test`.

use std::path::Path;

use crate::support::{csv_col, csv_rows, run_pipeline_with};

const DEG_PER_SQRT_H: f64 = std::f64::consts::PI / 180.0 / 60.0;

/// The pipeline's true white-noise density N [rad/√s, m/s/√s] and GM correlation times
/// [s] per axis (x and y from the sensor-wide tables, z from its own).
const TRUTH: [(&str, f64, [f64; 3]); 6] = [
    ("gyro_x", 0.15 * DEG_PER_SQRT_H, [0.3, 20.0, 400.0]),
    ("gyro_y", 0.15 * DEG_PER_SQRT_H, [0.3, 20.0, 400.0]),
    ("gyro_z", 0.18 * DEG_PER_SQRT_H, [0.3, 25.0, 500.0]),
    ("accel_x", 0.03 / 60.0, [0.3, 20.0, 400.0]),
    ("accel_y", 0.03 / 60.0, [0.3, 20.0, 400.0]),
    ("accel_z", 0.04 / 60.0, [0.3, 25.0, 500.0]),
];

/// What a run of `paper.toml` (any size) must show.
fn check(s: &serde_json::Value, out: &Path) {
    let unit = out.join("spatial-sim");
    // The WIC choice per axis: a structure with three Gauss–Markov terms on most axes.
    let ranking = csv_rows(&unit.join("ranking.csv"));
    let head = &ranking[0];
    let at = |name: &str| head.iter().position(|h| h == name).unwrap();
    let chosen: Vec<(&str, &str)> = ranking[1..]
        .iter()
        .filter(|r| r[at("selected_for_axis")] == "true")
        .map(|r| (r[at("channel")].as_str(), r[at("model")].as_str()))
        .collect();
    eprintln!("WIC choice per axis: {chosen:?}");
    assert_eq!(chosen.len(), 6);
    let three_gm = chosen.iter().filter(|(_, m)| m.starts_with("3GM")).count();
    assert!(three_gm >= 4, "{chosen:?}");
    // The parameters of the structure chosen per sensor type, near the truth.
    let params = csv_rows(&unit.join("selected_model.csv"));
    let col = |name: &str| params[0].iter().position(|h| h == name).unwrap();
    let values = |channel: &str, symbol: &str| -> Vec<f64> {
        params[1..]
            .iter()
            .filter(|r| r[col("channel")] == channel && r[col("symbol")] == symbol)
            .map(|r| r[col("value_si")].parse().unwrap())
            .collect()
    };
    for (channel, n, tau) in TRUTH {
        let got = values(channel, "N");
        let mut taus = values(channel, "τ_c");
        taus.sort_by(f64::total_cmp);
        eprintln!("{channel}: N {got:?} (truth {n:e}), τ_c {taus:?} s (truth {tau:?})");
        // 1.44e6 samples pin the white noise down to well under 1 % where the structure
        // chosen for the sensor type has one (a structure with a fourth, fast GM absorbs it).
        assert!(got.len() <= 1, "{channel}: at most one white noise");
        if let Some(got) = got.first() {
            assert!((got / n - 1.0).abs() < 0.02, "{channel}: N {got} vs {n}");
        }
        // Where three GMs are selected, each correlation time within a factor of 2 (the
        // slow one is seen by the last few octaves only, about 20 blocks of its length).
        if taus.len() == 3 {
            for (t, truth) in taus.iter().zip(tau) {
                assert!(t / truth > 0.5 && t / truth < 2.0, "{channel}: τ {taus:?}");
            }
        }
    }
    // The drive: 200 Hz IMU while the models come from the 100 Hz static log.
    let drive = &s["navigation"][0];
    let states: Vec<(String, u64)> = drive["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                v["name"].as_str().unwrap().to_owned(),
                v["states"].as_u64().unwrap(),
            )
        })
        .collect();
    eprintln!("states: {states:?}");
    assert!(states.contains(&("standard".to_owned(), 15)), "{states:?}");
    // The extended filter is built from the structure chosen per sensor type, fitted per
    // axis: per channel one state per GM and per non-zero RW, two per non-zero DR (value and
    // slope), plus the turn-on bias (3GM+WN+RW gives 39).
    let kind_at = col("kind");
    let per_channel: usize = params[1..]
        .iter()
        .filter(|r| r[col("symbol")] != "β" && r[col("symbol")] != "σ_GM")
        .map(|r| {
            let nonzero = r[col("value_si")].parse::<f64>().unwrap() != 0.0;
            match r[kind_at].as_str() {
                "GM" => 1,
                "RW" if nonzero => 1,
                "DR" if nonzero => 2,
                _ => 0,
            }
        })
        .sum::<usize>()
        + 6;
    let extended = ("extended".to_owned(), 9 + per_channel as u64);
    assert!(states.contains(&extended), "{states:?} vs {extended:?}");
    // The outage table in the paper's Table 6 shape: three outages, then rms, mean, max, %.
    let table = csv_rows(&unit.join("navigation/navigation.csv"));
    assert_eq!(table.len(), 1 + 3 + 4);
    let ext = csv_col(&table[..4], "extended_max_horizontal_m");
    let std = csv_col(&table[..4], "standard_max_horizontal_m");
    eprintln!("max horizontal per outage: extended {ext:?} m, standard {std:?} m");
    assert!(ext.iter().chain(&std).all(|m| m.is_finite() && *m > 0.0));
    // One seed compares nothing; the study does. Over its realisations the filter built
    // from the selected model is consistent (position ANEES inside its χ² band) and far
    // below the paper's own Table 2 standard filter (whole 95 % interval of the ratio of the
    // mean RMS below 0.5); against the ACF standard the interval is reported, not asserted.
    let study = &s["studies"][0];
    let n = study["realisations"].as_u64().unwrap();
    let anees = |v: &str| {
        let c = study["consistency"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["variant"] == v && c["quantity"] == "position")
            .unwrap();
        let a = &c["anees"];
        (
            a["overall"].as_f64().unwrap(),
            a["band"][0].as_f64().unwrap(),
            a["band"][1].as_f64().unwrap(),
        )
    };
    let (a, lo, hi) = anees("extended");
    eprintln!("extended: ANEES {a:.2} in [{lo:.2}, {hi:.2}] over {n} realisations");
    assert!(
        (lo..=hi).contains(&a),
        "extended ANEES {a} outside [{lo}, {hi}]"
    );
    let ratio = |x: &str, y: &str| {
        let p = study["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["outage"] == "all" && p["variant_a"] == x && p["variant_b"] == y)
            .unwrap();
        let c = &p["comparison"];
        [
            c["ratio_of_means"].as_f64().unwrap(),
            c["ratio_ci_low"].as_f64().unwrap(),
            c["ratio_ci_high"].as_f64().unwrap(),
        ]
    };
    let [r, r_lo, r_hi] = ratio("extended", "table2");
    eprintln!("extended/table2: {r:.3} [{r_lo:.3}, {r_hi:.3}]");
    assert!(r_lo <= r && r <= r_hi && r_hi < 0.5, "{r} [{r_lo}, {r_hi}]");
    let [r, r_lo, r_hi] = ratio("extended", "standard");
    eprintln!("extended/standard: {r:.3} [{r_lo:.3}, {r_hi:.3}]");
    assert!(r_lo <= r && r <= r_hi, "{r} [{r_lo}, {r_hi}]");
    assert!(out.join("report.html").is_file());
    assert!(out.join("report.pdf").is_file());
}

#[test]
fn paper_experiment_at_full_scale() {
    let (s, out) = run_pipeline_with("paper.toml", &["study.realisations=20"]);
    check(&s, out.path());
}
