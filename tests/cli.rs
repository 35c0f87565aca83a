//! The command line as a user meets it: help, check, run, and the located error messages.

use crate::support::{channel, driftlab, num, repo, shared_data, texts};

#[test]
fn help_teaches_verbs_and_exit_codes() {
    let (out, _) = texts(&driftlab(repo(), &["--help"]));
    assert!(out.contains("check"), "{out}");
    assert!(out.contains("run"), "{out}");
    assert!(out.contains("Exit codes:"), "{out}");
    let (out, _) = texts(&driftlab(repo(), &["run", "--help"]));
    assert!(out.contains("embedded demo"), "{out}");
}

#[test]
fn check_accepts_every_shipped_pipeline() {
    let o = driftlab(repo(), &["check", "pipelines/demo.toml"]);
    let (out, err) = texts(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(
        out.contains("valid — pipeline `demo`, 1 unit, 1 source"),
        "{out}"
    );
    let have_data = shared_data("check_accepts_every_shipped_pipeline (data pipelines)").is_some();
    let mut files: Vec<_> = std::fs::read_dir(repo().join("pipelines"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        if text.contains("data_root") && !have_data {
            continue;
        }
        let o = driftlab(repo(), &["check", file.to_str().unwrap()]);
        let (out, err) = texts(&o);
        assert!(o.status.success(), "{}: {out}{err}", file.display());
        assert!(out.contains(": valid — pipeline `"), "{out}");
    }
}

#[test]
fn embedded_demo_runs_with_no_arguments_and_matches_its_model() {
    let dir = tempfile::tempdir().unwrap();
    let o = driftlab(dir.path(), &["run"]);
    let (out, err) = texts(&o);
    assert!(o.status.success(), "{out}{err}");
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/demo/summary.json")).unwrap(),
    )
    .unwrap();
    let src = &s["units"][0]["imu"][0];
    assert_eq!(src["samples"], 360_000);
    assert_eq!(src["origin"], "simulated (seed 20240646)");
    // The unit's simulated biases (pipelines/demo.toml: Table 7 magnitudes) are estimated by
    // its calibration run and removed, so the corrected static means are ≈ 0 (gyros) and −g
    // (accel z). The tolerance is several standard errors of what remains: the calibration's
    // bias error (σ ≈ 11 deg/h = 0.003 deg/s), plus the 1-h mean of the 200 s GM term
    // (σ_mean ≈ √(2σ²τ/T) ≈ 0.0013 deg/s) and of the RW (≈ K·√(T/3) ≈ 0.0016 deg/s).
    assert_eq!(s["units"][0]["calibrated"][0], "static");
    let gx = channel(&s, 0, 0, "gyro_x");
    assert_eq!(gx["unit"], "deg/s");
    for ch in ["gyro_x", "gyro_y", "gyro_z"] {
        let g = channel(&s, 0, 0, ch);
        assert!(num(&g["mean"]).abs() < 0.02, "{g}");
    }
    let az = channel(&s, 0, 0, "accel_z");
    // Accel: bias and scale errors (3e-4 m/s² each) and GM/RW means (5e-4 m/s²); allow 3e-3.
    assert!((num(&az["mean_si"]) + 9.80665).abs() < 3e-3, "{az}");
    // White noise dominates the sample std: σ = N/√dt = (2 deg/√h)/60·√100 ≈ 0.333 deg/s.
    let sigma_wn = 2.0 / 60.0 * 10.0;
    assert!((num(&gx["std"]) - sigma_wn).abs() < 0.02 * sigma_wn, "{gx}");
    assert!(out.contains("written:"), "{out}");
    // Every stage ran: the model selection, both filters through the three outages, and
    // the report.
    let demo = dir.path().join("out/demo");
    assert!(demo.join("sim-mems/ranking.csv").is_file());
    let nav = s["navigation"][0]["variants"].as_array().unwrap();
    assert_eq!(nav.len(), 2);
    for v in nav {
        assert_eq!(v["outages"].as_array().unwrap().len(), 3, "{v}");
    }
    assert!(demo.join("sim-mems/navigation/navigation.csv").is_file());
    for f in ["report.html", "report.pdf", "report.json"] {
        assert!(demo.join(f).is_file(), "{f}");
    }
}

/// Write a pipeline into a temporary folder, `check` it, return (exit code, stderr).
fn check_text(toml: &str) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("log.csv"), "a,b,c\n1,2,3\n").unwrap();
    let p = dir.path().join("p.toml");
    std::fs::write(&p, toml).unwrap();
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    (o.status.code().unwrap(), err)
}

const GOOD: &str = r#"[pipeline]
name = "t"

[[unit]]
id = "u"
[unit.static]
path = "log.csv"
rate_hz = 100
gyro = { columns = ["a", "b", "c"], unit = "deg/s" }
"#;

#[test]
fn a_valid_file_passes_and_mistakes_point_at_line_and_column() {
    assert_eq!(check_text(GOOD).0, 0);

    let (code, err) = check_text(&GOOD.replace("rate_hz", "rate_hzz"));
    assert_eq!(code, 1);
    assert!(err.contains("unknown key `rate_hzz`"), "{err}");
    assert!(err.contains("did you mean `rate_hz`?"), "{err}");
    assert!(err.contains("p.toml:8:1"), "{err}");

    let (code, err) = check_text(&GOOD.replace("rate_hz = 100", "rate_hz = \"fast\""));
    assert_eq!(code, 1);
    assert!(err.contains("invalid type"), "{err}");
    assert!(err.contains("p.toml:8:11"), "{err}");

    let (code, err) = check_text(&GOOD.replace("deg/s", "dgr/s"));
    assert_eq!(code, 1);
    assert!(err.contains("dgr"), "{err}");
    assert!(err.contains("p.toml:9:"), "{err}");

    let (code, err) = check_text(&GOOD.replace("deg/s", "m/s^2"));
    assert_eq!(code, 1);
    assert!(err.contains("is not a unit for gyro samples"), "{err}");

    let (code, err) = check_text(&GOOD.replace("log.csv", "lg.csv"));
    assert_eq!(code, 1);
    assert!(err.contains("not found"), "{err}");
    assert!(err.contains("did you mean"), "{err}");
    assert!(err.contains("log.csv"), "{err}");
    assert!(err.contains("p.toml:7:8"), "{err}");

    let (code, err) = check_text(&format!("{GOOD}duplicates = \"dorp\"\n"));
    assert_eq!(code, 1);
    assert!(err.contains("did you mean `drop`?"), "{err}");
}

#[test]
fn several_semantic_mistakes_are_reported_together() {
    let text = GOOD
        .replace("log.csv", "nope.csv")
        .replace("deg/s", "furlong");
    let (code, err) = check_text(&text);
    assert_eq!(code, 1);
    assert!(err.contains("2 errors"), "{err}");
}

#[test]
fn an_unreadable_pipeline_exits_2() {
    let o = driftlab(repo(), &["check", "no/such/pipeline.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(texts(&o).1.contains("cannot read pipeline file"));
}

#[test]
fn a_bad_data_cell_stops_the_run_with_its_line_and_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("a,b,c\n");
    for k in 0..300 {
        csv.push_str(&format!("{k},1,2\n"));
    }
    csv = csv.replace("\n150,1,2\n", "\n150,x1,2\n");
    std::fs::write(dir.path().join("log.csv"), csv).unwrap();
    std::fs::write(dir.path().join("p.toml"), GOOD).unwrap();
    let o = driftlab(dir.path(), &["run", "p.toml"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    // Line 152: header is line 1, row k is on line k + 2.
    assert!(
        err.contains("log.csv:152 (column `b`): expected a number, found `x1`"),
        "{err}"
    );
    assert!(!dir.path().join("out/t/summary.json").exists());
}

/// A folder with two small logs of one layout under `logs/` and a pipeline in `p/` that
/// reads them through `[defaults.static]`, a `glob` unit and a `data_root`.
fn many_units() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("data/logs")).unwrap();
    std::fs::create_dir_all(dir.path().join("p")).unwrap();
    for (name, offset) in [("unit_a.csv", 0.5), ("unit_b.csv", -0.25)] {
        let mut text = String::from("gx\n");
        for k in 0..300 {
            text.push_str(&format!("{}\n", offset + f64::from(k % 3) * 0.01));
        }
        std::fs::write(dir.path().join("data/logs").join(name), text).unwrap();
    }
    std::fs::write(
        dir.path().join("p/p.toml"),
        r#"[pipeline]
name = "many"
data_root = "../data"
[defaults.static]
rate_hz = 100
gyro = { columns = ["gx"], axes = ["x"], unit = "deg/s" }
[[unit]]
glob = "logs/unit_*.csv"
[unit.static]
"#,
    )
    .unwrap();
    dir
}

#[test]
fn defaults_globs_data_root_and_set_overrides() {
    let dir = many_units();
    let p = dir.path().join("p");
    let o = driftlab(&p, &["run", "p.toml", "-o", "out"]);
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("out/summary.json")).unwrap())
            .unwrap();
    // One unit per file, named by its stem, in name order, with the inherited layout: the
    // means are the hand values offset + 0.01 (0 + 1 + 2)/3 deg/s.
    assert_eq!(s["units"][0]["id"], "unit_a");
    assert_eq!(s["units"][1]["id"], "unit_b");
    for (u, mean) in [(0, 0.51), (1, -0.24)] {
        assert!((num(&channel(&s, u, 0, "gyro_x")["mean"]) - mean).abs() < 1e-12);
        assert!((num(&s["units"][u]["imu"][0]["rate_hz"]) - 100.0).abs() < 1e-12);
    }
    // --set changes a key (here the inherited rate, for one unit) and is recorded.
    let o = driftlab(
        &p,
        &[
            "run",
            "p.toml",
            "-o",
            "out2",
            "--set",
            "unit.0.static.rate_hz=50",
        ],
    );
    assert!(o.status.success(), "{}", texts(&o).1);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("out2/summary.json")).unwrap())
            .unwrap();
    assert!((num(&s["units"][0]["imu"][0]["rate_hz"]) - 50.0).abs() < 1e-12);
    assert_eq!(s["overrides"][0], "unit.0.static.rate_hz=50");
    // A data root elsewhere: the glob finds nothing there, and says where it looked.
    let o = driftlab(&p, &["check", "p.toml", "--data-root", "/nonexistent-root"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("data root `/nonexistent-root` is not a folder"),
        "{err}"
    );
    // A malformed override is a usage error.
    let o = driftlab(&p, &["check", "p.toml", "--set", "novalue"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(texts(&o).1.contains("expected KEY=VALUE"));
}
