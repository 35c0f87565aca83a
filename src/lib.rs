//! driftlab: inertial sensor stochastic error modelling and INS/GNSS outage evaluation.
//!
//! Data flow (see the README and `../shared/DESIGN.md`):
//!
//! ```text
//! pipeline.toml ─ config (parse + validate, spans kept) ─► Pipeline
//!   └─► engine::run::<stages::Stages>: plan the stage instances (one per kind, unit and
//!       filter variant), key each by content, take what the cache holds, run the rest
//!       depth by depth in parallel:
//!         calibrate ─► ingest (file via io, or sim) ─► characterise ─► select / evaluate
//!         ─► joint, compare;  ingest ─► drive ─► navigate (nav)  ─►  report (report)
//!   └─► every stage's artefacts, summary.json / summary.txt and the lock file, written
//!       atomically into the output folder
//! ```
//!
//! Layers, each importing only those below it: the numerics (`stochastic`, `calibration`,
//! `nav`, `sim`; pure: slices in, structs out) and the in-memory logs (`imu_log`,
//! `position_log`), all in the `driftlab-core` crate (`crates/driftlab-core`); `config` (the
//! typed pipeline); `io` (the only module that touches polars); `cache`; `engine` (generic over the stage kinds); `stages` (one file per kind:
//! plan, body, typed result, writers); `report` (the document, reading typed stage results).
//!
//! The public API is what the binary, the integration tests and the benchmarks use: loading
//! a pipeline ([`config`]), running and inspecting it ([`run`], [`engine`]), the numerics,
//! and the stage entry points the benchmarks time. It is not stable.

mod atomic_write;
pub mod cache;
mod calendar;
pub mod cli;
pub mod config;
mod display;
pub mod engine;
pub mod io;
mod report;
pub mod stages;
mod suggest;

// The numerics live in the core crate; re-exported under their old paths, so
// `driftlab::stochastic::…` (and `crate::stochastic::…` inside this package) keep working.
#[cfg(test)]
use driftlab_core::test_data;
pub use driftlab_core::{calibration, imu_log, nav, position_log, sim, stochastic};
use driftlab_core::{float_bytes, static_str};

use config::Pipeline;
use engine::{EngineError, Locations, RunOptions, RunOutcome};

/// Run pipeline `p` with driftlab's stage kinds (see [`engine::run`]).
///
/// # Errors
/// See [`EngineError`]; failing stages are in [`RunOutcome::errors`].
pub fn run(
    p: &Pipeline,
    at: &Locations,
    opts: &RunOptions,
) -> Result<RunOutcome<stages::Stages>, EngineError> {
    engine::run::<stages::Stages>(p, at, opts)
}
