//! The paper's experiment (`pipelines/paper.toml`) at full scale: a 4 h, 100 Hz static log of
//! a simulated 3GM+WN+RW MEMS IMU ranked over `paper-44` by the WIC, and a 30-minute drive
//! with a 200 Hz IMU and three GNSS outages through the 15-state ACF filter and the filter
//! built from the selected model. It takes about 16 s in release, so it runs in every
//! `cargo test` (no reduced variant is needed).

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
        // 1.44e6 samples pin the white noise down to well under 1 %.
        assert_eq!(got.len(), 1, "{channel}: one white noise");
        assert!(
            (got[0] / n - 1.0).abs() < 0.02,
            "{channel}: N {} vs {n}",
            got[0]
        );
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
    // The extended filter is built from the structure chosen per sensor type: per channel
    // one state per GM and RW, two per DR, plus the turn-on bias (3GM+WN+RW gives 39).
    let per_channel: usize = ranking[1..]
        .iter()
        .filter(|r| r[at("selected_for_sensor")] == "true")
        .map(|r| {
            let model = &r[at("model")];
            let terms: usize = model
                .split('+')
                .map(|t| match t.strip_suffix("GM") {
                    Some("") => 1,
                    Some(k) => k.parse().unwrap(),
                    None if t == "RW" => 1,
                    None if t == "DR" => 2,
                    None => 0,
                })
                .sum();
            terms + 1
        })
        .sum();
    let extended = ("extended".to_owned(), 9 + per_channel as u64);
    assert!(states.contains(&extended), "{states:?} vs {extended:?}");
    // The outage table in the paper's Table 6 shape: three outages, then rms, mean, max, %.
    let table = csv_rows(&unit.join("navigation/navigation.csv"));
    assert_eq!(table.len(), 1 + 3 + 4);
    let ext = csv_col(&table[..4], "extended_max_horizontal_m");
    let std = csv_col(&table[..4], "standard_max_horizontal_m");
    eprintln!("max horizontal per outage: extended {ext:?} m, standard {std:?} m");
    assert!(ext.iter().chain(&std).all(|m| m.is_finite() && *m > 0.0));
    // The extended filter beats the standard one over the three outages (RMS of the
    // maxima; not necessarily on each one).
    let rms = &table[4];
    assert_eq!(rms[0], "rms");
    let at = |name: &str| table[0].iter().position(|h| h == name).unwrap();
    let (e, s): (f64, f64) = (
        rms[at("extended_max_horizontal_m")].parse().unwrap(),
        rms[at("standard_max_horizontal_m")].parse().unwrap(),
    );
    eprintln!("RMS of the maxima: extended {e} m, standard {s} m");
    assert!(e < s, "extended {e} m vs standard {s} m");
    assert!(out.join("report.html").is_file());
    assert!(out.join("report.pdf").is_file());
}

#[test]
fn paper_experiment_at_full_scale() {
    let (s, out) = run_pipeline_with("paper.toml", &[]);
    check(&s, out.path());
}
