//! Navigation end to end: the simulated study (`pipelines/nav-sim.toml`), the real data sets
//! with a truth (NaveGo) and with an RTK reference (drive0708), and a diverging filter.

use crate::support::{
    csv_col as col, csv_rows as csv, driftlab, repo, run_pipeline, run_pipeline_with, shared_data,
    texts,
};

#[test]
fn nav_sim_writes_table_6_the_solutions_and_the_drift_curves_of_both_variants() {
    let (s, out) = run_pipeline("nav-sim.toml");
    let dir = out.path().join("mems/navigation");
    for (variant, states) in [("standard", 15), ("extended", 39)] {
        let o = csv(&dir.join(variant).join("outages.csv"));
        assert_eq!(o.len(), 4, "three outages + header");
        assert_eq!(o[0].len(), 14);
        assert_eq!(col(&o, "length_s"), vec![60.0, 60.0, 60.0]);
        let v = s["navigation"][0]["variants"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["name"] == variant)
            .unwrap();
        assert_eq!(v["states"], states);
        let nees_in_band = v["consistency_outages"]["share_nees_in_band"]
            .as_f64()
            .unwrap();
        eprintln!(
            "{variant}: position NEES inside its 95 % band on {nees_in_band} of the outage epochs"
        );
        if variant == "extended" {
            // Given the true model the filter's covariance is honest during the outages.
            assert!(nees_in_band > 0.9, "{nees_in_band}");
        } else {
            // The policy for an ACF without correlation is applied and said (the simulated
            // gyros' GM terms are too weak against their white noise for the ACF).
            let notes = v["notes"].as_array().unwrap();
            assert!(
                notes
                    .iter()
                    .any(|n| n.as_str().unwrap().contains("the first-order GM from")),
                "{notes:?}"
            );
        }
        // The drift curve starts at the outage start and grows to the outages' maximum: its
        // last max equals the largest per-outage end error, at most the largest maximum.
        let drift = csv(&dir.join(variant).join("drift.csv"));
        let t = col(&drift, "time_since_outage_start_s");
        assert!(t[0] <= 1.0 && (t[t.len() - 1] - 60.0).abs() <= 1.0, "{t:?}");
        let max_curve = col(&drift, "max_horizontal_m")
            .into_iter()
            .fold(0.0, f64::max);
        let max_outage = col(&o, "max_horizontal_m").into_iter().fold(0.0, f64::max);
        assert!(
            max_curve <= max_outage * (1.0 + 1e-9),
            "{max_curve} vs {max_outage}"
        );
        assert!(max_curve >= 0.5 * max_outage, "{max_curve} vs {max_outage}");
        let sol = csv(&dir.join(variant).join("solution.csv"));
        // 21 navigation columns and one per sensor state.
        assert_eq!(sol[0].len(), 21 + states - 9);
    }
    // The report's navigation section holds the same Table 6 and the drift figure.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap())
            .unwrap();
    let nav = report["sections"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["id"] == "navigation")
        .expect("a navigation section");
    let blocks = nav["blocks"].as_array().unwrap();
    let t6 = blocks.iter().find(|b| b["kind"] == "table").unwrap();
    assert!(t6["caption"].as_str().unwrap().contains("Table 6"));
    // Three outages and four summary rows; a variant column per filter.
    assert_eq!(t6["rows"].as_array().unwrap().len(), 3 + 4);
    assert!(
        blocks
            .iter()
            .any(|b| b["kind"] == "figure" && b["svg"].as_str().unwrap().starts_with("<svg"))
    );
    let html = std::fs::read_to_string(out.path().join("report.html")).unwrap();
    assert!(html.contains("Navigation through GNSS outages"));
    let table = csv(&dir.join("navigation.csv"));
    assert_eq!(
        table[0][4..],
        ["extended_max_horizontal_m", "standard_max_horizontal_m"]
    );
    // Three outages, RMS, mean, max and % of distance.
    assert_eq!(table.len(), 1 + 3 + 4);
    // One seed compares nothing (the study below does); the table is finite and its RMS row
    // is the RMS of the three maxima.
    for name in ["extended_max_horizontal_m", "standard_max_horizontal_m"] {
        let m = col(&table[..4], name);
        let rms = col(&[table[0].clone(), table[4].clone()], name)[0];
        let expect = (m.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        assert!(
            (rms - expect).abs() <= 1e-2 * expect,
            "{name}: {rms} vs {expect}"
        );
    }
    let text = std::fs::read_to_string(out.path().join("summary.txt")).unwrap();
    assert!(text.contains("navigation: drive `mems`"), "{text}");
    assert!(out.path().join("navigation.json").is_file());
}

#[test]
fn over_realisations_the_true_model_filter_is_consistent_and_beats_the_standard_one() {
    // nav-sim's two filters on N = 20 realisations of the drive (new IMU error paths and GNSS
    // noise each): the filter built from the true model (plus turn-on bias states) must be
    // consistent — position ANEES over the outage epochs inside its 95 % χ² band for
    // 20 × 3 dof — and its mean RMS of the per-outage maxima below the standard filter's
    // with the whole 95 % bootstrap interval of the ratio below 1.
    let (s, out) = run_pipeline_with("nav-sim.toml", &["study.realisations=20", "study.seed=500"]);
    let study = &s["studies"][0];
    assert_eq!(study["realisations"], 20);
    let consistency = study["consistency"].as_array().unwrap();
    let extended = consistency
        .iter()
        .find(|c| c["variant"] == "extended")
        .unwrap();
    let (a, lo, hi) = (
        extended["anees"]["overall"].as_f64().unwrap(),
        extended["anees"]["band"][0].as_f64().unwrap(),
        extended["anees"]["band"][1].as_f64().unwrap(),
    );
    eprintln!("extended: ANEES {a:.2}, band [{lo:.2}, {hi:.2}]");
    assert!((lo..=hi).contains(&a), "ANEES {a} outside [{lo}, {hi}]");
    let pair = study["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["outage"] == "all")
        .unwrap();
    assert_eq!(
        (pair["variant_a"].as_str(), pair["variant_b"].as_str()),
        (Some("extended"), Some("standard"))
    );
    let c = &pair["comparison"];
    let (r, r_lo, r_hi) = (
        c["ratio_of_means"].as_f64().unwrap(),
        c["ratio_ci_low"].as_f64().unwrap(),
        c["ratio_ci_high"].as_f64().unwrap(),
    );
    eprintln!(
        "extended/standard mean RMS ratio {r:.3} [{r_lo:.3}, {r_hi:.3}] over 20 realisations"
    );
    assert!(r_lo <= r && r <= r_hi && r_hi < 1.0, "{r} [{r_lo}, {r_hi}]");
    // The tables and the report's Table 6 over the realisations.
    let rows = csv(&out.path().join("mems/navigation/study.csv"));
    assert_eq!(
        rows.len(),
        1 + 4 * 2,
        "three outages and the RMS, two variants"
    );
    for row in &rows[1..] {
        let [mean, median, p05, p95] = [3, 4, 5, 6].map(|i| row[i].parse::<f64>().unwrap());
        assert!(
            p05 <= median && median <= p95 && p05 <= mean && mean <= p95,
            "{row:?}"
        );
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap())
            .unwrap();
    let captions: Vec<&str> = report["sections"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["blocks"].as_array().unwrap())
        .filter_map(|b| b["caption"].as_str())
        .collect();
    assert!(
        captions.iter().any(|c| c.contains("over 20 realisations")),
        "{captions:?}"
    );
    assert!(
        captions
            .iter()
            .any(|c| c.contains("one realisation of the simulated drive")),
        "{captions:?}"
    );
}

#[test]
fn navego_turn_on_bias_states_keep_both_imus_near_the_truth() {
    if shared_data("navego_turn_on_bias_states_keep_both_imus_near_the_truth").is_none() {
        return;
    }
    let (_, out) = run_pipeline("navego-synth-adis.toml");
    let max_h = |unit: &str, variant: &str| {
        let o = csv(&out
            .path()
            .join(unit)
            .join("navigation")
            .join(variant)
            .join("outages.csv"));
        assert_eq!(o.len(), 3, "{unit} {variant}: two outages");
        let h = col(&o, "max_horizontal_m");
        eprintln!(
            "navego {unit} {variant}: max horizontal {h:?} m, max 3D {:?} m",
            col(&o, "max_3d_m")
        );
        h
    };
    for unit in ["adis16405", "adis16488"] {
        let ext = max_h(unit, "extended");
        let std = max_h(unit, "standard");
        for (e, s) in ext.iter().zip(&std) {
            // 30 s unaided after estimating biases of up to 3 deg/s and 50 mg: a residual
            // accelerometer error of 10 mg alone gives ½ · 0.098 m/s² · (30 s)² = 44 m; 100 m
            // leaves room for tilt and heading errors and catches a filter that lost the
            // vehicle.
            assert!(e.is_finite() && *e < 100.0, "{unit} extended: {e} m");
            // Without turn-on bias states the static biases stay in the solution.
            assert!(
                s.is_finite() && s > e,
                "{unit}: standard {s} m vs extended {e} m"
            );
        }
    }
    assert!(out.path().join("report.html").is_file());
    assert!(out.path().join("report.pdf").is_file());
}

#[test]
fn drive0708_publisher_outages_against_the_rtk_reference() {
    if shared_data("drive0708_publisher_outages_against_the_rtk_reference").is_none() {
        return;
    }
    let (s, out) = run_pipeline("drive0708.toml");
    let windows = s["navigation"][0]["windows"].as_array().unwrap();
    // 15 s outages every 45 s from 40 s after the start, ending by 30 s before the end of
    // the ≈ 548 s drive: starts at 40, 85, …, 490 s → 11 outages.
    assert_eq!(windows.len(), 11);
    for variant in ["standard", "extended"] {
        let o = csv(&out
            .path()
            .join("car/navigation")
            .join(variant)
            .join("outages.csv"));
        assert_eq!(o.len(), 12, "{variant}");
        let h = col(&o, "max_horizontal_m");
        eprintln!("drive0708 {variant}: max horizontal per outage {h:?} m");
        assert!(h.iter().all(|x| x.is_finite() && *x > 0.0), "{h:?}");
    }
    assert!(out.path().join("report.html").is_file());
    assert!(out.path().join("report.pdf").is_file());
}

#[test]
fn a_diverging_filter_names_the_epoch_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sim = std::fs::read_to_string(repo().join("pipelines/nav-sim.toml")).unwrap();
    // An absurd start: 1e300 m/s north.
    let bad = sim.replace(
        "lever_arm_m = [0.4, -0.2, -1.1]   # GNSS antenna in body FRD [m]",
        "lever_arm_m = [0.4, -0.2, -1.1]\ninitial = { time_s = 0.0, position = [30.528, 114.356, 22.0], velocity_ned_m_s = [1e300, 0.0, 0.0], rpy_deg = [0.0, 0.0, 30.0] }",
    );
    assert_ne!(bad, sim);
    std::fs::write(dir.path().join("p.toml"), bad).unwrap();
    let o = driftlab(dir.path(), &["run", "p.toml", "-o", "out"]);
    let (stdout, err) = texts(&o);
    assert_eq!(o.status.code(), Some(5), "{stdout}{err}");
    assert!(err.contains("diverged at IMU epoch"), "{err}");
    assert!(!dir.path().join("out/mems/navigation").exists());
    assert!(!dir.path().join("out/summary.json").exists());
}

#[test]
fn scale_factor_states_are_added_from_the_pipeline() {
    // nav-sim's extended filter (39 states) with gyro and accel scale factors: 6 more states,
    // each in the solution with its σ in ppm.
    let out = tempfile::tempdir().unwrap();
    let o = driftlab(
        repo(),
        &[
            "run",
            "pipelines/nav-sim.toml",
            "-o",
            out.path().to_str().unwrap(),
            "--set",
            "filter.extended.scale_factor={ gyro_ppm = 1000, accel_ppm = 500 }",
        ],
    );
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    assert!(stdout.contains("filter `extended`: 45 states"), "{stdout}");
    let sol = csv(&out.path().join("mems/navigation/extended/solution.csv"));
    assert_eq!(sol[0].len(), 21 + 45 - 9);
    // A non-positive σ is refused where it is written.
    let o = driftlab(
        repo(),
        &[
            "check",
            "pipelines/nav-sim.toml",
            "--set",
            "filter.extended.scale_factor={ gyro_ppm = -1 }",
        ],
    );
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("a scale-factor σ [ppm] must be a positive number"),
        "{err}"
    );
}

#[test]
fn adis16405_models_with_the_real_noise_of_another_replicate() {
    // The paper's Table 6 experiment with real ADIS16405 noise (imu1) and models from imu2.
    if shared_data("adis16405_models_with_the_real_noise_of_another_replicate").is_none() {
        return;
    }
    let (s, out) = run_pipeline("adis16405-nav.toml");
    let drive = &s["navigation"][0];
    assert_eq!(drive["drive"], "imu1");
    let variants = drive["variants"].as_array().unwrap();
    assert_eq!(variants.len(), 2);
    let table = csv(&out.path().join("imu1/navigation/navigation.csv"));
    assert_eq!(
        table.len(),
        1 + 4 + 4,
        "four outages, then rms, mean, max, %"
    );
    for name in ["extended_max_horizontal_m", "standard_max_horizontal_m"] {
        let maxima = col(&table[..5], name);
        eprintln!("{name}: {maxima:?} m");
        // Finite and physically sane for a MEMS IMU: 60 s unaided at 0.5 deg/s turn-on bias
        // and 20 mg is below half a kilometre.
        assert!(
            maxima
                .iter()
                .all(|m| m.is_finite() && *m > 0.0 && *m < 500.0),
            "{maxima:?}"
        );
    }
    // Reported whichever way it goes (see the README): the RMS of each variant.
    let rms = &table[5];
    assert_eq!(rms[0], "rms");
    eprintln!(
        "RMS of the maxima: extended {} m, standard {} m",
        rms[4], rms[5]
    );
    assert!(out.path().join("report.html").is_file());
}
