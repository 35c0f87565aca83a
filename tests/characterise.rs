//! The characterisation stage end to end: pipeline → artefacts, checked against the published
//! reference tables (converted to SI by hand: deg/s × π/180, g × 9.80665) and the data README.

use std::path::Path;

use crate::support::{driftlab, repo, shared_data, texts};

/// Rows of a CSV artefact as (header, rows of cells).
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

/// Run a pipeline text (paths absolute) in a temporary folder; return the output folder.
fn run_text(toml: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.toml"), toml).unwrap();
    let o = driftlab(dir.path(), &["run", "p.toml", "-o", "out"]);
    let (out, err) = texts(&o);
    assert!(o.status.success(), "{out}\n{err}");
    dir
}

#[test]
fn simts_compat_reproduces_the_published_allan_and_wavelet_tables() {
    let Some(data) = shared_data("simts_compat_reproduces_the_published_allan_and_wavelet_tables")
    else {
        return;
    };
    let toml = format!(
        r#"[pipeline]
name = "compat"
[analysis]
compat = "simts"
acf = {{ enabled = false }}
wavelet = {{ levels = "tables" }}
[contamination]
wv = "classical"
[[unit]]
id = "imu1"
[unit.static]
path = "{}"
rate_hz = 100
gyro = {{ columns = ["gyro_x_deg_per_s", "gyro_y_deg_per_s", "gyro_z_deg_per_s"], unit = "deg/s" }}
accel = {{ columns = ["accel_x_g", "accel_y_g", "accel_z_g"], unit = "g" }}
# The same WV as the R package computed it, read from its table.
[[unit]]
id = "published"
[unit.wv]
path = "{}"
rate_hz = 100
samples = 1000000
axis_column = "axis"
axes = {{ gyro_x = "Gyro.X", gyro_y = "Gyro.Y", gyro_z = "Gyro.Z", accel_x = "Accel.X", accel_y = "Accel.Y", accel_z = "Accel.Z" }}
unit = {{ gyro = "deg/s", accel = "g" }}
[models]
models = ["GM+WN", "2GM+WN", "2GM+WN+RW"]
"#,
        data.join("static/adis16405/imu1.csv.gz").display(),
        data.join("published-tables/adis_wv.csv").display()
    );
    let dir = run_text(&toml);
    let out = dir.path().join("out/imu1");
    let channel = |axis: &str| match axis {
        "Gyro.X" => ("gyro_x", std::f64::consts::PI / 180.0),
        "Gyro.Y" => ("gyro_y", std::f64::consts::PI / 180.0),
        "Gyro.Z" => ("gyro_z", std::f64::consts::PI / 180.0),
        "Accel.X" => ("accel_x", 9.80665),
        "Accel.Y" => ("accel_y", 9.80665),
        "Accel.Z" => ("accel_z", 9.80665),
        other => panic!("axis {other}"),
    };
    let rel = |a: f64, b: f64| ((a - b) / b).abs();

    let (ph, published) = csv(&data.join("published-tables/adis_av.csv"));
    let (h, ours) = csv(&out.join("allan.csv"));
    assert_eq!(published.len(), ours.len());
    for p in &published {
        let (ch, si) = channel(&p[col(&ph, "axis")]);
        let n = &p[col(&ph, "cluster_samples")];
        let row = ours
            .iter()
            .find(|r| r[col(&h, "channel")] == ch && &r[col(&h, "cluster_samples")] == n)
            .unwrap_or_else(|| panic!("{ch} n={n} missing"));
        let get = |r: &Vec<String>, hd: &[String], c: &str| r[col(hd, c)].parse::<f64>().unwrap();
        for (mine, theirs, scale) in [
            ("avar", "allan_var", si * si),
            ("adev", "adev", si),
            ("adev_lo", "adev_lci", si),
            ("adev_hi", "adev_uci", si),
        ] {
            let (a, b) = (get(row, &h, mine), get(p, &ph, theirs) * scale);
            assert!(rel(a, b) < 1e-9, "{ch} n={n} {mine}: {a} vs {b}");
        }
    }

    let (ph, published) = csv(&data.join("published-tables/adis_wv.csv"));
    let (h, ours) = csv(&out.join("wavelet.csv"));
    assert_eq!(published.len(), ours.len());
    for p in &published {
        let (ch, si) = channel(&p[col(&ph, "axis")]);
        let level = &p[col(&ph, "level_j")];
        let row = ours
            .iter()
            .find(|r| r[col(&h, "channel")] == ch && &r[col(&h, "level")] == level)
            .unwrap();
        let get = |r: &Vec<String>, hd: &[String], c: &str| r[col(hd, c)].parse::<f64>().unwrap();
        for (mine, theirs) in [
            ("classical", "variance"),
            ("classical_low", "ci_low"),
            ("classical_high", "ci_high"),
        ] {
            let (a, b) = (get(row, &h, mine), get(p, &ph, theirs) * si * si);
            assert!(rel(a, b) < 1e-9, "{ch} level {level} {mine}: {a} vs {b}");
        }
    }
    // The GMWM on the published table equals the GMWM on our WV of the raw log: the same
    // ranking and, per model and axis, the same objective and parameters.
    let (h, ours) = csv(&out.join("ranking.csv"));
    let (h2, theirs) = csv(&dir.path().join("out/published/ranking.csv"));
    assert_eq!(ours.len(), 6 * 3);
    assert_eq!(theirs.len(), ours.len());
    for (a, b) in ours.iter().zip(&theirs) {
        assert_eq!(a[col(&h, "channel")], b[col(&h2, "channel")]);
        assert_eq!(a[col(&h, "rank")], b[col(&h2, "rank")], "{a:?} vs {b:?}");
        let (x, y): (f64, f64) = (
            a[col(&h, "objective")].parse().unwrap(),
            b[col(&h2, "objective")].parse().unwrap(),
        );
        assert!(rel(x, y) < 1e-5, "{a:?} vs {b:?}");
    }
    let (h, ours) = csv(&out.join("selected_model.csv"));
    let (_, theirs) = csv(&dir.path().join("out/published/selected_model.csv"));
    assert_eq!(ours.len(), theirs.len());
    for (a, b) in ours.iter().zip(&theirs) {
        let (x, y): (f64, f64) = (
            a[col(&h, "value_si")].parse().unwrap(),
            b[col(&h, "value_si")].parse().unwrap(),
        );
        // (A white noise the fit drives to zero is zero in both.)
        assert!(
            (x - y).abs() <= 1e-4 * x.abs().max(y.abs()),
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn mtig_is_contaminated_and_the_robust_wv_is_chosen() {
    if shared_data("mtig_is_contaminated_and_the_robust_wv_is_chosen").is_none() {
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let o = driftlab(
        repo(),
        &[
            "run",
            "pipelines/mtig-contaminated.toml",
            "-o",
            out.path().to_str().unwrap(),
        ],
    );
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    assert!(
        stdout.contains("contaminated (levels [1, 2, 3, 4, 5, 6] and a spike; using robust wv)"),
        "{stdout}"
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("mtig/characterisation.json")).unwrap(),
    )
    .unwrap();
    let w = &json[0]["wavelet"];
    assert_eq!(w["used"], "robust");
    assert_eq!(w["contamination"]["contaminated"], true);
    // Correct tuning (c = 4.40 at eff 0.6): level-1 robust/classical ≈ 0.45 (0.61 with simts').
    let ratio = w["contamination"]["rows"][0]["ratio"].as_f64().unwrap();
    assert!((ratio - 0.4545).abs() < 2e-3, "{ratio}");
    // The robust WV feeds the GMWM: at level 1, where the robust estimate is less than half
    // the classical one, the selected model's implied WV is near the robust value.
    let level1 = |v: &serde_json::Value| v["variance"][0].as_f64().unwrap();
    let (classical, robust) = (level1(&w["classical"]), level1(&w["robust"]));
    let (h, implied) = csv(&out.path().join("mtig/implied_wv.csv"));
    let total = implied
        .iter()
        .find(|r| {
            r[col(&h, "component")] == "total"
                && r[col(&h, "scale_samples")].parse::<f64>() == Ok(2.0)
        })
        .expect("the implied WV at scale 2");
    let fitted: f64 = total[col(&h, "wv")].parse().unwrap();
    eprintln!("level 1: classical {classical:e}, robust {robust:e}, implied {fitted:e} (rad/s)^2");
    assert!(
        (fitted / robust).ln().abs() < 0.25 * (classical / robust).ln(),
        "implied {fitted:e} vs robust {robust:e} and classical {classical:e}"
    );
    let (_, ranking) = csv(&out.path().join("mtig/ranking.csv"));
    assert_eq!(ranking.len(), 5, "five candidate models ranked");
    assert!(out.path().join("report.html").is_file());
    assert!(out.path().join("report.pdf").is_file());
}

#[test]
fn adis_gyros_are_clean_and_units_carry_through() {
    if shared_data("adis_gyros_are_clean_and_units_carry_through").is_none() {
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let o = driftlab(
        repo(),
        &[
            "run",
            "pipelines/adis16405.toml",
            "-o",
            out.path().to_str().unwrap(),
        ],
    );
    let (stdout, err) = texts(&o);
    assert!(o.status.success(), "{stdout}{err}");
    for unit in ["imu1", "imu2", "imu3", "imu4"] {
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join(unit).join("characterisation.json")).unwrap(),
        )
        .unwrap();
        for k in 0..3 {
            let c = &json[k]["wavelet"]["contamination"];
            // The interval rule finds every gyro clean. The spike scan finds imu4 knocked at
            // t = 4046.05–4046.11 s (0-based samples 404605–404611): its largest residual on
            // five of its six axes (up to 153σ on accel y) falls there; its gyros x and y are
            // therefore contaminated, gyro z (largest residual below the bound) is not.
            assert!(
                c["contaminated_levels"].as_array().unwrap().is_empty(),
                "{unit} gyro {k}"
            );
            let knocked = unit == "imu4" && k < 2;
            assert_eq!(
                c["contaminated"], knocked,
                "{unit} gyro {k}: {}",
                c["spikes"]
            );
            if unit == "imu4" {
                let top = c["spikes"]["largest"][0]["sample"].as_u64().unwrap();
                assert!(
                    (404_600..=404_615).contains(&top) || k == 2,
                    "{unit} gyro {k}: {top}"
                );
            }
        }
        // The ARW read at τ = 1 s: the ADIS16405 datasheet states 2.0 deg/√h; these units
        // read 2.3–2.7 deg/√h (1 deg/√h = (π/180)/60 rad/√s).
        let (h, rows) = csv(&out.path().join(unit).join("noise_terms.csv"));
        let wn = rows
            .iter()
            .find(|r| r[0] == "gyro_x" && r[1] == "WN" && r[2] == "slope")
            .unwrap();
        let si: f64 = wn[col(&h, "value_si")].parse().unwrap();
        let shown: f64 = wn[col(&h, "value")].parse().unwrap();
        assert_eq!(wn[col(&h, "unit")], "deg/√h");
        assert!((shown - si / (1f64.to_radians() / 60.0)).abs() < 1e-9 * shown);
        assert!((2.0..3.0).contains(&shown), "{unit}: {shown}");
        assert!(out.path().join(unit).join("kalibr_imu.yaml").is_file());
        // The whole paper-44 ranking on all six axes, every fit converged.
        let (h, rows) = csv(&out.path().join(unit).join("ranking.csv"));
        assert_eq!(rows.len(), 6 * 44, "{unit}");
        assert!(
            rows.iter().all(|r| r[col(&h, "converged")] == "true"),
            "{unit}"
        );
        // The datasheet model (ARW 2 deg/√h + GM) is evaluated on every axis; the GMWM fit of
        // its own structure always reaches an objective at most the datasheet's.
        let (h, rows) = csv(&out.path().join(unit).join("evaluation.csv"));
        assert_eq!(rows.len(), 6, "{unit}");
        for r in &rows {
            let given: f64 = r[col(&h, "objective_given")].parse().unwrap();
            let fitted: f64 = r[col(&h, "objective_fitted")].parse().unwrap();
            assert!(fitted <= given, "{unit}: {r:?}");
        }
    }
    // The joint fit of the four replicates and the comparison across units.
    let across = out.path().join("across-units");
    let (h, rows) = csv(&across.join("joint_ranking.csv"));
    assert_eq!(rows.len(), 6 * 44);
    assert!(rows.iter().all(|r| r[col(&h, "converged")] == "true"));
    let (h, rows) = csv(&across.join("selection_by_unit.csv"));
    assert_eq!(rows.len(), 5 * 6);
    // Record the choices (see the closing notes): per unit and joint, per axis and sensor.
    for r in &rows {
        eprintln!(
            "{} {}: axis {} ({}), sensor {} ({})",
            r[0],
            r[1],
            r[col(&h, "axis_model")],
            r[col(&h, "axis_index")],
            r[col(&h, "sensor_model")],
            r[col(&h, "sensor_index")]
        );
    }
    // Every accelerometer of every unit needs Gauss–Markov terms: no GM-free model wins.
    assert!(
        rows.iter()
            .filter(|r| r[1].starts_with("accel"))
            .all(|r| r[col(&h, "sensor_model")].contains("GM"))
    );
    let (h, rows) = csv(&across.join("parameters_by_unit.csv"));
    assert!(
        ["imu1", "imu2", "imu3", "imu4", "joint", "sd_of_units"]
            .iter()
            .all(|c| h.iter().any(|x| x == c))
    );
    assert!(!rows.is_empty());
}
