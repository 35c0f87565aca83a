//! Command-line interface (clap derive). `main.rs` turns these into library calls.

use std::path::PathBuf;

use crate::config::LoadOptions;
use crate::config::pipeline::ReportFormat;

use clap::{Parser, Subcommand};

/// Exit codes, shown in `--help` and the README.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  success (for `check`: the pipeline is valid)
  1  the pipeline file has mistakes (each is shown with its file, line and column)
  2  command-line usage error, or the pipeline file cannot be read
  3  an input data file is missing, unreadable or fails a check (file, line and column shown)
  4  an output file, the cache or the lock file could not be written, or the report could
     not be rendered
  5  an analysis could not run on the data (the channel and the reason are shown)
  6  `report`: results it needs are missing or stale in the cache (the stages are named)

`status` exits 1 when any stage is stale or missing.";

/// driftlab: inertial sensor error models and INS/GNSS outage performance from one TOML
/// pipeline.
///
/// A pipeline file declares IMU units and their sources (static logs for stochastic
/// characterisation, drive logs, GNSS and reference positions: files with declared columns
/// and units, or seeded simulations), the analyses, the model set, the filter variants, the
/// outages and the report. `driftlab check` validates it; `driftlab run` plans its stages
/// (calibrate, ingest, characterise, select, evaluate, joint, compare, navigate, report),
/// runs those whose inputs or parameters changed and takes the others from the cache
/// (`.driftlab-cache/` beside the pipeline; `<stem>.lock` records what ran).
/// `status`, `explain` and `dag` show the stages without running them.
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
    /// Run the stages of a pipeline whose results are not cached, and write the outputs.
    ///
    /// Without PIPELINE, runs the embedded demo pipeline (simulated sources only, no data
    /// needed), with outputs under ./out/demo. A stage runs when its key — its kind and
    /// algorithm version, resolved parameters, the content of the files it reads and the
    /// keys of the stages it reads — has no result in the cache; everything else comes
    /// from the cache, so a second run with nothing changed executes nothing. Every output is
    /// written atomically, and a run killed at any point leaves the cache valid: the next
    /// run redoes only the unfinished stages.
    ///
    /// Stage patterns (for --only, --force): an id (`select/imu1`), a kind (`navigate`), or
    /// a `*` wildcard (`navigate/*/extended`); `driftlab dag PIPELINE` lists the ids.
    /// With `--executor slurm`, each stage to run becomes a Slurm job (`sbatch`, with
    /// `afterok` dependencies on the jobs of the stages it reads) running this binary on that
    /// one stage against the cache, which must be on a filesystem every node sees (as must
    /// this binary, the data and the output folder). The command shows the jobs pending /
    /// running / ended and waits; Ctrl-C cancels the jobs it submitted. With `--detach` it
    /// returns after submitting and `driftlab status` shows where the jobs stand. Resources
    /// per stage kind come from the kinds' defaults and `[executor.slurm]` in the pipeline.
    ///
    /// Examples: `driftlab run pipelines/demo.toml`,
    /// `driftlab run p.toml --only select/imu1 --dry-run`, `driftlab run p.toml --force report`,
    /// `driftlab run p.toml --executor slurm --cache /shared/driftlab-cache`
    #[command(after_long_help = EXIT_CODES)]
    Run {
        #[command(flatten)]
        target: Target,
        /// Run only the stages matching PATTERN (and those they read), no summary.
        #[arg(long, value_name = "PATTERN")]
        only: Vec<String>,
        /// Execute the stages matching PATTERN even when their result is cached.
        #[arg(long, value_name = "PATTERN")]
        force: Vec<String>,
        /// Execute every stage even when cached.
        #[arg(long)]
        force_all: bool,
        /// Show which stages would run and why, then stop (like `snakemake -n`).
        #[arg(short = 'n', long)]
        dry_run: bool,
        /// Threads for stages and their numerics (default: every core). Results do not
        /// depend on it.
        #[arg(short, long, value_name = "N")]
        jobs: Option<usize>,
        /// After a failed stage, go on with every stage that does not read it.
        #[arg(short, long)]
        keep_going: bool,
        /// Where the stages run: `local` (threads of this process) or `slurm` (one job per
        /// stage on the Slurm cluster this machine submits to).
        #[arg(long, value_enum, default_value = "local")]
        executor: ExecutorArg,
        /// The Slurm partition of the jobs (wins over `[executor.slurm] partition`).
        #[arg(long, value_name = "P")]
        slurm_partition: Option<String>,
        /// Further `sbatch` options for every job, one string (e.g. "--account=lab --qos=low").
        #[arg(long, value_name = "ARGS", allow_hyphen_values = true)]
        slurm_args: Option<String>,
        /// With `--executor slurm`: return once the jobs are submitted.
        #[arg(long)]
        detach: bool,
        /// Internal: this process is the job of one stage of a cluster run.
        #[arg(long, hide = true)]
        as_job: bool,
    },
    /// Say which stages are fresh, stale or missing, with one reason each; run nothing.
    ///
    /// Exits 1 when any stage is stale or missing, so `driftlab status p.toml || driftlab
    /// run p.toml` works in scripts.
    #[command(after_long_help = EXIT_CODES)]
    Status {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        #[command(flatten)]
        source: SourceArgs,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// Show a stage's cache key: its parameters, its inputs with their hashes, and what
    /// changed since the lock file.
    ///
    /// Example: `driftlab explain pipelines/adis16405.toml select/imu1`
    #[command(after_long_help = EXIT_CODES)]
    Explain {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        /// A stage id, kind or `*` pattern.
        stage: String,
        #[command(flatten)]
        source: SourceArgs,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// List the stages with what each reads (indented by depth), or a Graphviz graph.
    ///
    /// Example: `driftlab dag pipelines/demo.toml --dot | dot -Tsvg > dag.svg`
    #[command(after_long_help = EXIT_CODES)]
    Dag {
        /// The pipeline file (TOML).
        pipeline: PathBuf,
        /// Print a Graphviz `digraph` instead of text.
        #[arg(long)]
        dot: bool,
        #[command(flatten)]
        source: SourceArgs,
    },
    /// Remove from the cache everything the pipelines' lock files do not name.
    ///
    /// The cache is that of the first PIPELINE (or --cache); pass every pipeline that
    /// shares it. Without PIPELINE: the embedded demo's cache in the current folder.
    #[command(after_long_help = EXIT_CODES)]
    Gc {
        /// The pipelines whose results to keep.
        pipelines: Vec<PathBuf>,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// Render the report from cached results only (nothing else is computed).
    ///
    /// Says which stages are missing or stale if the cache cannot supply every result the
    /// report needs (exit 6). Works also for a pipeline without `[report]` (default options).
    /// Example: `driftlab report pipelines/adis16405.toml --format html`
    #[command(after_long_help = EXIT_CODES)]
    Report {
        #[command(flatten)]
        target: Target,
        /// Formats to render, comma-separated: html, pdf (default: the pipeline's).
        #[arg(long, value_name = "LIST", value_delimiter = ',')]
        format: Vec<ReportFormat>,
    },
}

/// The pipeline a run or a report is about, where its outputs go, and what changes it.
/// `--executor`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExecutorArg {
    Local,
    Slurm,
}

#[derive(Debug, clap::Args)]
pub struct Target {
    /// The pipeline file (TOML); the embedded demo when omitted.
    pub pipeline: Option<PathBuf>,
    /// Write outputs here instead of the pipeline's `output` folder.
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub source: SourceArgs,
    #[command(flatten)]
    pub cache: CacheArgs,
}

/// Where the cache is.
#[derive(Debug, clap::Args)]
pub struct CacheArgs {
    /// Use the cache folder DIR (and keep the lock file in it) instead of `.driftlab-cache/`
    /// and `<stem>.lock` beside the pipeline. DRIFTLAB_CACHE does the same; this flag wins.
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
}

impl CacheArgs {
    /// The cache folder asked for, if any.
    pub fn dir(&self) -> Option<PathBuf> {
        self.cache
            .clone()
            .or_else(|| std::env::var_os("DRIFTLAB_CACHE").map(PathBuf::from))
    }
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
