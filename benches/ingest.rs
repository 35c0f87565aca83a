//! Benchmark: one ADIS16405 static log (1,000,000 rows × 6 columns, CSV.gz, 5.3 MB) into SI
//! arrays, through the same path as `driftlab run`. Prints the median and range of several
//! runs (the machine is shared; medians, not single timings).
//!
//! Run: `cargo bench --locked --bench ingest` (needs ../shared/data).

use std::path::Path;

use driftlab::config;
use driftlab::stages::load_imu;

#[path = "support/timing.rs"]
mod timing;
use timing::time;

fn main() {
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/adis16405.toml");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if !data.is_dir() {
        eprintln!(
            "skipping the ingest benchmark: {} not found",
            data.display()
        );
        return;
    }
    let p =
        config::load(&pipeline, &config::LoadOptions::default()).expect("adis16405.toml is valid");
    let source = p.units[0].static_log.as_ref().expect("a static source");
    time("ingest adis16405/imu1.csv.gz (1e6 rows x 6)", 7, || {
        let (log, _) = load_imu(source).expect("ingests");
        assert_eq!(log.len(), 1_000_000);
    });
}
