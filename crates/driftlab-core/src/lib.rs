//! driftlab's numerics floor: everything that computes, nothing that reads a file.
//!
//! - [`stochastic`]: the process catalogue, models as data, ACF / Gauss–Markov fit, Allan
//!   variance and its noise terms, classical and robust Haar wavelet variance, the
//!   contamination test, the GMWM and the Wavelet Information Criterion;
//! - [`calibration`]: six-position / multi-position and rate-table calibration;
//! - [`nav`]: the INS mechanisation, the error-state Kalman filters and their outage
//!   evaluation;
//! - [`sim`]: simulated static logs, calibration sessions and drives;
//! - [`imu_log`], [`position_log`]: the in-memory logs the numerics take.
//!
//! Slices and nalgebra types in, plain serialisable structs out; SI units (per sample where an
//! estimator works per sample). No polars, typst, plotters, minijinja or clap: the `driftlab`
//! package (CLI, pipelines, cache, report) and the Python package are two front ends over
//! this crate.

pub mod calibration;
#[doc(hidden)]
pub mod float_bytes;
pub mod imu_log;
pub mod nav;
pub mod position_log;
pub mod sim;
#[doc(hidden)]
pub mod static_str;
pub mod stochastic;
#[cfg(any(test, feature = "test-data"))]
#[doc(hidden)]
pub mod test_data;
