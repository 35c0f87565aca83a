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

/// A study's paired comparison over the RMS of all outages ("all"), which must be
/// `variant_a` against `variant_b`: the ratio of means and its interval.
fn overall_ratio(study: &serde_json::Value, variant_a: &str, variant_b: &str) -> (f64, f64, f64) {
    let pair = study["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["outage"] == "all")
        .unwrap();
    assert_eq!(
        (pair["variant_a"].as_str(), pair["variant_b"].as_str()),
        (Some(variant_a), Some(variant_b))
    );
    let c = &pair["comparison"];
    (
        c["ratio_of_means"].as_f64().unwrap(),
        c["ratio_ci_low"].as_f64().unwrap(),
        c["ratio_ci_high"].as_f64().unwrap(),
    )
}

#[test]
fn over_realisations_the_true_model_filter_is_consistent_and_beats_the_standard_one() {
    // nav-sim's two filters on N = 20 realisations of the drive (new IMU error paths and GNSS
    // noise each): the filter built from the true model (plus turn-on bias states) must be
    // consistent — position and attitude ANEES over the outage epochs inside their 95 % χ²
    // band for 20 × 3 dof — and its mean RMS of the per-outage maxima below the standard filter's
    // with the whole 95 % bootstrap interval of the ratio below 1.
    let (s, out) = run_pipeline_with("nav-sim.toml", &["study.realisations=20", "study.seed=500"]);
    let study = &s["studies"][0];
    assert_eq!(study["realisations"], 20);
    let consistency = study["consistency"].as_array().unwrap();
    for quantity in ["position", "attitude"] {
        let extended = consistency
            .iter()
            .find(|c| c["variant"] == "extended" && c["quantity"] == quantity)
            .unwrap();
        let (a, lo, hi) = (
            extended["anees"]["overall"].as_f64().unwrap(),
            extended["anees"]["band"][0].as_f64().unwrap(),
            extended["anees"]["band"][1].as_f64().unwrap(),
        );
        eprintln!("extended: {quantity} ANEES {a:.2}, band [{lo:.2}, {hi:.2}]");
        assert!(
            (lo..=hi).contains(&a),
            "{quantity} ANEES {a} outside [{lo}, {hi}]"
        );
    }
    let (r, r_lo, r_hi) = overall_ratio(study, "extended", "standard");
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
fn the_nhc_cuts_the_outage_error_of_a_car_that_obeys_it_and_stays_consistent() {
    // nav-nhc: the true-model filter with and without the NHC on N = 20 realisations of a
    // drive with no lateral or vertical body velocity. The NHC must cut the mean RMS of the
    // per-outage maxima — the whole 95 % bootstrap interval of the ratio without/with above
    // 1 — and both filters' position and attitude ANEES over the outage epochs must lie
    // inside their 95 % χ² band for 20 × 3 dof.
    let (s, _) = run_pipeline("nav-nhc.toml");
    let study = &s["studies"][0];
    assert_eq!(study["realisations"], 20);
    let consistency = study["consistency"].as_array().unwrap();
    assert_eq!(consistency.len(), 4, "2 variants × position, attitude");
    for c in consistency {
        let a = &c["anees"];
        let (x, lo, hi) = (
            a["overall"].as_f64().unwrap(),
            a["band"][0].as_f64().unwrap(),
            a["band"][1].as_f64().unwrap(),
        );
        eprintln!(
            "{} {}: ANEES {x:.2}, band [{lo:.2}, {hi:.2}]",
            c["variant"], c["quantity"]
        );
        assert!((lo..=hi).contains(&x), "{c}");
    }
    let (r, lo, hi) = overall_ratio(study, "truth", "truth_nhc");
    eprintln!("truth/truth_nhc mean RMS ratio {r:.3} [{lo:.3}, {hi:.3}] over 20 realisations");
    assert!(lo > 1.0 && lo <= r && r <= hi, "{r} [{lo}, {hi}]");
    // The constrained variant made its updates (10 Hz outside standstills over 1200 s) and
    // names its unconstrained twin.
    let v = &s["navigation"][0]["variants"];
    let nhc = v
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["name"] == "truth_nhc")
        .unwrap();
    assert!(
        nhc["constraint_updates"]["nhc"].as_u64().unwrap() > 11_000,
        "{nhc}"
    );
    assert_eq!(nhc["unconstrained"], "truth");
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
            .join("navigation/kf-gins-15s")
            .join(variant)
            .join("outages.csv"));
        // The primary set: 15 s outages every 45 s from 40 s, none in the last 30 s of the
        // 437 s drive: starts 40, 85, …, 355 s.
        assert_eq!(o.len(), 9, "{unit} {variant}: eight outages");
        let h = col(&o, "max_horizontal_m");
        eprintln!(
            "navego {unit} {variant}: max horizontal {h:?} m, max 3D {:?} m",
            col(&o, "max_3d_m")
        );
        h
    };
    let rms = |h: &[f64]| (h.iter().map(|x| x * x).sum::<f64>() / h.len() as f64).sqrt();
    // KF-GINS on the same windows with each IMU's own figures and the nominal static bias
    // removed (issue 16; reproduced in docs/drive0708.md): RMS of the per-outage maxima
    // 14.5 m (ADIS16405) and 5.2 m (ADIS16488).
    for (unit, ext, std, kf_gins) in [
        ("adis16405", "extended", "standard", 14.5),
        ("adis16488", "extended_16488", "standard_16488", 5.2),
    ] {
        let (e, s) = (max_h(unit, ext), max_h(unit, std));
        assert!(
            rms(&e) < kf_gins,
            "{unit}: RMS {} m vs KF-GINS {kf_gins} m",
            rms(&e)
        );
        // The run-to-run part of the static bias needs its turn-on state.
        assert!(
            rms(&s) > rms(&e),
            "{unit}: standard {} m vs extended {} m",
            rms(&s),
            rms(&e)
        );
    }
    assert!(out.path().join("report.html").is_file());
    assert!(out.path().join("report.pdf").is_file());
}

#[test]
fn drive0708_kf_gins_schemes_against_the_rtk_reference() {
    if shared_data("drive0708_kf_gins_schemes_against_the_rtk_reference").is_none() {
        return;
    }
    let (s, out) = run_pipeline("drive0708.toml");
    let drives = s["navigation"].as_array().unwrap();
    // KF-GINS' schemes (issue 16): 15, 30 and 60 s outages every 45, 90 and 180 s from GPS
    // second of week 243298.499 (week 2374), none in the last 30 s before the GNSS ends at
    // 243807.499: 11, 5 and 3 outages; then the publisher's scheme.
    let sets: Vec<&str> = drives
        .iter()
        .map(|d| d["set"]["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        sets,
        ["kf-gins-15s", "kf-gins-30s", "kf-gins-60s", "publisher"]
    );
    let rms_of = |d: &serde_json::Value, variant: &str| {
        let v = d["variants"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["name"] == variant)
            .unwrap();
        (
            v["summary"]["max_horizontal"]["rms"].as_f64().unwrap(),
            v["consistency_outages"].clone(),
        )
    };
    for (d, (set, count, nhc_target)) in drives.iter().zip([
        ("kf-gins-15s", 11, f64::INFINITY),
        ("kf-gins-30s", 5, 20.0),
        ("kf-gins-60s", 3, 110.0),
    ]) {
        let windows = d["windows"].as_array().unwrap();
        assert_eq!(windows.len(), count, "{set}");
        let start = windows[0]["start_s"].as_f64().unwrap();
        assert!(
            (start - (2374.0 * 604_800.0 + 243_298.499)).abs() < 1e-6,
            "{start}"
        );
        for variant in ["standard", "extended", "extended_nhc", "extended_tuned"] {
            let o = csv(&out
                .path()
                .join("car/navigation")
                .join(set)
                .join(variant)
                .join("outages.csv"));
            assert_eq!(o.len(), count + 1, "{set} {variant}");
            let h = col(&o, "max_horizontal_m");
            eprintln!("drive0708 {set} {variant}: max horizontal per outage {h:?} m");
            assert!(h.iter().all(|x| x.is_finite() && *x > 0.0), "{h:?}");
        }
        // The targets with NHC + ZUPT: RMS of the per-outage maxima ≤ 20 m on the
        // 30 s scheme and ≤ 110 m on the 60 s one, and better than without them.
        let (nhc, _) = rms_of(d, "extended_nhc");
        let (free, _) = rms_of(d, "extended");
        assert!(
            nhc <= nhc_target && nhc < free,
            "{set}: {nhc} m vs {free} m"
        );
        // The tuned variant's covariance tells the truth: ≥ 90 % of the outage epochs inside
        // 3σ horizontally and the mean NEES per outage inside its band.
        let (_, c) = rms_of(d, "extended_tuned");
        let share = c["share_horizontal_within_3sigma"].as_f64().unwrap();
        let nees = c["mean_group_nees"].as_f64().unwrap();
        let band = [0, 1].map(|i| c["mean_nees_band"][i].as_f64().unwrap());
        assert!(share >= 0.9, "{set}: {share}");
        assert!(band[0] <= nees && nees <= band[1], "{set}: {nees} {band:?}");
    }
    // The consistency tuning chose the smallest factor of its grid that is not overconfident
    // on any of its three sets: every smaller factor is overconfident on some set.
    let grid = csv(&out.path().join("car/navigation/tuning/extended_tuned.csv"));
    let verdict_of = |row: &Vec<String>| row[7].clone();
    let chosen: Vec<&Vec<String>> = grid[1..].iter().filter(|r| r[8] == "true").collect();
    assert_eq!(chosen.len(), 3, "{grid:?}");
    let k: f64 = chosen[0][0].parse().unwrap();
    assert!(
        chosen.iter().all(|r| verdict_of(r) != "optimistic"),
        "{chosen:?}"
    );
    for r in &grid[1..] {
        if r[0].parse::<f64>().unwrap() < k {
            assert_eq!(verdict_of(r), "optimistic", "{r:?}");
        }
    }
    let tuned = drives[0]["variants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["name"] == "extended_tuned")
        .unwrap();
    assert_eq!(tuned["noise_scale"].as_f64(), Some(k));
    // The drive's standstills: the parked start and three stops.
    let st = csv(&out.path().join("car/standstill.csv"));
    assert_eq!(st.len(), 5, "{st:?}");
    assert!(
        out.path()
            .join("car/navigation/kf-gins-60s/navigation.csv")
            .is_file()
    );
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
