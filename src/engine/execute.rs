//! `driftlab run`: plan the stages, key them, take what the cache holds, execute the rest
//! depth by depth (the stages of one depth in parallel on `--jobs` threads), write every
//! stage's files into the output folder as it finishes, then the summary and the lock file.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use super::cluster::{self, ClusterOptions, ClusterRun};
use super::outputs::{Ctx, OutputError, Results, object_files, record_files};
use super::plan::Plan;
use super::progress::{Outcome, Progress, summary as progress_summary};
use super::{Catalogue, EngineError, Id, Locations, keys::keys, lock_reason, open_store};
use crate::atomic_write::write_atomic;
use crate::cache::{CacheError, FileHasher, LockMode, PipelineLock, RunRecord, StageKey, Store};
use crate::config::Pipeline;

/// What `driftlab run` was asked to do.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Run only the stages matching these patterns (and what they read).
    pub only: Vec<String>,
    /// Execute the stages matching these patterns even when cached.
    pub force: Vec<String>,
    /// Execute every stage even when cached.
    pub force_all: bool,
    /// Print what would run and why, execute nothing.
    pub dry_run: bool,
    /// Threads for the stages and their numerics (default: all cores).
    pub jobs: Option<usize>,
    /// After a failure, go on with the stages that do not read the failed one.
    pub keep_going: bool,
    /// Refuse to execute any stage but those matched by `only` (`driftlab report`): they
    /// must all be cached and fresh.
    pub cached_inputs_only: bool,
    /// Where the stages run.
    pub executor: Executor,
    /// This process is the job of one stage of a cluster run (`--as-job`): it writes under
    /// its coordinator's lock ([`crate::cache::LockMode::Delegated`]), computes only the
    /// stages of `only` (the rest must be cached) and leaves the lock file to the coordinator.
    pub as_job: bool,
}

/// Where a run's stages execute.
#[derive(Clone, Debug, Default)]
pub enum Executor {
    /// Threads of this process (`--jobs`).
    #[default]
    Local,
    /// Jobs of the Slurm cluster this machine submits to.
    Slurm(ClusterOptions),
}

/// What a run of the stages of catalogue `C` did.
pub struct RunOutcome<C: Catalogue> {
    /// Every stage considered, with how it ended (or, for a dry run, would: `Ran(0)`).
    pub stages: Vec<(String, Outcome)>,
    /// The failures, in the order they happened (`summary` when the summary failed).
    pub errors: Vec<(String, Failure<C::Error>)>,
    /// The summary, when every stage of the pipeline has a result (not with `--only`).
    pub summary: Option<C::Summary>,
    /// The dry run's plan, or the end-of-run summary of the stages, for stderr.
    pub report: String,
}

/// Why a stage failed: its own error, or storing what it produced.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum Failure<E: std::error::Error + 'static> {
    /// The stage's body (or the summary) failed.
    #[error(transparent)]
    Stage(E),
    /// Its outputs could not be stored in the cache.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// Its files could not be written to the output folder.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Its cluster job failed (or ended without a result in the cache).
    #[error("job {job}: {state}{}", stderr_tail(stderr))]
    Job {
        job: String,
        state: String,
        /// The command's exit code, when the scheduler knows it.
        exit: Option<i32>,
        /// The last lines of the job's standard error.
        stderr: Vec<String>,
    },
}

/// `lines` as an indented block after a colon, or nothing.
fn stderr_tail(lines: &[String]) -> String {
    if lines.is_empty() {
        return String::new();
    }
    format!("; the end of its stderr:\n    {}", lines.join("\n    "))
}

/// Resolve stage patterns to indices; an unknown pattern is an error naming the stages.
pub(super) fn resolve<I: Id>(
    plan: &Plan<I>,
    patterns: &[String],
) -> Result<Vec<usize>, EngineError> {
    let mut out = BTreeSet::new();
    for pat in patterns {
        let hits = plan.matching(pat);
        if hits.is_empty() {
            return Err(EngineError::UnknownStage {
                pattern: pat.clone(),
                known: plan.id_list(),
            });
        }
        out.extend(hits);
    }
    Ok(out.into_iter().collect())
}

/// Run pipeline `p` with the stage kinds of `C`.
///
/// # Errors
/// [`EngineError`] when the cache or lock file cannot be used, a pattern matches no stage,
/// or (`cached_inputs_only`) results are missing; failing stages are in
/// [`RunOutcome::errors`].
pub fn run<C: Catalogue>(
    p: &Pipeline,
    at: &Locations,
    opts: &RunOptions,
) -> Result<RunOutcome<C>, EngineError> {
    let clock = Instant::now();
    let plan = C::plan(p);
    let targets = resolve(&plan, &opts.only)?;
    let forced = resolve(&plan, &opts.force)?;
    let mode = if opts.dry_run {
        LockMode::Shared
    } else if opts.as_job {
        LockMode::Delegated
    } else {
        LockMode::Exclusive
    };
    let store = open_store(&at.cache, mode)?;
    let hasher = store.file_hasher()?;
    let keys = keys(&plan, p, &hasher)?;
    let needed = if opts.only.is_empty() {
        vec![true; plan.stages.len()]
    } else {
        plan.with_ancestors(&targets)
    };
    let old_lock = PipelineLock::read(&at.lock)?;
    let ids: Vec<String> = plan.stages.iter().map(|s| s.id.to_string()).collect();
    let results = Results::new(&store, ids.clone());
    let mut to_run = vec![false; plan.stages.len()];
    let mut plan_lines = String::new();
    for i in 0..plan.stages.len() {
        if !needed[i] {
            continue;
        }
        let cached = if opts.force_all || forced.contains(&i) {
            None
        } else {
            store.get(keys[i].hex())?
        };
        let why = match cached {
            Some(record) => {
                results.cached(i, record);
                "cached".to_owned()
            }
            None => {
                to_run[i] = true;
                if opts.force_all || forced.contains(&i) {
                    "forced".to_owned()
                } else {
                    lock_reason(old_lock.as_ref(), &ids[i], &keys[i])
                }
            }
        };
        plan_lines.push_str(&format!(
            "  {:<6} {:<40} {why}\n",
            if to_run[i] { "run" } else { "fresh" },
            ids[i]
        ));
    }
    if opts.cached_inputs_only || opts.as_job {
        let stale: Vec<String> = (0..plan.stages.len())
            .filter(|&i| to_run[i] && !targets.contains(&i))
            .map(|i| {
                format!(
                    "{} ({})",
                    ids[i],
                    lock_reason(old_lock.as_ref(), &ids[i], &keys[i])
                )
            })
            .collect();
        if !stale.is_empty() {
            return Err(EngineError::NotCached { stages: stale });
        }
    }
    let count = to_run.iter().filter(|&&r| r).count();
    if opts.dry_run {
        let n = needed.iter().filter(|&&x| x).count();
        return Ok(RunOutcome {
            stages: (0..plan.stages.len())
                .filter(|&i| needed[i])
                .map(|i| {
                    let o = if to_run[i] {
                        Outcome::Ran(0.0)
                    } else {
                        Outcome::Cached
                    };
                    (ids[i].clone(), o)
                })
                .collect(),
            errors: Vec::new(),
            summary: None,
            report: format!(
                "dry run: {count} of {n} stages would run, {} are fresh\n{plan_lines}",
                n - count
            ),
        });
    }
    let progress = Progress::new(count);
    let ctx = Ctx::new(p, &plan, &results, &hasher).with_progress(&progress);
    let mut outcomes: Vec<Option<Outcome>> = vec![None; plan.stages.len()];
    for i in 0..plan.stages.len() {
        if needed[i] && !to_run[i] {
            outcomes[i] = Some(Outcome::Cached);
        }
    }
    let mut detached = false;
    let errors = match &opts.executor {
        Executor::Local => {
            let local = Local {
                ctx: &ctx,
                results: &results,
                keys: &keys,
                ids: &ids,
                store: &store,
                progress: &progress,
            };
            local.execute::<C>(&to_run, &mut outcomes, opts)
        }
        Executor::Slurm(cluster_opts) => {
            let run = ClusterRun {
                p,
                at,
                plan: &plan,
                ids: &ids,
                keys: &keys,
                store: &store,
                to_run: &to_run,
                progress: &progress,
            };
            let done = run_on_slurm::<C>(&run, cluster_opts)?;
            detached = done.detached;
            for (i, record) in done.records {
                results.cached(i, record);
            }
            for (i, o) in done.outcomes {
                outcomes[i] = Some(o);
            }
            done.errors
        }
    };
    let mut errors = errors;
    // Cached stages (and those a cluster job ran): their files into the output folder (only
    // those that differ).
    for (i, o) in outcomes.iter().enumerate() {
        let from_cache = *o == Some(Outcome::Cached)
            || (matches!(o, Some(Outcome::Ran(_))) && !matches!(opts.executor, Executor::Local));
        if from_cache {
            let record = results.record(i).expect("a cached stage has its record");
            restore(&store, &hasher, &p.output, &record)?;
        }
    }
    let mut summary = None;
    if opts.only.is_empty() && errors.is_empty() && !detached {
        match C::summary(&ctx) {
            Ok((s, files)) => {
                for (rel, bytes) in files {
                    write_output(&p.output, &rel, &bytes)?;
                }
                summary = Some(s);
            }
            Err(e) => errors.push(("summary".to_owned(), Failure::Stage(e))),
        }
    }
    if !opts.as_job {
        write_lock(p, at, &ids, &keys, &results, old_lock)?;
    }
    hasher.save()?;
    let stages: Vec<(String, Outcome)> = (0..plan.stages.len())
        .filter_map(|i| Some((ids[i].clone(), outcomes[i].clone()?)))
        .collect();
    let report = progress_summary(&stages, clock.elapsed().as_secs_f64());
    Ok(RunOutcome {
        stages,
        errors,
        summary,
        report,
    })
}

/// A stage of a batch as it finished: its index in the plan and its wall time [s] or failure.
type Done<E> = (usize, Result<f64, Failure<E>>);

/// The local executor: the stages to run, depth by depth, those of one depth in parallel on
/// a pool of `--jobs` threads.
struct Local<'a, 'r, I> {
    ctx: &'a Ctx<'r, I>,
    results: &'a Results<'r>,
    keys: &'a [StageKey],
    ids: &'a [String],
    store: &'a Store,
    progress: &'a Progress,
}

impl<I: Id> Local<'_, '_, I> {
    /// Run the stages of `to_run`, filling `outcomes`; the failures in the order they
    /// happened. After a failure, only stages not reading a failed one go on, and only with
    /// `keep_going`.
    fn execute<C: Catalogue<Id = I>>(
        &self,
        to_run: &[bool],
        outcomes: &mut [Option<Outcome>],
        opts: &RunOptions,
    ) -> Vec<(String, Failure<C::Error>)> {
        let (ctx, results, keys, ids, store, progress) = (
            self.ctx,
            self.results,
            self.keys,
            self.ids,
            self.store,
            self.progress,
        );
        let plan = ctx.plan();
        let p = ctx.p;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.jobs.unwrap_or(0))
            .build()
            .expect("a thread pool");
        let mut errors = Vec::new();
        let depths = plan.depths();
        let deepest = depths.iter().copied().max().unwrap_or(0);
        let mut stopped = false;
        for depth in 0..=deepest {
            let mut batch = Vec::new();
            for i in (0..plan.stages.len()).filter(|&i| depths[i] == depth && to_run[i]) {
                let upstream_failed = plan.stages[i].deps.iter().any(|&d| {
                    matches!(outcomes[d], Some(Outcome::Failed(_) | Outcome::Skipped(_)))
                });
                if stopped || upstream_failed {
                    let why = if upstream_failed {
                        "a stage it reads failed"
                    } else {
                        "the run stopped at the first failure"
                    };
                    outcomes[i] = Some(Outcome::Skipped(why.to_owned()));
                } else {
                    batch.push(i);
                }
            }
            let done: Vec<Done<C::Error>> = pool.install(|| {
                batch
                    .par_iter()
                    .map(|&i| {
                        let running = progress.start(&ids[i]);
                        let t = Instant::now();
                        let r = C::run(ctx, &plan.stages[i].id)
                            .map_err(Failure::Stage)
                            .and_then(|out| {
                                let wall = t.elapsed().as_secs_f64();
                                let objects = out.into_objects();
                                let record = store.put(&keys[i], &objects, wall)?;
                                for (rel, bytes) in object_files(&objects) {
                                    write_output(&p.output, rel, bytes)?;
                                }
                                results.ran(i, record, objects);
                                Ok(wall)
                            });
                        let outcome = match &r {
                            Ok(wall) => Outcome::Ran(*wall),
                            Err(e) => Outcome::Failed(e.to_string()),
                        };
                        progress.finish(running, &ids[i], &outcome);
                        (i, r)
                    })
                    .collect()
            });
            for (i, r) in done {
                match r {
                    Ok(wall) => outcomes[i] = Some(Outcome::Ran(wall)),
                    Err(e) => {
                        outcomes[i] = Some(Outcome::Failed(e.to_string()));
                        errors.push((ids[i].clone(), e));
                    }
                }
            }
            if !errors.is_empty() && !opts.keep_going {
                stopped = true;
            }
        }
        errors
    }
}

/// Run the stages on the Slurm cluster this machine submits to.
fn run_on_slurm<C: Catalogue>(
    run: &ClusterRun<'_, C::Id>,
    opts: &ClusterOptions,
) -> Result<cluster::JobOutcomes<C::Error>, EngineError> {
    cluster::execute::<C>(run, &super::slurm::Slurm::new(), opts)
}

/// Write `bytes` to `<output>/<rel>` atomically.
fn write_output(output: &Path, rel: &str, bytes: &[u8]) -> Result<(), OutputError> {
    let path = output.join(rel);
    write_atomic(&path, bytes).map_err(|source| OutputError { path, source })
}

/// Put a cached stage's files into the output folder, rewriting only those whose content
/// differs from the cached object (unchanged files are recognised by the hash memo).
fn restore(
    store: &Store,
    hasher: &FileHasher,
    output: &Path,
    record: &RunRecord,
) -> Result<(), EngineError> {
    for (rel, hash) in record_files(record) {
        let path = output.join(rel);
        let same = path.is_file() && hasher.hash_file(&path).is_ok_and(|h| h == hash);
        if !same {
            let bytes = store.read_object(hash)?;
            write_output(output, rel, &bytes)?;
        }
    }
    Ok(())
}

/// The lock file: every stage of the plan with a result (the entries of stages this run
/// did not consider are kept while the plan still has them).
fn write_lock(
    p: &Pipeline,
    at: &Locations,
    ids: &[String],
    keys: &[StageKey],
    results: &Results<'_>,
    old: Option<PipelineLock>,
) -> Result<(), EngineError> {
    let mut lock = old.unwrap_or_default();
    lock.tool_version = crate::cache::TOOL_VERSION.to_owned();
    lock.pipeline_blake3 = p.source_blake3.clone();
    lock.overrides = p.overrides.clone();
    let planned: BTreeSet<&str> = ids.iter().map(String::as_str).collect();
    lock.stages.retain(|id, _| planned.contains(id.as_str()));
    for (i, id) in ids.iter().enumerate() {
        if let Some(mut record) = results.record(i)
            && record.key == keys[i].hex()
        {
            // The key document as this run built it: a record read back from its JSON file
            // may differ in the last bit of a float, which `explain` would call a change.
            record.key_doc = keys[i].doc().clone();
            lock.insert(id.clone(), &record);
        }
    }
    lock.write(&at.lock)?;
    Ok(())
}
