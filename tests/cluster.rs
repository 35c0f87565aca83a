//! `--executor slurm` against a real Slurm cluster: the one-node cluster `.ci/run` starts
//! (`.ci/slurm-cluster`), reached through `SLURM_CONF`. These tests run when
//! `DRIFTLAB_SLURM=1` and skip with a message otherwise; with it set, a cluster that does not
//! answer is a failure.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use crate::support::{texts, write_noise_log};

/// Whether the cluster tests run here; panics when they should but no cluster answers.
fn cluster(test: &str) -> bool {
    if std::env::var("DRIFTLAB_SLURM").as_deref() != Ok("1") {
        eprintln!("skipping {test}: DRIFTLAB_SLURM is not 1 (no Slurm cluster for the tests)");
        return false;
    }
    let sinfo = Command::new("sinfo").arg("-h").output();
    assert!(
        sinfo.as_ref().is_ok_and(|o| o.status.success()),
        "DRIFTLAB_SLURM=1 but `sinfo` fails ({sinfo:?}): is SLURM_CONF set to a running cluster?"
    );
    true
}

/// `driftlab` in `dir` with the cache `cache`.
fn dl(dir: &Path, cache: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_driftlab"))
        .args(args)
        .args(["--cache", cache.to_str().unwrap()])
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env_remove("RUST_LOG")
        .output()
        .expect("the driftlab binary runs")
}

/// `units` file units of seeded noise (unit `u07` gets seed 7, …), a two-model set and the
/// comparison across units.
fn workspace(units: usize, models: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut toml = format!(
        "[pipeline]\nname = \"fleet\"\noutput = \"out\"\n\n[defaults.static]\nrate_hz = 100\n\
         gyro = {{ columns = [\"gx\", \"gy\", \"gz\"], unit = \"deg/s\" }}\n\
         accel = {{ columns = [\"ax\", \"ay\", \"az\"], unit = \"m/s^2\" }}\n\n\
         [models]\n{models}\n"
    );
    for u in 1..=units {
        toml.push_str(&format!(
            "\n[[unit]]\nid = \"u{u:02}\"\nstatic = {{ path = \"u{u:02}.csv\" }}\n"
        ));
        write_noise_log(&dir.path().join(format!("u{u:02}.csv")), u as u64, 8192);
    }
    std::fs::write(dir.path().join("p.toml"), toml).unwrap();
    dir
}

/// Every file under `root` (relative path → text), with run dates, blake3 hashes and
/// measured times masked.
fn outputs(root: &Path) -> BTreeMap<String, String> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, root, out);
            } else {
                let text = String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned();
                let masked: String = text
                    .lines()
                    .filter(|l| !l.contains("filter_s") && !l.contains("filter run"))
                    .map(|l| mask(l) + "\n")
                    .collect();
                out.insert(p.strip_prefix(root).unwrap().display().to_string(), masked);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// `line` with every run of ≥ 12 hex digits (keys, hashes) and every UTC stamp masked.
fn mask(line: &str) -> String {
    let mut out = String::new();
    let mut run = String::new();
    for c in line.chars().chain(std::iter::once(' ')) {
        if c.is_ascii_hexdigit() {
            run.push(c);
            continue;
        }
        out.push_str(if run.len() >= 12 { "[hex]" } else { &run });
        run.clear();
        out.push(c);
    }
    out.pop();
    // 2026-12-18T11:45:25Z → [utc]
    let mut masked = String::new();
    let b = out.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let is_stamp = i + 20 <= b.len()
            && b[i + 4] == b'-'
            && b[i + 10] == b'T'
            && b[i + 19] == b'Z'
            && b[i..i + 4].iter().all(u8::is_ascii_digit);
        if is_stamp {
            masked.push_str("[utc]");
            i += 20;
        } else {
            masked.push(b[i] as char);
            i += 1;
        }
    }
    masked
}

/// How many stage jobs a run says it submitted.
fn submitted(stderr: &str) -> usize {
    stderr
        .lines()
        .find_map(|l| {
            l.strip_prefix("submitted ")?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no `submitted N stage jobs` line in:\n{stderr}"))
}

const TWO_MODELS: &str = "models = [\"WN\", \"WN+RW\"]";

#[test]
fn sixteen_units_through_slurm_equal_the_local_run_and_a_second_submission_submits_nothing() {
    if !cluster("sixteen_units_through_slurm_equal_the_local_run") {
        return;
    }
    let (local, slurm) = (workspace(16, TWO_MODELS), workspace(16, TWO_MODELS));
    let o = dl(
        local.path(),
        &local.path().join("cache"),
        &["run", "p.toml"],
    );
    assert!(o.status.success(), "{}", texts(&o).1);
    let cache = slurm.path().join("cache");
    let o = dl(
        slurm.path(),
        &cache,
        &["run", "p.toml", "--executor", "slurm"],
    );
    let (_, err) = texts(&o);
    assert!(o.status.success(), "{err}");
    // 16 × (ingest, characterise, select) + compare.
    assert_eq!(submitted(&err), 49, "{err}");
    assert!(
        err.contains("stages: 49 ran, 0 cached, 0 failed, 0 skipped"),
        "{err}"
    );
    let (a, b) = (
        outputs(&local.path().join("out")),
        outputs(&slurm.path().join("out")),
    );
    assert_eq!(a.len(), b.len());
    for (path, text) in &a {
        assert_eq!(Some(text), b.get(path), "{path} differs");
    }
    // Nothing is missing: nothing is submitted.
    let o = dl(
        slurm.path(),
        &cache,
        &["run", "p.toml", "--executor", "slurm"],
    );
    let (_, err) = texts(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(submitted(&err), 0, "{err}");
    assert!(err.contains("stages: 0 ran, 49 cached"), "{err}");
}

#[test]
fn a_bad_cell_fails_its_job_and_the_other_units_complete() {
    if !cluster("a_bad_cell_fails_its_job_and_the_other_units_complete") {
        return;
    }
    let dir = workspace(16, TWO_MODELS);
    let bad = dir.path().join("u07.csv");
    let text = std::fs::read_to_string(&bad).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[99] = lines[99].replacen(',', ",x", 1);
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let cache = dir.path().join("cache");
    let o = dl(
        dir.path(),
        &cache,
        &["run", "p.toml", "--executor", "slurm"],
    );
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    // The failed stage names its job, its exit status and the end of its stderr.
    let failed = err
        .lines()
        .find(|l| l.starts_with("stage ingest/u07/static failed: job "))
        .unwrap_or_else(|| panic!("{err}"));
    assert!(failed.contains("failed with exit code 3"), "{failed}");
    assert!(err.contains("u07.csv:100"), "{err}");
    // 15 units complete; u07's characterise and select and the comparison are skipped.
    assert!(
        err.contains("stages: 45 ran, 0 cached, 1 failed, 3 skipped"),
        "{err}"
    );
    for u in (1..=16).filter(|&u| u != 7) {
        assert!(
            dir.path()
                .join(format!("out/u{u:02}/ranking.csv"))
                .is_file()
        );
    }
    assert!(!dir.path().join("out/u07").exists());
}

/// The job id of stage `stage` in the jobs file of `cache` (not by job name: other tests on
/// the same cluster have jobs of the same stage names).
fn job_of(cache: &Path, stage: &str) -> String {
    let jobs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("jobs/p.json")).unwrap()).unwrap();
    let entry = jobs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .rev()
        .find(|e| e["stage"] == stage)
        .unwrap_or_else(|| panic!("no job of {stage}: {jobs}"));
    entry["job"]["id"].as_str().unwrap().to_owned()
}

/// The state of job `id` in the queue (`PENDING`, `RUNNING`, …), `None` once it has ended.
fn queued(id: &str) -> Option<String> {
    let o = Command::new("squeue")
        .args(["-h", "-o", "%T", "-j", id])
        .output()
        .ok()?;
    let state = String::from_utf8_lossy(&o.stdout).trim().to_owned();
    (state == "PENDING" || state == "RUNNING").then_some(state)
}

#[test]
fn a_job_cancelled_mid_run_is_redone_by_the_next_run() {
    if !cluster("a_job_cancelled_mid_run_is_redone_by_the_next_run") {
        return;
    }
    // paper-44 on two units: selections that run for seconds, long enough to cancel one.
    let dir = workspace(2, "set = \"paper-44\"");
    let cache = dir.path().join("cache");
    let o = dl(
        dir.path(),
        &cache,
        &["run", "p.toml", "--executor", "slurm", "--detach"],
    );
    let (_, err) = texts(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(submitted(&err), 7, "{err}");
    assert!(err.contains("7 submitted as cluster jobs"), "{err}");
    // Cancel select/u01 once it runs.
    let clock = Instant::now();
    let job = job_of(&cache, "select/u01");
    loop {
        match queued(&job).as_deref() {
            Some("RUNNING") => break,
            Some(_) if clock.elapsed() < Duration::from_secs(300) => {
                std::thread::sleep(Duration::from_millis(100));
            }
            other => panic!("select/u01 (job {job}) never ran: {other:?}"),
        }
    }
    assert!(
        Command::new("scancel")
            .arg(&job)
            .status()
            .unwrap()
            .success()
    );
    // Wait until the rest has ended (the comparison, reading u01, is cancelled with it).
    let rest = [job_of(&cache, "select/u02"), job_of(&cache, "compare")];
    while rest.iter().any(|j| queued(j).is_some()) {
        assert!(
            clock.elapsed() < Duration::from_secs(300),
            "the jobs never ended"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = Command::new(env!("CARGO_BIN_EXE_driftlab"))
        .args(["status", "p.toml", "--cache", cache.to_str().unwrap()])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let (status, _) = texts(&o);
    assert!(
        status.contains("missing  select/u01") && status.contains(&format!("job {job} cancelled")),
        "{status}"
    );
    // The next run submits exactly what is missing: the cancelled selection and the comparison.
    let o = dl(
        dir.path(),
        &cache,
        &["run", "p.toml", "--executor", "slurm"],
    );
    let (_, err) = texts(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(submitted(&err), 2, "{err}");
    assert!(err.contains("stages: 2 ran, 5 cached, 0 failed"), "{err}");
    assert!(dir.path().join("out/u01/ranking.csv").is_file());
    assert!(dir.path().join("out/summary.json").is_file());
}

#[test]
fn two_concurrent_submissions_run_each_stage_once() {
    if !cluster("two_concurrent_submissions_run_each_stage_once") {
        return;
    }
    let dir = workspace(4, TWO_MODELS);
    let cache: PathBuf = dir.path().join("cache");
    let start = |out: &str| {
        Command::new(env!("CARGO_BIN_EXE_driftlab"))
            .args(["run", "p.toml", "--executor", "slurm", "-o", out])
            .args(["--cache", cache.to_str().unwrap()])
            .current_dir(dir.path())
            .env("NO_COLOR", "1")
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (start("out-a"), start("out-b"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (ea, eb) = (texts(&a).1, texts(&b).1);
    assert!(a.status.success() && b.status.success(), "{ea}\n{eb}");
    // 4 × 3 + compare = 13 stages, submitted once between the two runs.
    assert_eq!(submitted(&ea) + submitted(&eb), 13, "{ea}\n{eb}");
    let jobs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("jobs/p.json")).unwrap()).unwrap();
    assert_eq!(jobs["jobs"].as_array().unwrap().len(), 13);
    assert_eq!(
        outputs(&dir.path().join("out-a")).len(),
        outputs(&dir.path().join("out-b")).len()
    );
}
