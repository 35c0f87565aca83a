//! A corrupted sample never passes silently (issue 26): the new user's case — a three-axis
//! gyro CSV of 20,000 samples at 100 Hz, white noise σ = 1e-3 rad/s, and one bad cell at
//! sample 777 (0-based; line 779) of `gy` — with its exact messages.

use std::path::Path;

use crate::support::{driftlab, texts};

const PIPELINE: &str = r#"[pipeline]
name = "bad-input"
output = "out"
[[unit]]
id = "imu1"
[unit.static]
path = "log.csv"
time = { column = "t" }
rate_hz = 100
gyro = { columns = ["gx", "gy", "gz"], unit = "rad/s" }
"#;

/// The log with `cell` as the text of sample 777 of `gy` (`None`: a spike of `spike` rad/s
/// added to the noise there instead).
fn write_log(path: &Path, cell: Option<&str>, spike: f64) {
    // Seeded Gaussian noise: a 64-bit LCG and the Box–Muller transform.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut gauss = || {
        let (u, v) = (uniform(), uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let mut t = String::from("t,gx,gy,gz\n");
    for i in 0..20_000 {
        let mut v: Vec<String> = (0..3).map(|_| format!("{:.7e}", 1e-3 * gauss())).collect();
        if i == 777 {
            v[1] = match cell {
                Some(c) => c.to_owned(),
                None => format!("{:.7e}", v[1].parse::<f64>().unwrap() + spike),
            };
        }
        t.push_str(&format!("{:.2},{}\n", i as f64 * 0.01, v.join(",")));
    }
    std::fs::write(path, t).unwrap();
}

/// `driftlab run` on the log with sample 777 of `gy` replaced: (exit code, stderr with the
/// folder redacted, the folder).
fn run_with(cell: Option<&str>, spike: f64, extra: &str) -> (i32, String, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    write_log(&dir.path().join("log.csv"), cell, spike);
    std::fs::write(dir.path().join("p.toml"), format!("{PIPELINE}{extra}")).unwrap();
    let o = driftlab(dir.path(), &["run", "p.toml"]);
    let (_, err) = texts(&o);
    let err = err.replace(&dir.path().display().to_string(), "[dir]");
    // The run time in the progress lines varies.
    let err: String = err
        .lines()
        .map(|l| match l.rfind(" — ") {
            Some(i) if l.ends_with(" s") => format!("{} — [time] s\n", &l[..i]),
            _ => format!("{l}\n"),
        })
        .collect();
    (o.status.code().unwrap(), err, dir)
}

#[test]
fn a_1e308_sample_is_a_located_input_error() {
    let (code, err, _dir) = run_with(Some("1e308"), 0.0, "");
    assert_eq!(code, 3, "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn a_1e200_sample_is_a_located_input_error() {
    let (code, err, _dir) = run_with(Some("1e200"), 0.0, "");
    assert_eq!(code, 3, "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn a_nan_sample_is_a_located_input_error() {
    let (code, err, _dir) = run_with(Some("NaN"), 0.0, "");
    assert_eq!(code, 3, "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn a_flagged_1e308_sample_stops_at_the_statistic_it_breaks() {
    // Kept on request, it makes the standard deviation infinite: an analysis error (exit 5)
    // naming the channel, the quantity and the sample.
    let (code, err, _dir) = run_with(Some("1e308"), 0.0, "out_of_range = \"flag\"\n");
    assert_eq!(code, 5, "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn a_50_sigma_spike_is_reported_as_contamination() {
    let (code, err, dir) = run_with(None, 0.05, "");
    assert_eq!(code, 0, "{err}");
    let summary = std::fs::read_to_string(dir.path().join("out/summary.txt")).unwrap();
    let lines: Vec<&str> = summary
        .lines()
        .filter(|l| l.contains("contaminat") || l.contains("spikes:") || l.contains("checks:"))
        .collect();
    insta::assert_snapshot!(lines.join("\n"));
    // The robust WV is the one the models use for gyro_y only.
    let json = std::fs::read_to_string(dir.path().join("out/imu1/characterisation.json")).unwrap();
    let results: serde_json::Value = serde_json::from_str(&json).unwrap();
    let used: Vec<&str> = results
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["wavelet"]["used"].as_str().unwrap())
        .collect();
    assert_eq!(used, ["classical", "robust", "classical"]);
}
