//! The pipeline engine end to end: what re-runs after a change, what a warm run does, the
//! cache surviving SIGKILL, corruption and concurrent runs, `--jobs` not changing results,
//! and the verbs `status`, `explain`, `dag`, `gc` and `report`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::support::{repo, texts};

/// `driftlab` in `dir` with the cache `cache` (the engine's own default is not used, so a
/// test never touches the repository's `pipelines/`).
fn dl(dir: &Path, cache: &Path, args: &[&str]) -> Output {
    let mut all: Vec<&str> = args.to_vec();
    if args[0] != "dag" {
        all.extend(["--cache", cache.to_str().unwrap()]);
    }
    Command::new(env!("CARGO_BIN_EXE_driftlab"))
        .args(&all)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env_remove("RUST_LOG")
        .env_remove("DRIFTLAB_CACHE")
        .output()
        .expect("the driftlab binary runs")
}

/// A run that must succeed: (ids of the stages that ran, counts ran/cached/failed/skipped).
fn run_ok(dir: &Path, cache: &Path, args: &[&str]) -> (Vec<String>, [usize; 4]) {
    let o = dl(dir, cache, args);
    let (out, err) = texts(&o);
    assert!(o.status.success(), "{args:?} failed:\n{out}\n{err}");
    (ran(&err), counts(&err))
}

/// The stages a run's progress log says ran.
fn ran(stderr: &str) -> Vec<String> {
    let mut ids: Vec<String> = stderr
        .lines()
        .filter_map(|l| {
            let (_, rest) = l.split_once("] ")?;
            let (id, what) = rest.split_once(": ")?;
            what.starts_with("ran in").then(|| id.to_owned())
        })
        .collect();
    ids.sort();
    ids
}

/// The counts of the end-of-run line `stages: R ran, C cached, F failed, S skipped`.
fn counts(stderr: &str) -> [usize; 4] {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("stages: "))
        .unwrap_or_else(|| panic!("no summary line in\n{stderr}"));
    let n: Vec<usize> = line
        .split(|c: char| !c.is_ascii_digit() && c != '.')
        .filter(|s| !s.is_empty() && !s.contains('.'))
        .map(|s| s.parse().unwrap())
        .collect();
    [n[0], n[1], n[2], n[3]]
}

/// A temporary folder holding a copy of `pipelines/<name>` (or a fixture) as `p.toml`.
fn workspace(source: &Path) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.toml");
    std::fs::copy(source, &file).unwrap();
    (dir, file)
}

fn four_units() -> PathBuf {
    repo().join("tests/fixtures/four-units.toml")
}

/// Every file under `root` (by relative path) as text, without `summary.txt`'s line naming
/// the output folder, and without the temporary file a killed write may leave (a
/// `.NAME.tmp-PID` beside its target, never read).
fn outputs(root: &Path) -> BTreeMap<String, String> {
    files(root)
        .into_iter()
        .filter(|(name, _)| !name.rsplit('/').next().unwrap().starts_with('.'))
        .map(|(name, bytes)| {
            let text = String::from_utf8_lossy(&bytes)
                .lines()
                .filter(|l| !l.starts_with("written: "))
                .collect::<Vec<_>>()
                .join("\n");
            (name, text)
        })
        .collect()
}

/// Every file under `root`, by relative path.
fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_warm_run_of_four_units_executes_nothing_and_rewrites_the_lock_identically() {
    let (dir, _) = workspace(&four_units());
    let cache = dir.path().join("cache");
    let (first, c1) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert_eq!(c1, [13, 0, 0, 0]);
    assert!(first.contains(&"compare".to_owned()) && first.contains(&"select/u4".into()));
    let lock = cache.join("p.lock");
    let lock1 = std::fs::read(&lock).unwrap();
    let out1 = files(&dir.path().join("out/four"));
    let (second, c2) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert!(second.is_empty(), "{second:?}");
    assert_eq!(c2, [0, 13, 0, 0]);
    assert_eq!(std::fs::read(&lock).unwrap(), lock1);
    assert_eq!(files(&dir.path().join("out/four")), out1);
    // A deleted output comes back from the cache without running anything.
    std::fs::remove_file(dir.path().join("out/four/u2/ranking.csv")).unwrap();
    let (third, _) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert!(third.is_empty());
    assert_eq!(files(&dir.path().join("out/four")), out1);
}

#[test]
fn a_changed_filter_parameter_reruns_that_filter_and_the_report_only() {
    let (dir, _) = workspace(&repo().join("pipelines/demo.toml"));
    let cache = dir.path().join("cache");
    let (_, c) = run_ok(dir.path(), &cache, &["run", "p.toml", "-o", "out"]);
    assert_eq!(c[0], 8);
    // Edit the pipeline file: status names what changed, explain shows only that change.
    let file = dir.path().join("p.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let edited = text.replace(
        "turn_on_bias = { gyro = \"30 deg/h\"",
        "turn_on_bias = { gyro = \"20 deg/h\"",
    );
    assert_ne!(edited, text);
    std::fs::write(&file, edited).unwrap();
    let o = dl(dir.path(), &cache, &["status", "p.toml"]);
    let (status, _) = texts(&o);
    assert_eq!(o.status.code(), Some(1), "{status}");
    assert!(
        status.contains("stale    navigate/sim-mems/extended")
            && status.contains("params.filter.turn_on_bias_sd[0]"),
        "{status}"
    );
    assert!(
        status.contains("fresh    navigate/sim-mems/standard"),
        "{status}"
    );
    assert!(status.contains("6 fresh, 2 stale, 0 missing"), "{status}");
    let o = dl(
        dir.path(),
        &cache,
        &["explain", "p.toml", "navigate/*/extended"],
    );
    let (explain, _) = texts(&o);
    assert!(o.status.success());
    let changes: Vec<&str> = explain
        .lines()
        .skip_while(|l| !l.contains("since the lock file:"))
        .skip(1)
        .collect();
    // Only the bias changed (no float of the other parameters differs by a bit).
    assert_eq!(changes.len(), 1, "{explain}");
    assert!(changes[0].contains("turn_on_bias_sd[0]"), "{explain}");
    let (again, c) = run_ok(dir.path(), &cache, &["run", "p.toml", "-o", "out"]);
    assert_eq!(again, ["navigate/sim-mems/extended", "report"]);
    assert_eq!(c, [2, 6, 0, 0]);
    // An override is recorded in the lock file.
    let set = "outages.convergence_s=100";
    let (_, c) = run_ok(
        dir.path(),
        &cache,
        &["run", "p.toml", "-o", "out", "--set", set],
    );
    assert_eq!(c[2], 0);
    let lock = std::fs::read_to_string(cache.join("p.lock")).unwrap();
    assert!(
        lock.contains("overrides = [\"outages.convergence_s=100\"]"),
        "{lock}"
    );
    assert!(explain.contains("select/sim-mems"), "{explain}");
}

/// Tiny static CSV logs: time and six channels of seeded white noise.
fn write_log(path: &Path, seed: u64) {
    crate::support::write_noise_log(path, seed, 4096);
}

const FILE_UNITS: &str = r#"
[pipeline]
name = "files"
output = "out"

[defaults.static]
rate_hz = 100
gyro = { columns = ["gx", "gy", "gz"], unit = "deg/s" }
accel = { columns = ["ax", "ay", "az"], unit = "m/s^2" }

[[unit]]
id = "a"
static = { path = "a.csv" }

[[unit]]
id = "b"
static = { path = "b.csv" }

[models]
models = ["WN", "WN+RW"]
"#;

#[test]
fn a_changed_static_file_reruns_what_reads_it_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    std::fs::write(dir.path().join("p.toml"), FILE_UNITS).unwrap();
    write_log(&dir.path().join("a.csv"), 1);
    write_log(&dir.path().join("b.csv"), 2);
    let (_, c) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert_eq!(c, [7, 0, 0, 0]);
    // Touching a file without changing it re-hashes it, and runs nothing.
    let a = dir.path().join("a.csv");
    let bytes = std::fs::read(&a).unwrap();
    std::fs::write(&a, &bytes).unwrap();
    let (none, _) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert!(none.is_empty(), "{none:?}");
    write_log(&a, 3);
    let (again, c) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert_eq!(
        again,
        ["characterise/a", "compare", "ingest/a/static", "select/a"]
    );
    assert_eq!(c, [4, 3, 0, 0]);
    let o = dl(
        dir.path(),
        &cache,
        &["explain", "p.toml", "ingest/a/static"],
    );
    let (explain, _) = texts(&o);
    assert!(explain.contains("file:$data/a.csv"), "{explain}");
}

#[test]
fn a_failed_stage_stops_the_run_or_with_keep_going_only_what_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    std::fs::write(dir.path().join("p.toml"), FILE_UNITS).unwrap();
    write_log(&dir.path().join("b.csv"), 2);
    // Unit a's log has a bad cell on line 100.
    write_log(&dir.path().join("a.csv"), 1);
    let a = dir.path().join("a.csv");
    let text = std::fs::read_to_string(&a).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[99] = lines[99].replacen(",", ",x", 1);
    std::fs::write(&a, lines.join("\n") + "\n").unwrap();
    let o = dl(dir.path(), &cache, &["run", "p.toml", "-j", "1"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("stage ingest/a/static failed") && err.contains("a.csv:100"),
        "{err}"
    );
    // Depth 0 ran (both ingests), then the run stopped: nothing of b's beyond its ingest.
    assert_eq!(counts(&err), [1, 0, 1, 5], "{err}");
    assert!(!dir.path().join("out/summary.json").exists());
    let o = dl(dir.path(), &cache, &["run", "p.toml", "--keep-going"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert_eq!(ran(&err), ["characterise/b", "select/b"], "{err}");
    // b's ingest came from the cache; a's three stages and the comparison were skipped.
    assert_eq!(counts(&err), [2, 1, 1, 3], "{err}");
    assert!(dir.path().join("out/b/ranking.csv").is_file());
    assert!(!dir.path().join("out/a").exists());
}

/// Every output of a demo run with `--jobs N` (timings removed), by relative path.
fn demo_outputs(jobs: &str) -> BTreeMap<String, String> {
    let (dir, _) = workspace(&repo().join("pipelines/demo.toml"));
    let cache = dir.path().join("cache");
    run_ok(
        dir.path(),
        &cache,
        &["run", "p.toml", "-o", "out", "-j", jobs],
    );
    files(&dir.path().join("out"))
        .into_iter()
        .filter(|(name, _)| !name.ends_with(".pdf") && !name.ends_with(".html"))
        .map(|(name, bytes)| {
            let text = String::from_utf8(bytes).unwrap();
            let kept: Vec<&str> = text
                .lines()
                .filter(|l| {
                    !l.contains("filter_s")
                        && !l.contains("date_utc")
                        && !l.contains("\"status\": \"computed ")
                        && !l.contains("filter run")
                        && !l.contains("written:")
                })
                .collect();
            (name, kept.join("\n"))
        })
        .collect()
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() {
    let one = demo_outputs("1");
    let two = demo_outputs("2");
    assert_eq!(
        one.keys().collect::<Vec<_>>(),
        two.keys().collect::<Vec<_>>()
    );
    assert!(one.len() > 30, "{} files", one.len());
    for (name, text) in &one {
        assert!(two[name] == *text, "{name} differs between -j 1 and -j 2");
    }
}

/// The four-unit fixture made slow enough to be killed in the middle: hour-long logs.
fn slow_workspace() -> (tempfile::TempDir, PathBuf) {
    let (dir, file) = workspace(&four_units());
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("duration_s = 300", "duration_s = 3600")
        .replace(
            "models = [\"WN\", \"GM+WN\"]",
            "models = [\"WN\", \"GM+WN\", \"2GM+WN\", \"GM+WN+RW\", \"2GM+WN+RW\"]",
        );
    std::fs::write(&file, text).unwrap();
    (dir, file)
}

#[test]
fn a_run_killed_mid_stage_leaves_the_cache_valid_and_the_next_run_finishes_the_rest() {
    let (dir, _) = slow_workspace();
    let cache = dir.path().join("cache");
    let mut child = Command::new(env!("CARGO_BIN_EXE_driftlab"))
        .args([
            "run",
            "p.toml",
            "-j",
            "1",
            "--cache",
            cache.to_str().unwrap(),
        ])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a few stages are recorded, while the rest still run.
    let runs = cache.join("runs");
    let t0 = Instant::now();
    loop {
        // Finished records only, not a record's temporary file being written.
        let n = std::fs::read_dir(&runs).map_or(0, |d| {
            d.filter_map(Result::ok)
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        });
        if n >= 5 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no progress in 120 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before it was killed");
    let (_, c) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert!(c[1] >= 5 && c[0] >= 1 && c[2] == 0, "{c:?}");
    assert_eq!(c[0] + c[1], 13);
    let (none, _) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert!(none.is_empty(), "{none:?}");
    // The resumed run's results equal those of one uninterrupted run.
    let clean = dir.path().join("clean");
    run_ok(dir.path(), &clean, &["run", "p.toml", "-o", "out-clean"]);
    let (resumed, clean) = (
        outputs(&dir.path().join("out/four")),
        outputs(&dir.path().join("out-clean")),
    );
    assert_eq!(
        resumed.keys().collect::<Vec<_>>(),
        clean.keys().collect::<Vec<_>>()
    );
    for (name, text) in &resumed {
        assert!(
            clean[name] == *text,
            "{name} differs from an uninterrupted run"
        );
    }
}

#[test]
fn a_corrupted_object_is_detected_and_its_stage_recomputed() {
    let (dir, _) = workspace(&four_units());
    let cache = dir.path().join("cache");
    run_ok(dir.path(), &cache, &["run", "p.toml"]);
    let out = files(&dir.path().join("out/four"));
    // Flip one byte of the object holding u3's ranking table (same size, other content).
    let want = &out["u3/ranking.csv"];
    let hash = blake3::hash(want).to_hex().to_string();
    let object = cache.join("objects").join(&hash[..2]).join(&hash[2..]);
    let mut bytes = std::fs::read(&object).unwrap();
    bytes[10] ^= 0x20;
    std::fs::write(&object, bytes).unwrap();
    std::fs::remove_file(dir.path().join("out/four/u3/ranking.csv")).unwrap();
    let (again, _) = run_ok(dir.path(), &cache, &["run", "p.toml"]);
    assert_eq!(again, ["select/u3"]);
    assert_eq!(files(&dir.path().join("out/four")), out);
}

#[test]
fn concurrent_runs_on_one_cache_wait_for_each_other() {
    let (dir, _) = workspace(&four_units());
    let cache = dir.path().join("cache");
    let spawn = |out: &str| {
        Command::new(env!("CARGO_BIN_EXE_driftlab"))
            .args([
                "run",
                "p.toml",
                "-o",
                out,
                "--cache",
                cache.to_str().unwrap(),
            ])
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("out-a"), spawn("out-b"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success());
    let (ea, eb) = (texts(&a).1, texts(&b).1);
    // One computed everything, the other found it cached once it had the lock.
    let mut c = [counts(&ea), counts(&eb)];
    c.sort();
    assert_eq!(c, [[0, 13, 0, 0], [13, 0, 0, 0]], "{ea}\n{eb}");
    assert!(outputs(&dir.path().join("out-a")) == outputs(&dir.path().join("out-b")));
}

#[test]
fn status_dag_dry_run_only_force_gc_and_report_from_the_cache() {
    let (dir, _) = workspace(&repo().join("pipelines/demo.toml"));
    let cache = dir.path().join("cache");
    // Before any run: everything missing (exit 1), the report refuses (exit 6).
    let o = dl(dir.path(), &cache, &["status", "p.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(texts(&o).0.contains("0 fresh, 0 stale, 8 missing"));
    let o = dl(dir.path(), &cache, &["report", "p.toml", "-o", "out"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(6), "{err}");
    assert!(err.contains("select/sim-mems (never run)"), "{err}");
    // The graph.
    let o = dl(dir.path(), &cache, &["dag", "p.toml", "--dot"]);
    let dot = texts(&o).0;
    assert!(dot.starts_with("digraph driftlab {"), "{dot}");
    assert!(dot.contains("\"select/sim-mems\" -> \"navigate/sim-mems/extended\";"));
    // A dry run executes nothing.
    let o = dl(
        dir.path(),
        &cache,
        &["run", "p.toml", "-o", "out", "--dry-run"],
    );
    let (_, err) = texts(&o);
    assert!(o.status.success());
    assert!(err.contains("dry run: 8 of 8 stages would run"), "{err}");
    assert!(!dir.path().join("out").exists());
    // --only runs the stage and what it reads, nothing downstream, and no summary.
    let (only, _) = run_ok(
        dir.path(),
        &cache,
        &["run", "p.toml", "-o", "out", "--only", "select"],
    );
    assert_eq!(
        only,
        [
            "calibrate/sim-mems",
            "characterise/sim-mems",
            "ingest/sim-mems/static",
            "select/sim-mems"
        ]
    );
    assert!(!dir.path().join("out/summary.json").exists());
    run_ok(dir.path(), &cache, &["run", "p.toml", "-o", "out"]);
    let o = dl(dir.path(), &cache, &["status", "p.toml"]);
    assert!(o.status.success(), "{}", texts(&o).0);
    // --force re-executes a cached stage.
    let (forced, _) = run_ok(
        dir.path(),
        &cache,
        &["run", "p.toml", "-o", "out", "--force", "report"],
    );
    assert_eq!(forced, ["report"]);
    // The report from cached results only, in one format.
    std::fs::remove_file(dir.path().join("out/report.html")).unwrap();
    let (rendered, _) = run_ok(
        dir.path(),
        &cache,
        &["report", "p.toml", "-o", "out", "--format", "html"],
    );
    assert_eq!(rendered, ["report"]);
    assert!(dir.path().join("out/report.html").is_file());
    // gc keeps what the lock names (now the html-only report), so the next run renders the
    // full report again.
    let o = dl(dir.path(), &cache, &["gc", "p.toml"]);
    let (gc, err) = texts(&o);
    assert!(o.status.success(), "{err}");
    assert!(gc.contains("removed") && gc.contains("kept"), "{gc}");
    let (none, _) = run_ok(dir.path(), &cache, &["run", "p.toml", "-o", "out"]);
    assert!(none.is_empty() || none == ["report"], "{none:?}");
    // An unknown stage pattern names the stages there are.
    let o = dl(dir.path(), &cache, &["run", "p.toml", "--only", "selekt"]);
    let (_, err) = texts(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("no stage matches `selekt`") && err.contains("select/sim-mems"));
}

/// `text` with blake3 hashes (keys: 64 hex digits; shortened input hashes: 12) masked.
fn masked(text: &str) -> String {
    let mut out = String::new();
    for word in text.split_inclusive(|c: char| !c.is_ascii_hexdigit()) {
        let hex = word.trim_end_matches(|c: char| !c.is_ascii_hexdigit());
        let tail = &word[hex.len()..];
        match hex.len() {
            64 => out.push_str("[key]"),
            12 if hex.chars().any(|c| c.is_ascii_digit()) => out.push_str("[hash]"),
            _ => out.push_str(hex),
        }
        out.push_str(tail);
    }
    out
}

#[test]
fn status_explain_and_dag_print_what_they_printed_before() {
    let (dir, _) = workspace(&repo().join("pipelines/demo.toml"));
    let cache = dir.path().join("cache");
    let out = |args: &[&str]| masked(&texts(&dl(dir.path(), &cache, args)).0);
    insta::assert_snapshot!("dag", out(&["dag", "p.toml"]));
    insta::assert_snapshot!("dag_dot", out(&["dag", "p.toml", "--dot"]));
    insta::assert_snapshot!("status_before_a_run", out(&["status", "p.toml"]));
    run_ok(dir.path(), &cache, &["run", "p.toml", "-o", "out"]);
    insta::assert_snapshot!("status_after_a_run", out(&["status", "p.toml"]));
    insta::assert_snapshot!(
        "explain_select",
        out(&["explain", "p.toml", "select/sim-mems"])
    );
}

#[test]
fn a_study_is_the_same_for_any_jobs_and_a_new_realisation_count_reruns_only_the_study() {
    // nav-sim with a small study: 1 and 2 jobs give byte-identical study tables (the
    // realisations run in parallel, each on its own seed); then a new realisation count
    // re-runs the study and the report and nothing else.
    let (dir, file) = workspace(&repo().join("pipelines/nav-sim.toml"));
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str("\n[study]\nrealisations = 4\nseed = 300\n");
    std::fs::write(&file, &text).unwrap();
    let mut tables = Vec::new();
    for jobs in ["1", "2"] {
        let cache = tempfile::tempdir().unwrap();
        let out = format!("out{jobs}");
        let (ran_ids, _) = run_ok(
            dir.path(),
            cache.path(),
            &["run", "p.toml", "-o", &out, "--jobs", jobs],
        );
        assert!(ran_ids.contains(&"study/mems".to_owned()), "{ran_ids:?}");
        let nav = dir.path().join(&out).join("mems/navigation");
        tables.push(
            [
                "study.csv",
                "paired.csv",
                "consistency.csv",
                "realisations.csv",
            ]
            .map(|f| std::fs::read(nav.join(f)).unwrap()),
        );
    }
    assert!(
        tables[0] == tables[1],
        "study tables differ between --jobs 1 and 2"
    );
    let cache = tempfile::tempdir().unwrap();
    run_ok(dir.path(), cache.path(), &["run", "p.toml", "-o", "out"]);
    std::fs::write(&file, text.replace("realisations = 4", "realisations = 5")).unwrap();
    let (ran_ids, [_, cached, failed, _]) =
        run_ok(dir.path(), cache.path(), &["run", "p.toml", "-o", "out"]);
    assert_eq!(ran_ids, ["report", "study/mems"]);
    assert_eq!(failed, 0);
    assert!(cached >= 5, "{cached} cached");
    let rows = std::fs::read_to_string(dir.path().join("out/mems/navigation/study.csv")).unwrap();
    assert!(rows.lines().nth(1).unwrap().contains(",5,"), "{rows}");
}
