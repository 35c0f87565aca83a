//! Helpers: run the binary, find the shared data, read a run's summary.

use std::path::{Path, PathBuf};
use std::process::Output;

/// The repository root.
pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A static CSV log of `rows` samples at 100 Hz: time and six channels of seeded uniform
/// noise in [−0.5, 0.5) (columns `t, gx, gy, gz, ax, ay, az`).
pub fn write_noise_log(path: &Path, seed: u64, rows: usize) {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut t = String::from("t,gx,gy,gz,ax,ay,az\n");
    for i in 0..rows {
        let v: Vec<String> = (0..6).map(|_| format!("{:.6}", next())).collect();
        t.push_str(&format!("{:.2},{}\n", i as f64 * 0.01, v.join(",")));
    }
    std::fs::write(path, t).unwrap();
}

/// Whether `variable` is set to something other than empty or `0`.
fn flag(variable: &str) -> bool {
    std::env::var_os(variable).is_some_and(|v| !v.is_empty() && v != "0")
}

/// `../shared/data` beside the repository, or `None` (with a message) when it is absent —
/// a failure instead when `DRIFTLAB_REQUIRE_DATA` is set (CI always has the data).
pub fn shared_data(test: &str) -> Option<PathBuf> {
    let p = repo().join("../shared/data");
    if p.is_dir() {
        return Some(p);
    }
    let why = format!("{test}: ../shared/data not found at {}", p.display());
    assert!(
        !flag("DRIFTLAB_REQUIRE_DATA"),
        "{why}, and DRIFTLAB_REQUIRE_DATA is set"
    );
    eprintln!("skipping {why}");
    None
}

/// Say that `test` skips because the external program `tool` is missing — or fail when
/// `DRIFTLAB_REQUIRE_TOOLS` is set (CI installs them).
pub fn skip_without(tool: &str, test: &str) {
    let why = format!("{test}: `{tool}` not installed (apt-get install chromium poppler-utils)");
    assert!(
        !flag("DRIFTLAB_REQUIRE_TOOLS"),
        "{why}, and DRIFTLAB_REQUIRE_TOOLS is set"
    );
    eprintln!("skipping {why}");
}

/// Run `driftlab` with arguments in `dir`, with a cache of its own (removed afterwards)
/// unless the arguments name one with `--cache`.
pub fn driftlab(dir: &Path, args: &[&str]) -> Output {
    let cache = tempfile::tempdir().unwrap();
    std::process::Command::new(env!("CARGO_BIN_EXE_driftlab"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env("DRIFTLAB_CACHE", cache.path())
        .env_remove("RUST_LOG")
        .output()
        .expect("the driftlab binary runs")
}

/// Text of stdout and stderr.
pub fn texts(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run a pipeline of `pipelines/` into a temporary output folder and parse `summary.json`.
pub fn run_pipeline(name: &str) -> (serde_json::Value, tempfile::TempDir) {
    run_pipeline_with(name, &[])
}

/// [`run_pipeline`] with `--set KEY=VALUE` overrides.
pub fn run_pipeline_with(name: &str, sets: &[&str]) -> (serde_json::Value, tempfile::TempDir) {
    let out = tempfile::tempdir().unwrap();
    let pipeline = repo().join("pipelines").join(name);
    let mut args = vec![
        "run",
        pipeline.to_str().unwrap(),
        "-o",
        out.path().to_str().unwrap(),
    ];
    for set in sets {
        args.extend(["--set", set]);
    }
    let o = driftlab(repo(), &args);
    let (stdout, stderr) = texts(&o);
    assert!(
        o.status.success(),
        "{name} {sets:?} failed:\n{stdout}\n{stderr}"
    );
    let json = std::fs::read_to_string(out.path().join("summary.json")).unwrap();
    (serde_json::from_str(&json).unwrap(), out)
}

/// The stats of channel `ch` of IMU source `k` of unit `u` in a summary.
pub fn channel<'a>(
    s: &'a serde_json::Value,
    u: usize,
    k: usize,
    ch: &str,
) -> &'a serde_json::Value {
    s["units"][u]["imu"][k]["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["channel"] == ch)
        .unwrap_or_else(|| panic!("no channel {ch}"))
}

/// A JSON number as f64.
pub fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The rows of a CSV artefact, split into cells (header first).
pub fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

/// Column `name` of `rows` as numbers (rows 1..).
pub fn csv_col(rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = rows[0]
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", rows[0]));
    rows[1..].iter().map(|r| r[i].parse().unwrap()).collect()
}
