//! Every data file of ../shared/data through the reference pipelines, checked against values
//! computed here independently (a plain gunzip + split parser) or stated in the data README.

use std::io::Read;
use std::path::Path;

use crate::support::{channel, num, run_pipeline, shared_data};

/// Data rows and the column `name` of a (possibly gzipped) CSV, parsed by hand.
fn column(path: &Path, name: &str) -> Vec<f64> {
    let raw = std::fs::read(path).unwrap();
    let mut text = String::new();
    if raw.starts_with(&[0x1f, 0x8b]) {
        flate2::read::GzDecoder::new(raw.as_slice())
            .read_to_string(&mut text)
            .unwrap();
    } else {
        text = String::from_utf8(raw).unwrap();
    }
    let mut lines = text.lines();
    let header = lines.next().unwrap().trim_start_matches(['#', ' ']);
    let idx = header.split(',').position(|h| h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(idx).unwrap().trim().parse().unwrap())
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn adis16405_replicates_in_si() {
    let Some(data) = shared_data("adis16405_replicates_in_si") else {
        return;
    };
    let (s, _out) = run_pipeline("adis16405.toml");
    for u in 0..4 {
        let src = &s["units"][u]["imu"][0];
        assert_eq!(src["samples"], 1_000_000);
        assert!((num(&src["rate_hz"]) - 100.0).abs() < 1e-12);
        assert!((num(&src["duration_s"]) - 10_000.0).abs() < 1e-9);
        let path = data.join(format!("static/adis16405/imu{}.csv.gz", u + 1));
        for (ch, col, si) in [
            ("gyro_x", "gyro_x_deg_per_s", std::f64::consts::PI / 180.0),
            ("accel_z", "accel_z_g", 9.80665),
        ] {
            let c = channel(&s, u, 0, ch);
            let reference = mean(&column(&path, col));
            assert!((num(&c["mean"]) - reference).abs() < 1e-9 * reference.abs().max(1.0));
            assert!(
                (num(&c["mean_si"]) - reference * si).abs()
                    < 1e-9 * (reference * si).abs().max(1.0)
            );
        }
    }
    // The data README: accel z ≈ −1.016 g, i.e. ≈ −9.965 m/s².
    let z = channel(&s, 0, 0, "accel_z");
    assert!((num(&z["mean"]) + 1.016).abs() < 0.001, "{z}");
    assert!((num(&z["mean_si"]) + 9.965).abs() < 0.01, "{z}");
}

#[test]
fn mtig_single_gyro_axis() {
    let Some(data) = shared_data("mtig_single_gyro_axis") else {
        return;
    };
    let (s, _out) = run_pipeline("mtig-contaminated.toml");
    let src = &s["units"][0]["imu"][0];
    assert_eq!(src["samples"], 500_000);
    assert_eq!(src["channels"].as_array().unwrap().len(), 1);
    let reference = mean(&column(
        &data.join("static/mtig-contaminated/gyro_x.csv.gz"),
        "gyro_x_rad_per_s",
    ));
    let c = channel(&s, 0, 0, "gyro_x");
    assert!((num(&c["mean_si"]) - reference).abs() < 1e-12);
}

#[test]
fn drive0708_repeats_rotation_and_rtk_fixes() {
    let Some(data) = shared_data("drive0708_repeats_rotation_and_rtk_fixes") else {
        return;
    };
    let (s, _out) = run_pipeline("drive0708.toml");
    let checks = &s["units"][0]["imu"][0]["checks"];
    // README: 54,858 samples of which 1,138 repeat the previous one exactly.
    assert_eq!(checks["rows_read"], 54_858);
    assert_eq!(checks["duplicate_rows"], 1_138);
    assert_eq!(checks["duplicates_dropped"], 1_138);
    assert_eq!(s["units"][0]["imu"][0]["samples"], 54_858 - 1_138);
    // RTKLIB solution: 2,197 epochs, 2,189 fixed; the CSV copy says the same.
    for (k, role) in [(0, "gnss"), (1, "reference")] {
        let (r, report) = (
            &s["units"][0]["positions"][k][0],
            &s["units"][0]["positions"][k][1],
        );
        assert_eq!(r, role);
        assert_eq!(report["epochs_read"], 2_197);
        assert_eq!(report["epochs_kept"], 2_189);
        assert_eq!(report["by_quality"]["1"], 2_189);
        assert_eq!(report["by_quality"]["2"], 8);
    }

    // The mounting rotation: parked mean specific force ≈ (−0.007, +0.204, −9.932) m/s² FRD.
    let p = driftlab::config::load(
        &driftlab_repo().join("pipelines/drive0708.toml"),
        &driftlab::config::LoadOptions::default(),
    )
    .unwrap();
    let source = p.units[0].dynamic.as_ref().unwrap();
    let (log, _) = driftlab::stages::load_imu(source).unwrap();
    let driftlab::imu_log::Timebase::Stamped(t) = &log.time else {
        panic!("drive0708 has time stamps")
    };
    let week0 = 2374.0 * 604_800.0;
    let parked: Vec<usize> = (0..t.len()).filter(|&k| t[k] - week0 < 243_295.0).collect();
    assert!(parked.len() > 3000);
    let expected = [-0.007, 0.204, -9.932];
    for (axis, e) in driftlab::imu_log::Axis::ALL.iter().zip(expected) {
        let id = driftlab::imu_log::ChannelId {
            sensor: driftlab::imu_log::Sensor::Accel,
            axis: *axis,
        };
        let v = &log.channel(id).unwrap().values;
        let m = parked.iter().map(|&k| v[k]).sum::<f64>() / parked.len() as f64;
        assert!((m - e).abs() < 0.01, "accel {axis:?}: {m} vs {e}");
    }
    // The −0.125 s logging delay is applied to the first stamp.
    let first_sow = column(
        &data.join("dynamic/drive0708/imu_raw_gpst.csv.gz"),
        "gps_sow_s",
    )[0];
    assert!((t[0] - week0 - (first_sow - 0.125)).abs() < 1e-6);
}

fn driftlab_repo() -> &'static Path {
    crate::support::repo()
}

#[test]
fn navego_imus_truth_and_gnss() {
    let Some(data) = shared_data("navego_imus_truth_and_gnss") else {
        return;
    };
    let (s, _out) = run_pipeline("navego-synth-adis.toml");
    let dir = data.join("dynamic/navego-synth-adis");
    for (u, file) in [
        (0, "imu1_adis16405_200hz.csv.gz"),
        (1, "imu2_adis16488_200hz.csv.gz"),
    ] {
        let t = column(&dir.join(file), "t_s");
        let src = &s["units"][u]["imu"][0];
        assert_eq!(src["samples"], t.len());
        assert!((num(&src["rate_hz"]) - 200.0).abs() < 1e-9);
        let fz = mean(&column(&dir.join(file), "fz_mps2"));
        assert!((num(&channel(&s, u, 0, "accel_z")["mean_si"]) - fz).abs() < 1e-9);
    }
    let gnss_rows = column(&dir.join("gnss_5hz.csv.gz"), "t_s").len();
    let truth_rows = column(&dir.join("ref_truth_200hz.csv.gz"), "t_s").len();
    let pos = &s["units"][0]["positions"];
    assert_eq!(pos[0][1]["epochs_kept"], gnss_rows);
    assert_eq!(pos[1][1]["epochs_kept"], truth_rows);
    assert!((num(&pos[1][1]["duration_s"]) - 437.0).abs() < 1.0);
}

#[test]
fn navego_parameters_in_si_match_our_unit_conversions() {
    let Some(data) = shared_data("navego_parameters_in_si_match_our_unit_conversions") else {
        return;
    };
    // params_si.json holds NaveGo's SI conversions of the manufacturer figures quoted in
    // dynamic/navego-synth-adis/README.txt; our unit parser must give the same numbers.
    let p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data.join("dynamic/navego-synth-adis/params_si.json")).unwrap(),
    )
    .unwrap();
    let q = |s: &str| driftlab::config::units::parse_quantity(s).unwrap().0;
    for (imu, arw, vrw, gb, ab) in [
        (
            "imu1_adis16405",
            "2 deg/√h",
            "0.2 m/s/√h",
            "0.007 deg/s",
            "0.2 mg",
        ),
        (
            "imu2_adis16488",
            "0.3 deg/√h",
            "0.029 m/s/√h",
            "6.5 deg/h",
            "0.1 mg",
        ),
    ] {
        for (key, text) in [("arw", arw), ("vrw", vrw), ("gb_dyn", gb), ("ab_dyn", ab)] {
            let si = p[imu][key][0].as_f64().unwrap();
            assert!(
                (q(text) - si).abs() < 1e-9 * si,
                "{imu} {key}: {} vs {si}",
                q(text)
            );
        }
        assert_eq!(p[imu]["gb_corr"][0].as_f64(), Some(100.0));
    }
}
