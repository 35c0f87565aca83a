//! Benchmark of whole pipeline runs through the engine (in process: load and validate the
//! pipeline file, plan, key, run or restore): the embedded demo cold (fresh cache: every
//! stage runs) and warm (nothing changed: every stage from the cache), the four-unit test
//! pipeline, and `adis16405.toml` (four real 1e6-sample logs, when ../shared/data is
//! present; one cold run). Targets (issues 7 and 9): demo cold < 60 s, warm re-run of a 4-unit
//! pipeline < 0.3 s. Run: `cargo bench --locked --bench pipeline`.

use std::path::Path;

use driftlab::config::{self, LoadOptions};
use driftlab::engine::{Locations, RunOptions};
use driftlab::run;

#[path = "support/timing.rs"]
mod timing;
use timing::time;

/// One run of the pipeline file `file` with cache `cache`, outputs in `out`.
fn run_once(file: &Path, cache: &Path, out: &Path) {
    let mut p = config::load(file, &LoadOptions::default()).expect("a valid pipeline");
    p.output = out.to_path_buf();
    let at = Locations::new(Some(file), Some(cache.to_path_buf()));
    let outcome = run(&p, &at, &RunOptions::default()).expect("the run completes");
    assert!(outcome.errors.is_empty());
}

fn main() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut pipelines = vec![
        ("demo", repo.join("pipelines/demo.toml"), 3),
        ("four units", repo.join("tests/fixtures/four-units.toml"), 3),
    ];
    if repo.join("../shared/data").is_dir() {
        pipelines.push(("adis16405", repo.join("pipelines/adis16405.toml"), 1));
    } else {
        println!("skipping adis16405: ../shared/data not found");
    }
    for (name, file, cold_runs) in pipelines {
        let out = dir.path().join(name);
        let mut n = 0;
        time(
            &format!("{name}: cold run (fresh cache)"),
            cold_runs,
            || {
                n += 1;
                run_once(&file, &dir.path().join(format!("{name}-cache-{n}")), &out);
            },
        );
        let cache = dir.path().join(format!("{name}-cache-{n}"));
        time(&format!("{name}: warm re-run (all cached)"), 9, || {
            run_once(&file, &cache, &out)
        });
    }
}
