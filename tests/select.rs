//! The model-selection stage end to end: `[models]` in a pipeline → rankings per axis, one
//! structure per sensor type, the selected parameters and the implied WV, and located errors
//! for bad model strings and presets.

use crate::support::{driftlab, repo, texts};

fn demo_with(models: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let demo = std::fs::read_to_string(repo().join("pipelines/demo.toml")).unwrap();
    // The demo without its own `[models]` and the tables after it.
    let demo = demo.split("\n[models]").next().unwrap();
    std::fs::write(dir.path().join("p.toml"), format!("{demo}\n{models}\n")).unwrap();
    dir
}

#[test]
fn a_model_list_is_ranked_per_axis_and_chosen_per_sensor_type() {
    // The demo's accelerometers are WN + GM(100 s) + RW (pipelines/demo.toml).
    let dir = demo_with(
        "[models]\nmodels = [\"WN\", \"GM+WN\", \"GM+WN+RW\", \"2GM+WN+RW\"]\ncovariance = \"intervals\"",
    );
    let o = driftlab(dir.path(), &["run", "p.toml", "-o", "out"]);
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    assert!(
        stdout.contains("model selection (GMWM + WIC over `list`)"),
        "{stdout}"
    );
    let out = dir.path().join("out/sim-mems");
    let ranking = std::fs::read_to_string(out.join("ranking.csv")).unwrap();
    // 6 axes × 4 models + header.
    assert_eq!(ranking.lines().count(), 25);
    // One structure per sensor type: exactly one selected_for_sensor row per axis.
    let per_axis: Vec<&str> = ranking
        .lines()
        .skip(1)
        .filter(|l| l.ends_with(",true"))
        .collect();
    assert_eq!(per_axis.len(), 6, "{ranking}");
    // White noise alone cannot explain the accelerometers' GM and RW: never chosen for them.
    assert!(
        per_axis
            .iter()
            .filter(|l| l.starts_with("accel"))
            .all(|l| !l.contains(",1,WN,"))
    );
    let params = std::fs::read_to_string(out.join("selected_model.csv")).unwrap();
    assert!(params.contains("noise density"), "{params}");
    let implied = std::fs::read_to_string(out.join("implied_wv.csv")).unwrap();
    assert!(implied.lines().any(|l| l.contains(",total,")));
    // The accel noise density read back from the fit: 0.2 m/s/√h declared; the GMWM estimate
    // lies within 10 % (1 h at 100 Hz: the level-1 WV alone has a 0.3 % interval).
    let wn: Vec<f64> = params
        .lines()
        .filter(|l| l.starts_with("accel") && l.contains("noise density"))
        .map(|l| l.split(',').nth(11).unwrap().parse().unwrap())
        .collect();
    assert_eq!(wn.len(), 3, "{params}");
    for v in wn {
        assert!((v - 0.2).abs() < 0.02, "{v} m/s/√h");
    }
}

#[test]
fn bad_model_strings_and_presets_are_located() {
    let dir = demo_with("[models]\nmodels = [\"GM+WN\", \"2GM+WM+RW\"]");
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("WM"), "{err}");
    let dir = demo_with("[models]\nset = \"paper-43\"");
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("unknown model preset `paper-43`"), "{err}");
    assert!(err.contains("did you mean `paper-44`?"), "{err}");
}

/// Two simulated units of one type (other seeds), a joint fit and a datasheet-style model at
/// given parameters.
fn two_units() -> String {
    let mut p = String::from("[pipeline]\nname = \"pair\"\n");
    for (id, seed) in [("a", 1), ("b", 2)] {
        p.push_str(&format!(
            "[[unit]]\nid = \"{id}\"\n[unit.static.simulate]\nrate_hz = 100\nduration_s = 1800\n\
             seed = {seed}\ngyro = {{ wn = \"2 deg/√h\", gm = [{{ sigma = \"0.004 deg/s\", tau = \"200 s\" }}] }}\n"
        ));
    }
    p.push_str(
        r#"[models]
models = ["WN", "GM+WN", "2GM+WN"]
joint = ["a", "b"]
[[models.evaluate]]
name = "sheet"
gyro = { wn = "4 deg/√h", gm = [{ sigma = "0.004 deg/s", tau = "200 s" }] }
"#,
    );
    p
}

#[test]
fn units_are_fitted_jointly_compared_and_given_models_evaluated() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.toml"), two_units()).unwrap();
    let o = driftlab(dir.path(), &["run", "p.toml", "-o", "out"]);
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    assert!(stdout.contains("joint fit of a, b"), "{stdout}");
    let out = dir.path().join("out");
    let read = |p: &str| std::fs::read_to_string(out.join(p)).unwrap();
    // The joint ranking: 3 gyro axes × 3 models.
    assert_eq!(read("across-units/joint_ranking.csv").lines().count(), 10);
    // Which model each unit and the joint fit chose: 3 selections × 3 axes.
    let chosen = read("across-units/selection_by_unit.csv");
    assert_eq!(chosen.lines().count(), 10, "{chosen}");
    assert!(
        chosen
            .lines()
            .skip(1)
            .any(|l| l.starts_with("joint,gyro_x,"))
    );
    // Parameters side by side: columns a, b, joint, then statistics of the units.
    let params = read("across-units/parameters_by_unit.csv");
    let mut lines = params.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (a, b, mean, sd) = (col("a"), col("b"), col("mean_of_units"), col("sd_of_units"));
    assert_eq!(col("joint"), b + 1);
    let mut checked = 0;
    for l in lines {
        let c: Vec<f64> = l
            .split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        // Mean and sample standard deviation of two values, by hand.
        assert!((c[mean] - (c[a] + c[b]) / 2.0).abs() <= 1e-12 * c[mean].abs());
        assert!(
            (c[sd] - (c[a] - c[b]).abs() / 2f64.sqrt()).abs() <= 1e-9 * c[sd].abs().max(1e-300)
        );
        checked += 1;
    }
    assert!(checked >= 3, "{params}");
    // The white-noise density read back from each unit: 2 deg/√h declared, within 5 %.
    for l in params.lines().filter(|l| l.contains("noise density")) {
        let c: Vec<&str> = l.split(',').collect();
        assert_eq!(
            c[header.iter().position(|h| *h == "unit").unwrap()],
            "deg/√h"
        );
        for v in [c[a], c[b]] {
            let v: f64 = v.parse().unwrap();
            assert!((v - 2.0).abs() < 0.1, "{l}");
        }
    }
    // The sheet's white noise is twice the truth: its objective is far above the fit's, on
    // every unit and axis.
    for unit in ["a", "b"] {
        let e = read(&format!("{unit}/evaluation.csv"));
        assert_eq!(e.lines().count(), 4, "{e}");
        for l in e.lines().skip(1) {
            let ratio: f64 = l.rsplit(',').next().unwrap().parse().unwrap();
            assert!(ratio > 10.0, "{l}");
        }
        let wv = read(&format!("{unit}/evaluation_wv.csv"));
        // Level 1 is white-noise dominated: the sheet implies ≈ 4× the empirical WV.
        let first: Vec<f64> = wv
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .skip(4)
            .take(2)
            .map(|x| x.parse().unwrap())
            .collect();
        assert!((3.0..4.5).contains(&(first[1] / first[0])), "{wv}");
    }
}

#[test]
fn joint_and_evaluate_errors_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let bad = two_units()
        .replace("joint = [\"a\", \"b\"]", "joint = [\"a\", \"bb\"]")
        .replace(
            "gyro = { wn = \"4 deg/√h\"",
            "gyro = { bias = \"1 deg/s\", wn = \"4 deg/√h\"",
        );
    std::fs::write(dir.path().join("p.toml"), bad).unwrap();
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for fragment in [
        "no unit `bb`",
        "did you mean `b`?",
        "a constant bias does not enter the wavelet variance",
        "p.toml:19:15",
        "p.toml:22:17",
        "has 2 errors",
    ] {
        assert!(err.contains(fragment), "missing {fragment:?} in {err}");
    }
}

#[test]
fn wv_table_mistakes_are_located() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("wv.csv"),
        "scale_s,variance,ci_low,ci_high\n",
    )
    .unwrap();
    let p = r#"[pipeline]
name = "wv"
[[unit]]
id = "w"
[unit.wv]
path = "wv.csv"
rate_hz = 100
samples = 1000
scale_unit = "seconds"
axes = { gyro_q = "x" }
unit = { gyro = "m/s" }
"#;
    std::fs::write(dir.path().join("p.toml"), p).unwrap();
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for fragment in [
        "unknown scale unit `seconds`",
        "unknown channel `gyro_q`",
        "did you mean `gyro_x`?",
        "p.toml:11:",
    ] {
        assert!(err.contains(fragment), "missing {fragment:?} in {err}");
    }
}
