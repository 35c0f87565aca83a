//! Benchmark of `--executor slurm` against the local executor on the same pipelines, through
//! the `driftlab` binary (its jobs run that binary): a 16-unit fleet (16 simulated one-hour
//! static logs at 100 Hz, paper-44 ranked by WIC, the comparison across units: 49 stages)
//! and a one-unit chain (ingest → characterise → select, a few seconds in all) whose extra
//! wall time through Slurm, divided by its three stages, is the overhead per stage.
//! Needs a cluster (`eval "$(.ci/slurm-cluster env)"` after `.ci/slurm-cluster up`).
//! Run: `cargo build --release --locked && cargo bench --locked --bench cluster`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The `driftlab` binary beside this benchmark's (`target/release/deps/cluster-…`).
fn driftlab() -> PathBuf {
    let exe = std::env::current_exe().expect("the benchmark's path");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/release")
        .join("driftlab");
    assert!(
        bin.is_file(),
        "build the binary first: cargo build --release --locked"
    );
    bin
}

/// A pipeline of `units` simulated one-hour static logs with the model set `models`.
fn pipeline(dir: &Path, units: usize, duration_s: u32, models: &str) -> PathBuf {
    let mut t = format!("[pipeline]\nname = \"fleet\"\noutput = \"out\"\n\n[models]\n{models}\n");
    for u in 1..=units {
        t.push_str(&format!(
            "\n[[unit]]\nid = \"u{u:02}\"\n[unit.static.simulate]\nrate_hz = 100\n\
             duration_s = {duration_s}\nseed = {u}\ngravity = \"9.80665 m/s^2\"\n\
             gyro = {{ wn = \"0.3 deg/√h\", gm = [{{ sigma = \"0.005 deg/s\", tau = \"20 s\" }}], rw = \"3 deg/h^1.5\" }}\n\
             accel = {{ wn = \"0.05 m/s/√h\", gm = [{{ sigma = \"0.5 mg\", tau = \"60 s\" }}] }}\n"
        ));
    }
    let file = dir.join("p.toml");
    std::fs::write(&file, t).unwrap();
    file
}

/// Wall time [s] of one cold run (fresh cache) with `executor`.
fn cold_run(dir: &Path, executor: &str, n: usize) -> f64 {
    let cache = dir.join(format!("cache-{executor}-{n}"));
    let start = Instant::now();
    let o = Command::new(driftlab())
        .args(["run", "p.toml", "--executor", executor, "--cache"])
        .arg(&cache)
        .args(["-o", &format!("out-{executor}-{n}")])
        .current_dir(dir)
        .output()
        .expect("driftlab runs");
    let wall = start.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(cache);
    wall
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    if Command::new("sinfo")
        .arg("-h")
        .output()
        .map_or(true, |o| !o.status.success())
    {
        println!("skipping the cluster benchmark: no Slurm cluster answers (`sinfo` fails)");
        return;
    }
    let runs = 3;
    for (label, units, duration_s, models, stages) in [
        (
            "one-unit chain (3 stages)",
            1,
            600,
            "models = [\"WN\", \"GM+WN\"]",
            3.0,
        ),
        (
            "16-unit fleet, paper-44 (49 stages)",
            16,
            3600,
            "set = \"paper-44\"",
            49.0,
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        pipeline(dir.path(), units, duration_s, models);
        let mut local = Vec::new();
        let mut slurm = Vec::new();
        for n in 0..runs {
            local.push(cold_run(dir.path(), "local", n));
            slurm.push(cold_run(dir.path(), "slurm", n));
        }
        let (l, s) = (median(local.clone()), median(slurm.clone()));
        println!(
            "{label:<40} local median {l:>7.2} s {local:.2?}  slurm median {s:>7.2} s {slurm:.2?}  \
             ratio {:.2}, extra {:.2} s per stage",
            s / l,
            (s - l) / stages
        );
    }
}
