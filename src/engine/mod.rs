//! The pipeline engine, generic over the stage kinds it runs (a [`Catalogue`]; driftlab's is
//! `Stages` in the stages module): a [`Plan`](plan::Plan) of stage instances with their
//! dependencies, keyed by content ([`keys`]), executed where the cache has no fresh result
//! ([`execute::run`]), and inspected without running anything ([`inspect`]: `status`,
//! `explain`, `dag`, `gc`). It knows no stage body and nothing of the report.
//!
//! Conventions are DVC's and Snakemake's: a cache folder of objects by hash beside the
//! pipeline (`.driftlab-cache/`), a lock file beside it (`<stem>.lock`, like `dvc.lock`)
//! recording every stage's key, parameters, input hashes and outputs, `status` saying what
//! is stale and why, `run --dry-run` like `snakemake -n`.

pub(crate) mod cluster;
pub(crate) mod execute;
pub(crate) mod inspect;
pub(crate) mod keys;
pub(crate) mod outputs;
pub(crate) mod plan;
mod progress;
pub mod slurm;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::cache::{CacheError, LockMode, LockOptions, PipelineLock, StageKey, Store};
use crate::config::Pipeline;
pub use cluster::{ClusterOptions, Resources};
pub use execute::{Executor, Failure, RunOptions, RunOutcome, run};
pub use inspect::{StageStatus, State, dag, explain, gc, status, status_text};
pub use outputs::{Ctx, Named, OutputError, Outputs, ResultError};
pub use plan::{Plan, Planner, Stage};

/// What the engine needs of a stage id: a text form (`select/imu1`) for the lock file, the
/// command line and messages that parses back, and equality.
pub trait Id: Clone + Eq + fmt::Display + FromStr + fmt::Debug + Send + Sync {}

impl<T: Clone + Eq + fmt::Display + FromStr + fmt::Debug + Send + Sync> Id for T {}

/// A set of stage kinds: how a pipeline is planned into stage instances, how one instance
/// runs, and the summary of a complete run.
pub trait Catalogue {
    /// Identifies a stage instance.
    type Id: Id;
    /// Why a stage (or the summary) failed.
    type Error: std::error::Error + Send + Sync + 'static;
    /// What a complete run sums up to (printed and written by the caller's choice).
    type Summary;

    /// Every stage instance of `p`, dependencies first.
    fn plan(p: &Pipeline) -> Plan<Self::Id>;

    /// What a job of stage `id` asks a cluster for (cores, memory, time), unless the
    /// pipeline says otherwise.
    fn resources(id: &Self::Id) -> Resources;

    /// Run stage `id`, reading the results of the stages it depends on through `ctx`.
    ///
    /// # Errors
    /// Whatever the stage's body reports.
    fn run(ctx: &Ctx<'_, Self::Id>, id: &Self::Id) -> Result<Outputs, Self::Error>;

    /// The summary of a run whose every stage has a result, with its files (path relative
    /// to the output folder → bytes).
    ///
    /// # Errors
    /// A result that cannot be read.
    fn summary(ctx: &Ctx<'_, Self::Id>) -> Result<(Self::Summary, Named), Self::Error>;
}

/// Where a pipeline's cache and lock file live.
#[derive(Clone, Debug)]
pub struct Locations {
    /// The cache folder.
    pub cache: PathBuf,
    /// The lock file.
    pub lock: PathBuf,
}

impl Locations {
    /// The defaults: `.driftlab-cache/` and `<stem>.lock` beside the pipeline file. With a
    /// `cache` folder given (`--cache`, `DRIFTLAB_CACHE`) both live in it, so runs with
    /// separate caches never share a lock file. The embedded demo (no file) uses
    /// `./.driftlab-cache/` and keeps its lock file there.
    pub fn new(pipeline: Option<&Path>, cache: Option<PathBuf>) -> Self {
        let stem = pipeline
            .and_then(|p| p.file_stem())
            .map_or_else(|| "demo".into(), |s| s.to_string_lossy().into_owned());
        match (cache, pipeline) {
            (Some(dir), _) => Locations {
                lock: dir.join(format!("{stem}.lock")),
                cache: dir,
            },
            (None, Some(file)) => Locations {
                cache: Store::default_dir(file),
                lock: PipelineLock::path_for(file),
            },
            (None, None) => {
                let dir = PathBuf::from(Store::DEFAULT_DIR);
                Locations {
                    lock: dir.join(format!("{stem}.lock")),
                    cache: dir,
                }
            }
        }
    }
}

/// Why the engine could not do what was asked (a failing stage is reported in
/// [`RunOutcome::errors`] instead).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum EngineError {
    /// The cache or the lock file could not be read or written.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// A stage pattern of `--only`, `--force` or `explain` matches no stage.
    #[error("no stage matches `{pattern}`")]
    #[diagnostic(help("the stages of this pipeline: {known}"))]
    UnknownStage { pattern: String, known: String },
    /// `driftlab report` needs results that are not in the cache.
    #[error("the report needs results that are missing or stale in the cache:\n  {}", stages.join("\n  "))]
    #[diagnostic(help("run `driftlab run` on the pipeline first"))]
    NotCached { stages: Vec<String> },
    /// A cached stage's files could not be put into the output folder.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The cluster executor could not submit, follow or cancel its jobs.
    #[error("cluster: {0}")]
    Cluster(String),
}

/// Open the cache folder for `mode` (exclusive for a run, shared for inspection), saying
/// so on stderr while another run holds it.
fn open_store(dir: &Path, mode: LockMode) -> Result<Store, CacheError> {
    let opts = match mode {
        LockMode::Exclusive => LockOptions::exclusive(),
        LockMode::Shared => LockOptions::shared(),
        LockMode::Delegated => LockOptions {
            mode,
            ..LockOptions::exclusive()
        },
    };
    Store::open(dir, &opts, |msg| eprintln!("{msg}"))
}

/// Why a stage without a cached result must run: what changed since the lock file's
/// entry, or that it never ran.
fn lock_reason(lock: Option<&PipelineLock>, id: &str, key: &StageKey) -> String {
    let Some(entry) = lock.and_then(|l| l.stages.get(id)) else {
        return "never run".to_owned();
    };
    if entry.key == key.hex() {
        return "its outputs are not in the cache (removed, or another cache folder)".into();
    }
    match entry.key_doc().diff(key.doc()).first() {
        Some(change) => format!("changed: {change}"),
        None => "its lock entry was edited".to_owned(),
    }
}
