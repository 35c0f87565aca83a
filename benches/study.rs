//! Benchmark of the Monte-Carlo navigation study (issue 15): `pipelines/paper.toml`'s
//! `study/spatial-sim` with its 50 realisations of the 30-minute 200 Hz drive and two filter
//! variants (the ACF standard, 15 states, and the WIC-selected extended, 39 states: 36 M
//! filter epochs in all), re-executed on a warm cache so that only the study runs. Target:
//! < 60 s on this 2-core machine. Prints the median over three runs and the filter epochs
//! per second per core. Run: `cargo bench --locked --bench study`.

use std::path::Path;

use driftlab::config::{self, LoadOptions};
use driftlab::engine::{Locations, RunOptions};
use driftlab::run;

#[path = "support/timing.rs"]
mod timing;
use timing::time;

/// The variants benchmarked (paper.toml's `table2` variant is left out).
const VARIANTS: [&str; 2] = ["standard", "extended"];

fn main() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let file = repo.join("pipelines/paper.toml");
    let mut p = config::load(&file, &LoadOptions::default()).expect("paper.toml is valid");
    p.output = dir.path().join("out");
    p.report = None;
    let nav = p.navigation.as_mut().expect("paper.toml has navigation");
    nav.filters.retain(|f| VARIANTS.contains(&f.name.as_str()));
    let study = p.study.as_ref().expect("paper.toml has a [study]");
    let realisations = study.realisations as f64;
    let at = Locations::new(Some(&file), Some(dir.path().join("cache")));
    // Everything once (the static log, its selection, the drive), then the study alone.
    let outcome = run(&p, &at, &RunOptions::default()).expect("the run completes");
    assert!(outcome.errors.is_empty());
    let force = RunOptions {
        force: vec!["study".into()],
        ..RunOptions::default()
    };
    let runs = 3;
    let mut walls = Vec::with_capacity(runs);
    time(
        "paper.toml study: 50 realisations × 2 variants",
        runs,
        || {
            let start = std::time::Instant::now();
            let outcome = run(&p, &at, &force).expect("the study runs");
            assert!(outcome.errors.is_empty());
            walls.push(start.elapsed().as_secs_f64());
        },
    );
    walls.sort_by(f64::total_cmp);
    let epochs = realisations * VARIANTS.len() as f64 * 1800.0 * 200.0;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    println!(
        "{:.1} M filter epochs; {:.2e} epochs per second per core (median run, {cores} cores)",
        epochs / 1e6,
        epochs / walls[runs / 2] / cores
    );
}
