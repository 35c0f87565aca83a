//! driftlab: inertial sensor stochastic error modelling and INS/GNSS outage evaluation.
//!
//! Data flow (see the README and `../shared/DESIGN.md`):
//!
//! ```text
//! pipeline.toml ─ config (parse + validate, spans kept) ─► Pipeline
//!   └─► run: for every unit and source, the ingest stage reads a file (io) or simulates
//!       a log (sim) into an SI ImuLog / PositionLog, checks it, and summarises it
//!       └─► summary.json / summary.txt in the output folder (atomic writes)
//! ```
//!
//! Numerics (`stochastic`, `sim`) are pure: slices in, structs out. `io` is the only module
//! that touches polars. The library API serves the binary and the tests; it is not stable.

pub mod atomic_write;
pub mod cache;
pub mod calibration;
pub mod cli;
pub mod config;
pub mod engine;
pub mod imu_log;
pub mod io;
pub mod nav;
pub mod position_log;
pub mod report;
pub mod run;
pub mod sim;
pub mod stages;
pub mod static_str;
pub mod stochastic;
#[cfg(test)]
mod test_data;
