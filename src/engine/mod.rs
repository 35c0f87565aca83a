//! The pipeline engine: a [`Plan`](plan::Plan) of stage instances (per kind, unit and
//! filter variant) with their dependencies, keyed by content ([`keys`]), executed where the
//! cache has no fresh result ([`execute::run`]), and inspected without running anything
//! ([`inspect`]: `status`, `explain`, `dag`, `gc`).
//!
//! Conventions are DVC's and Snakemake's: a cache folder of objects by hash beside the
//! pipeline (`.driftlab-cache/`), a lock file beside it (`<stem>.lock`, like `dvc.lock`)
//! recording every stage's key, parameters, input hashes and outputs, `status` saying what
//! is stale and why, `run --dry-run` like `snakemake -n`.

pub mod execute;
pub mod inspect;
pub mod keys;
pub mod outputs;
pub mod plan;
pub mod progress;
pub mod slurm;

use std::path::{Path, PathBuf};

use crate::cache::{CacheError, LockMode, LockOptions, PipelineLock, StageKey, Store};
use crate::run::RunError;

pub use execute::{RunOptions, RunOutcome, run};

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

/// Why the engine could not do what was asked (a failing stage is a [`RunError`] in
/// [`RunOutcome::errors`] instead, unless it stops the run's summary).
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
    /// Writing the summary after the stages failed.
    #[error(transparent)]
    Run(RunError),
}

/// Open the cache folder for `mode` (exclusive for a run, shared for inspection), saying
/// so on stderr while another run holds it.
pub(crate) fn open_store(dir: &Path, mode: LockMode) -> Result<Store, CacheError> {
    let opts = match mode {
        LockMode::Exclusive => LockOptions::exclusive(),
        LockMode::Shared => LockOptions::shared(),
    };
    Store::open(dir, &opts, |msg| eprintln!("{msg}"))
}

/// Why a stage without a cached result must run: what changed since the lock file's
/// entry, or that it never ran.
pub(crate) fn lock_reason(lock: Option<&PipelineLock>, id: &str, key: &StageKey) -> String {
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
