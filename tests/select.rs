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
