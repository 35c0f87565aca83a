//! The one integration-test binary: runs the real `driftlab` binary on pipelines.

mod bad_input;
mod calibrate;
mod characterise;
mod cli;
mod cluster;
mod data;
mod engine;
mod errors;
mod layout;
mod navigate;
mod paper;
mod report;
mod select;
mod support;
