//! Running a plan's stages as jobs of a batch scheduler (`--executor slurm`): one job per
//! stage instance the cache has no result for, each running this same binary on that one
//! stage (`driftlab run PIPELINE --only STAGE --cache SHARED --as-job`) with `afterok`
//! dependencies on the jobs of the stages it reads. The coordinating process holds the
//! cache's exclusive lock for its jobs (they write under [`LockMode::Delegated`]), shows
//! the jobs' progress, cancels the jobs it submitted on Ctrl-C, and judges every job by the
//! cache: a stage is done when its result is there, whatever the scheduler says.
//!
//! The jobs of a run are recorded in `CACHE/jobs/<pipeline>.json` (stage, key, job), so a
//! detached run (`--detach`) can be followed with `driftlab status`, and a later run adopts
//! the still-pending or running jobs of an earlier one instead of submitting them twice.
//!
//! [`LockMode::Delegated`]: crate::cache::LockMode::Delegated

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::progress::{Outcome, Progress};
use super::slurm::{JobId, JobReport, JobSpec, JobState, Scheduler, SchedulerError, Submitted};
use super::{Catalogue, EngineError, Failure, Locations, Plan};
use crate::atomic_write::write_atomic;
use crate::cache::{CacheError, RunRecord, StageKey, Store};
use crate::config::Pipeline;
pub use crate::config::pipeline::Resources;

/// How a cluster run submits its jobs (on top of the pipeline's `[executor.slurm]`).
#[derive(Clone, Debug, Default)]
pub struct ClusterOptions {
    /// The partition (queue), winning over the pipeline's; `None`: the pipeline's, else the
    /// cluster's default.
    pub partition: Option<String>,
    /// Further scheduler options for every job (`sbatch` words, e.g. `--account=lab`), after
    /// the pipeline's.
    pub extra_args: Vec<String>,
    /// Return once the jobs are submitted (`driftlab status` follows them).
    pub detach: bool,
    /// Seconds between two looks at the jobs (0: a default of 1 s).
    pub poll_s: f64,
}

/// One submitted stage in the jobs file.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct JobEntry {
    stage: String,
    key: String,
    job: Submitted,
}

/// The jobs file of a pipeline: every stage job submitted for it, newest last.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct JobsFile {
    jobs: Vec<JobEntry>,
}

/// Where the jobs of the pipeline of `at` are recorded, and their logs kept.
fn jobs_dir(at: &Locations) -> PathBuf {
    at.cache.join("jobs")
}

fn jobs_file(at: &Locations) -> PathBuf {
    let stem = at
        .lock
        .file_stem()
        .map_or_else(|| "pipeline".into(), |s| s.to_string_lossy().into_owned());
    jobs_dir(at).join(format!("{stem}.json"))
}

fn read_jobs(at: &Locations) -> JobsFile {
    std::fs::read(jobs_file(at))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default()
}

fn write_jobs(at: &Locations, jobs: &JobsFile) -> Result<(), EngineError> {
    let path = jobs_file(at);
    let bytes = serde_json::to_vec_pretty(jobs).expect("the jobs file serialises");
    write_atomic(&path, &bytes).map_err(|source| {
        EngineError::Cache(CacheError::Write {
            path: path.clone(),
            source,
        })
    })
}

/// Set by the SIGINT handler of a cluster run.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_sigint(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Catch Ctrl-C from now on (the run cancels its jobs, then exits).
fn catch_interrupt() {
    // SAFETY: the handler only stores into an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(
            libc::SIGINT,
            on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
        );
    }
}

/// The command line of the job of stage `id`: this binary on that one stage, with the
/// paths as this run was given them (the job starts in this run's folder), so that every
/// artefact — the report's "reproduce with" line too — is what a local run writes.
fn job_argv(p: &Pipeline, at: &Locations, id: &str, cpus: u32) -> Result<Vec<String>, EngineError> {
    let exe = std::env::current_exe().map_err(|source| {
        EngineError::Cache(CacheError::Read {
            path: PathBuf::from("/proc/self/exe"),
            source,
        })
    })?;
    let mut argv = vec![
        exe.display().to_string(),
        "run".into(),
        p.source_name.clone(),
        "--only".into(),
        id.to_owned(),
        "--cache".into(),
        at.cache.display().to_string(),
        "--output".into(),
        p.output.display().to_string(),
        "--data-root".into(),
        p.data_dir.display().to_string(),
        "--jobs".into(),
        cpus.to_string(),
        "--as-job".into(),
    ];
    for o in &p.overrides {
        argv.extend(["--set".into(), o.clone()]);
    }
    Ok(argv)
}

/// A file name for stage `id` (`select/imu1` → `select-imu1`).
fn file_name(id: &str) -> String {
    id.replace('/', "-")
}

/// What became of the stages a cluster run submitted (or adopted).
pub(super) struct JobOutcomes<E: std::error::Error + 'static> {
    /// Per stage index: how it ended (`None`: not part of this run).
    pub outcomes: BTreeMap<usize, Outcome>,
    /// Per stage index: its run record, when its result is in the cache.
    pub records: BTreeMap<usize, RunRecord>,
    pub errors: Vec<(String, Failure<E>)>,
    /// The run returned after submitting (`--detach`).
    pub detached: bool,
}

/// Everything [`execute`] needs of the run.
pub(super) struct ClusterRun<'a, I> {
    pub p: &'a Pipeline,
    pub at: &'a Locations,
    pub plan: &'a Plan<I>,
    pub ids: &'a [String],
    pub keys: &'a [StageKey],
    pub store: &'a Store,
    pub to_run: &'a [bool],
    pub progress: &'a Progress,
}

/// Submit (or adopt) a job for every stage of `run.to_run` and wait for them, unless
/// detached.
pub(super) fn execute<C: Catalogue>(
    run: &ClusterRun<'_, C::Id>,
    scheduler: &dyn Scheduler,
    opts: &ClusterOptions,
) -> Result<JobOutcomes<C::Error>, EngineError> {
    if !Path::new(&run.p.source_name).is_file() {
        return Err(EngineError::Cluster(
            "a cluster run needs a pipeline file (the embedded demo has none: write it out with `driftlab check` beside a copy of pipelines/demo.toml)".into(),
        ));
    }
    let spec = &run.p.slurm;
    for kind in spec.resources.keys() {
        if !run.plan.stages.iter().any(|s| s.kind == kind.as_str()) {
            let kinds: std::collections::BTreeSet<&str> =
                run.plan.stages.iter().map(|s| s.kind).collect();
            return Err(EngineError::Cluster(format!(
                "[executor.slurm] resources for `{kind}`, a stage kind this pipeline does not have (it has: {})",
                kinds.into_iter().collect::<Vec<_>>().join(", ")
            )));
        }
    }
    catch_interrupt();
    let n = run.plan.stages.len();
    let mut file = read_jobs(run.at);
    // Earlier jobs of the same stages and keys that are still queued or running.
    let earlier: Vec<&JobEntry> = file
        .jobs
        .iter()
        .filter(|e| {
            run.ids
                .iter()
                .zip(run.keys)
                .enumerate()
                .any(|(i, (id, k))| run.to_run[i] && *id == e.stage && k.hex() == e.key)
        })
        .collect();
    let earlier_jobs: Vec<Submitted> = earlier.iter().map(|e| e.job.clone()).collect();
    let live: Vec<(String, Submitted)> = if earlier_jobs.is_empty() {
        Vec::new()
    } else {
        scheduler
            .poll(&earlier_jobs)
            .map_err(cluster)?
            .into_iter()
            .zip(&earlier)
            .filter(|(r, _)| matches!(r.state, JobState::Pending | JobState::Running))
            .map(|(_, e)| (e.stage.clone(), e.job.clone()))
            .collect()
    };
    let logs = jobs_dir(run.at).join("logs");
    let workdir = std::env::current_dir().map_err(|source| {
        EngineError::Cache(CacheError::Read {
            path: PathBuf::from("."),
            source,
        })
    })?;
    let mut jobs: BTreeMap<usize, Submitted> = BTreeMap::new();
    let mut adopted = 0;
    for i in (0..n).filter(|&i| run.to_run[i]) {
        if let Some((_, job)) = live.iter().find(|(stage, _)| *stage == run.ids[i]) {
            jobs.insert(i, job.clone());
            adopted += 1;
            continue;
        }
        let s = &run.plan.stages[i];
        let default = C::resources(&s.id);
        let r = spec
            .resources
            .get(s.kind)
            .map_or(default, |o| o.apply(default));
        let spec = JobSpec {
            name: format!("driftlab:{}", run.ids[i]),
            argv: job_argv(run.p, run.at, &run.ids[i], r.cpus.max(1))?,
            workdir: workdir.clone(),
            stdout: logs.join(format!("{}.out", file_name(&run.ids[i]))),
            stderr: logs.join(format!("{}.err", file_name(&run.ids[i]))),
            after_ok: s
                .deps
                .iter()
                .filter_map(|d| jobs.get(d).map(|j| j.id.clone()))
                .collect(),
            cpus: r.cpus.max(1),
            memory_mib: Some(r.memory_mib),
            time_limit: Some(Duration::from_secs(60 * r.time_min)),
            partition: opts.partition.clone().or_else(|| spec.partition.clone()),
            extra_args: spec.args.iter().chain(&opts.extra_args).cloned().collect(),
        };
        let job = match scheduler.submit(&spec) {
            Ok(job) => job,
            Err(e) => {
                // What was submitted so far must not run unobserved.
                let ids: Vec<JobId> = jobs.values().map(|j| j.id.clone()).collect();
                let _ = scheduler.cancel(&ids);
                return Err(cluster(e));
            }
        };
        file.jobs.push(JobEntry {
            stage: run.ids[i].clone(),
            key: run.keys[i].hex().to_owned(),
            job: job.clone(),
        });
        jobs.insert(i, job);
    }
    write_jobs(run.at, &file)?;
    run.progress.println(&format!(
        "submitted {} stage job{} ({} adopted from an earlier run){}",
        jobs.len() - adopted,
        if jobs.len() - adopted == 1 { "" } else { "s" },
        adopted,
        opts.partition
            .as_ref()
            .or(spec.partition.as_ref())
            .map(|p| format!(" to partition `{p}`"))
            .unwrap_or_default()
    ));
    let mut out = JobOutcomes {
        outcomes: BTreeMap::new(),
        records: BTreeMap::new(),
        errors: Vec::new(),
        detached: opts.detach,
    };
    if opts.detach {
        for (&i, job) in &jobs {
            out.outcomes.insert(i, Outcome::Submitted(job.id.0.clone()));
        }
        return Ok(out);
    }
    wait::<C>(run, scheduler, opts, &jobs, &mut out)?;
    Ok(out)
}

/// Poll `jobs` until each has ended, judging each by the cache.
fn wait<C: Catalogue>(
    run: &ClusterRun<'_, C::Id>,
    scheduler: &dyn Scheduler,
    opts: &ClusterOptions,
    jobs: &BTreeMap<usize, Submitted>,
    out: &mut JobOutcomes<C::Error>,
) -> Result<(), EngineError> {
    let clock = Instant::now();
    let mut last_counts = String::new();
    let poll = Duration::from_secs_f64(if opts.poll_s > 0.0 { opts.poll_s } else { 1.0 });
    loop {
        let open: Vec<(usize, &Submitted)> = jobs
            .iter()
            .filter(|(i, _)| !out.outcomes.contains_key(i))
            .map(|(&i, j)| (i, j))
            .collect();
        if open.is_empty() {
            return Ok(());
        }
        if INTERRUPTED.swap(false, Ordering::SeqCst) {
            let ids: Vec<JobId> = open.iter().map(|(_, j)| j.id.clone()).collect();
            scheduler.cancel(&ids).map_err(cluster)?;
            for (i, j) in open {
                out.outcomes.insert(
                    i,
                    Outcome::Skipped(format!("job {} cancelled (interrupted)", j.id)),
                );
            }
            return Err(EngineError::Cluster(format!(
                "interrupted: cancelled {} job{} this run submitted",
                ids.len(),
                if ids.len() == 1 { "" } else { "s" }
            )));
        }
        let submitted: Vec<Submitted> = open.iter().map(|(_, j)| (*j).clone()).collect();
        let reports = scheduler.poll(&submitted).map_err(cluster)?;
        let (mut pending, mut running) = (0, 0);
        for ((i, job), report) in open.iter().zip(reports) {
            match report.state {
                JobState::Pending => pending += 1,
                JobState::Running => running += 1,
                JobState::Blocked => {
                    scheduler
                        .cancel(std::slice::from_ref(&job.id))
                        .map_err(cluster)?;
                    out.outcomes
                        .insert(*i, Outcome::Skipped("a stage it reads failed".into()));
                }
                JobState::Cancelled {
                    dependency_failed: true,
                } => {
                    out.outcomes
                        .insert(*i, Outcome::Skipped("a stage it reads failed".into()));
                }
                _ => settle::<C>(run, *i, job, report, out)?,
            }
        }
        let counts = format!(
            "jobs: {pending} pending, {running} running, {} ended ({} failed) — {:.0} s",
            out.outcomes.len(),
            out.errors.len(),
            clock.elapsed().as_secs_f64()
        );
        if counts.split(" — ").next() != last_counts.split(" — ").next() {
            run.progress.println(&counts);
            last_counts = counts;
        }
        std::thread::sleep(poll);
    }
}

/// Stage `i`'s job has ended (or is unknown to the scheduler): done if its result is in the
/// cache, failed otherwise.
fn settle<C: Catalogue>(
    run: &ClusterRun<'_, C::Id>,
    i: usize,
    job: &Submitted,
    report: JobReport,
    out: &mut JobOutcomes<C::Error>,
) -> Result<(), EngineError> {
    let id = &run.ids[i];
    match run.store.get(run.keys[i].hex())? {
        Some(record) => {
            run.progress.println(&format!(
                "stage {id} done (job {}, {:.2} s)",
                job.id, record.wall_s
            ));
            out.outcomes.insert(i, Outcome::Ran(record.wall_s));
            out.records.insert(i, record);
        }
        None => fail::<C>(run, i, job, &report, out),
    }
    Ok(())
}

fn fail<C: Catalogue>(
    run: &ClusterRun<'_, C::Id>,
    i: usize,
    job: &Submitted,
    report: &JobReport,
    out: &mut JobOutcomes<C::Error>,
) {
    let state = match &report.state {
        JobState::Completed => "completed, but its result is not in the cache".to_owned(),
        s => s.to_string(),
    };
    let failure = Failure::Job {
        job: job.id.0.clone(),
        state,
        exit: match report.state {
            JobState::Failed {
                exit: Some(super::slurm::Exit::Code(c)),
                ..
            } => Some(c),
            _ => None,
        },
        stderr: report.stderr_tail.clone(),
    };
    run.progress
        .println(&format!("stage {} failed: {failure}", run.ids[i]));
    out.outcomes.insert(i, Outcome::Failed(failure.to_string()));
    out.errors.push((run.ids[i].clone(), failure));
}

fn cluster(e: SchedulerError) -> EngineError {
    EngineError::Cluster(e.to_string())
}

/// The jobs of the pipeline of `at` recorded for the stages whose keys are `keys` (by stage
/// id), with where each stands — for `driftlab status` after a detached run.
pub(crate) fn job_states(
    at: &Locations,
    ids: &[String],
    keys: &[StageKey],
    scheduler: &dyn Scheduler,
) -> BTreeMap<String, (JobId, JobState)> {
    let file = read_jobs(at);
    let wanted: Vec<&JobEntry> = file
        .jobs
        .iter()
        .rev()
        .filter(|e| {
            ids.iter()
                .zip(keys)
                .any(|(id, k)| *id == e.stage && k.hex() == e.key)
        })
        .collect();
    let mut seen = BTreeMap::new();
    let latest: Vec<&JobEntry> = wanted
        .into_iter()
        .filter(|e| seen.insert(e.stage.clone(), ()).is_none())
        .collect();
    let submitted: Vec<Submitted> = latest.iter().map(|e| e.job.clone()).collect();
    if submitted.is_empty() {
        return BTreeMap::new();
    }
    let Ok(reports) = scheduler.poll(&submitted) else {
        return BTreeMap::new();
    };
    latest
        .iter()
        .zip(reports)
        .map(|(e, r)| (e.stage.clone(), (e.job.id.clone(), r.state)))
        .collect()
}
