//! Command-line interface (clap derive). `main.rs` turns these into library calls.

use std::path::PathBuf;

use crate::config::LoadOptions;

use clap::{Parser, Subcommand};

/// Exit codes, shown in `--help` and the README.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  success (for `check`: the pipeline is valid)
  1  the pipeline file has mistakes (each is shown with its file, line and column)
  2  command-line usage error, or the pipeline file cannot be read
  3  an input data file is missing, unreadable or fails a check (file, line and column shown)
  4  an output file could not be written, or the report could not be rendered
  5  an analysis could not run on the data (the channel and the reason are shown)";

/// driftlab: inertial sensor error models and INS/GNSS outage performance from one TOML
/// pipeline.
///
/// A pipeline file declares IMU units and their sources: static logs for stochastic
/// characterisation (files with declared columns and units, or a seeded `simulate` block),
/// drive logs, GNSS and reference positions. `driftlab check` validates it; `driftlab run`
/// ingests or simulates every source, checks it and writes a summary into the output folder.
#[derive(Debug, Parser)]
#[command(name = "driftlab", version, after_long_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// More log output on stderr (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
}

/// The verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Parse and validate a pipeline file without reading any data.
    ///
    /// Reports every mistake found (unknown keys with a "did you mean", wrong types, unknown
    /// units, bad values, missing files), each pointing at its line and column.
    /// Example: `driftlab check pipelines/demo.toml`
    #[command(after_long_help = EXIT_CODES)]
    Check {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        #[command(flatten)]
        source: SourceArgs,
    },
    /// Ingest or simulate every source of a pipeline and write the ingestion summary.
    ///
    /// Without PIPELINE, runs the embedded demo pipeline (simulated sources only, no data
    /// needed), with outputs under ./out/demo. Writes `summary.json` and `summary.txt` into
    /// the pipeline's output folder (atomically: a run that is interrupted leaves the previous
    /// summary intact).
    /// Example: `driftlab run pipelines/demo.toml`
    #[command(after_long_help = EXIT_CODES)]
    Run {
        /// The pipeline file (TOML); the embedded demo when omitted.
        pipeline: Option<PathBuf>,
        /// Write outputs here instead of the pipeline's `output` folder.
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
        #[command(flatten)]
        source: SourceArgs,
    },
}

/// What the command line changes in the pipeline file.
#[derive(Debug, clap::Args)]
pub struct SourceArgs {
    /// Resolve data paths against DIR instead of the pipeline's `data_root` (or its folder).
    /// The environment variable DRIFTLAB_DATA_ROOT does the same; this flag wins.
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
    /// Override a key of the pipeline file, e.g. `--set models.set=paper-44`,
    /// `--set unit.imu1.static.rate_hz=200` (array elements by `id` or index). Repeatable;
    /// values are TOML, or else strings.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

impl SourceArgs {
    /// The load options these arguments (and DRIFTLAB_DATA_ROOT) ask for.
    pub fn options(&self) -> LoadOptions {
        LoadOptions {
            data_root: self
                .data_root
                .clone()
                .or_else(|| std::env::var_os("DRIFTLAB_DATA_ROOT").map(PathBuf::from)),
            overrides: self.overrides.clone(),
        }
    }
}
