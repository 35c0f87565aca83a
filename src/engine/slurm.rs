//! Batch jobs on a cluster scheduler: a [`Scheduler`] submits a [`JobSpec`] (a command with
//! its resources and `afterok` dependencies), reports the [`JobState`] of submitted jobs in
//! bulk, and cancels them. [`Slurm`] is the implementation for Slurm; Kubernetes Jobs or AWS
//! Batch would be others, and the engine's tests can use a fake. Nothing here knows about
//! pipelines or stages.
//!
//! Slurm through its client commands, run by an injectable [`CommandRunner`]:
//! - submit: `sbatch --parsable` with the job script on stdin (`exec` of the argv, so the
//!   job's exit status is the command's). Dependent jobs get `--kill-on-invalid-dep=yes`: a job
//!   whose `afterok` dependency failed is cancelled by Slurm instead of pending forever.
//! - poll: `squeue --states=all` for every job in one call (per chunk of [`POLL_CHUNK`]): the
//!   controller keeps finished jobs with their exit status for `MinJobAge` (300 s by default),
//!   far longer than a polling interval. A job it has forgotten is asked of `sacct` (only
//!   where accounting is configured; a cluster without a database says so once and is not
//!   asked again), else it is [`JobState::Unknown`].
//! - cancel: `scancel`.
//!
//! Facts about Slurm 22.05 measured on the one-node test cluster (`.ci/slurm-cluster`) that
//! shape this module: time limits are whole minutes (`--time=0:05` became 1:00, killed by
//! SIGTERM at 1:07); an `afterok` on a job id the controller does not know (purged) is
//! treated as satisfied, so callers must not name purged jobs as dependencies; Slurm does
//! not create the folders of `--output`/`--error` (the job fails to launch, exit "0:53"), so
//! [`Slurm::submit`] creates them.

use std::collections::HashMap;
use std::fmt;
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// A scheduler's id of a submitted job (Slurm: the number `sbatch --parsable` prints).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct JobId(pub String);

impl fmt::Display for JobId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// One job to submit: a command run once, on a node that sees the same paths.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobSpec {
    /// The job's name in the scheduler's listings.
    pub name: String,
    /// The command and its arguments (the program is looked up on the node's `PATH` unless
    /// it is a path).
    pub argv: Vec<String>,
    /// The working folder of the command; relative paths below are relative to it.
    pub workdir: PathBuf,
    /// Where the command's standard output goes (its folder is created).
    pub stdout: PathBuf,
    /// Where the command's standard error goes (its folder is created); its last lines are
    /// reported when the job fails.
    pub stderr: PathBuf,
    /// Jobs that must complete successfully first; if one fails, this job never runs and
    /// ends [`JobState::Cancelled`] with `dependency_failed`. Name only jobs the scheduler
    /// still knows (Slurm treats an unknown id as satisfied).
    pub after_ok: Vec<JobId>,
    /// CPU cores for the command (at least 1).
    pub cpus: u32,
    /// Memory for the command [MiB]; `None`: the cluster's default.
    pub memory_mib: Option<u64>,
    /// Wall-time limit; `None`: the partition's. Slurm rounds it up to whole minutes.
    pub time_limit: Option<Duration>,
    /// The partition (queue); `None`: the cluster's default.
    pub partition: Option<String>,
    /// Further `sbatch` options, given after this module's own so they override them
    /// (e.g. `--account=…`, `--qos=…`, `--constraint=…`). One job per spec: no `--array`.
    pub extra_args: Vec<String>,
}

/// A submitted job: what [`Scheduler::poll`] needs, serialisable so a detached run can
/// find its jobs again.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Submitted {
    /// The scheduler's id.
    pub id: JobId,
    /// The job's name.
    pub name: String,
    /// Its standard error file (absolute if the spec's workdir was).
    pub stderr: PathBuf,
}

/// How a job's command ended when it did not exit 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// It exited with this code.
    Code(i32),
    /// A signal killed it (its number, e.g. 9 for SIGKILL, 11 for SIGSEGV).
    Signal(i32),
}

/// Where a job stands.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JobState {
    /// Queued: waiting for resources, its priority or its dependencies.
    Pending,
    /// Started (running, suspended, or finishing its epilog).
    Running,
    /// Ended with exit code 0.
    Completed,
    /// Ended otherwise: a non-zero exit or a signal (`exit`, when the scheduler knows it),
    /// or the scheduler's verdict (`cause`: Slurm's state and reason, e.g. `FAILED
    /// NonZeroExitCode`, `OUT_OF_MEMORY`, `NODE_FAIL`).
    Failed {
        /// The command's exit, if known and not 0.
        exit: Option<Exit>,
        /// The scheduler's state and reason.
        cause: String,
    },
    /// Cancelled: by a user or the caller (`scancel`), or by the scheduler because an
    /// `afterok` dependency failed (`dependency_failed`; the job never ran).
    Cancelled {
        /// Cancelled because a dependency failed.
        dependency_failed: bool,
    },
    /// Killed at its time limit.
    TimedOut,
    /// Will never start: an `afterok` dependency failed but the scheduler keeps it queued
    /// (submitted with `--kill-on-invalid-dep=no`); cancel it.
    Blocked,
    /// The scheduler has no record of it (purged, and no accounting database): whether it
    /// ran is for the caller to tell from what the job writes.
    Unknown,
}

impl JobState {
    /// Whether the job will not change state any more ([`JobState::Blocked`] included: it
    /// can only be cancelled).
    pub fn is_final(&self) -> bool {
        !matches!(self, JobState::Pending | JobState::Running)
    }
}

impl fmt::Display for JobState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JobState::Pending => f.write_str("pending"),
            JobState::Running => f.write_str("running"),
            JobState::Completed => f.write_str("completed"),
            JobState::Failed { exit, cause } => match exit {
                Some(Exit::Code(c)) => write!(f, "failed with exit code {c} ({cause})"),
                Some(Exit::Signal(s)) => write!(f, "failed: killed by signal {s} ({cause})"),
                None => write!(f, "failed ({cause})"),
            },
            JobState::Cancelled {
                dependency_failed: true,
            } => f.write_str("cancelled: a job it depends on failed"),
            JobState::Cancelled { .. } => f.write_str("cancelled"),
            JobState::TimedOut => f.write_str("killed at its time limit"),
            JobState::Blocked => f.write_str("never runs: a job it depends on failed"),
            JobState::Unknown => f.write_str("unknown to the scheduler"),
        }
    }
}

/// A submitted job's state, with the last lines of its standard error when it failed,
/// timed out, was cancelled while running, or is unknown (empty if the file is missing).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobReport {
    /// The job.
    pub id: JobId,
    /// Its state.
    pub state: JobState,
    /// At most [`STDERR_LINES`] last lines of its standard error.
    pub stderr_tail: Vec<String>,
}

/// A batch scheduler: Slurm here; Kubernetes Jobs, AWS Batch or a test's fake elsewhere.
pub trait Scheduler {
    /// Submits one job; it starts once its `after_ok` jobs have completed.
    fn submit(&self, job: &JobSpec) -> Result<Submitted, SchedulerError>;
    /// The state of every job, in the order given, in as few scheduler queries as possible.
    fn poll(&self, jobs: &[Submitted]) -> Result<Vec<JobReport>, SchedulerError>;
    /// Cancels jobs; jobs that already ended or are unknown are no error.
    fn cancel(&self, jobs: &[JobId]) -> Result<(), SchedulerError>;
}

/// Why the scheduler could not do what was asked.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum SchedulerError {
    /// A client command could not be started.
    #[error("could not run `{program}`")]
    #[diagnostic(help(
        "is Slurm's client (sbatch, squeue, scancel) installed and on PATH? SLURM_CONF names \
         the cluster's slurm.conf when it is not /etc/slurm/slurm.conf"
    ))]
    Spawn {
        /// The program.
        program: String,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// A client command failed.
    #[error("`{command}` failed: {stderr}")]
    Command {
        /// The command line (program and arguments).
        command: String,
        /// What it printed on stderr.
        stderr: String,
    },
    /// A client command printed something this module does not understand.
    #[error("`{command}` printed {output:?}: expected {expected}")]
    Unexpected {
        /// The command line.
        command: String,
        /// The line or output at fault.
        output: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A job spec without a command.
    #[error("job `{name}` has no command to run")]
    EmptyCommand {
        /// The job's name.
        name: String,
    },
    /// The folder of a job's stdout or stderr file could not be created.
    #[error("could not create {} for the output of job `{name}`", path.display())]
    OutputFolder {
        /// The job's name.
        name: String,
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
}

/// What a finished command printed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CommandOutput {
    /// It exited with status 0.
    pub success: bool,
    /// Its standard output (lossy UTF-8).
    pub stdout: String,
    /// Its standard error (lossy UTF-8).
    pub stderr: String,
}

/// Runs a client command; the unit tests substitute recorded outputs.
pub trait CommandRunner: Send + Sync {
    /// Runs `program` with `args`, `stdin` fed to it (else stdin is empty), and waits.
    fn run(&self, program: &str, args: &[String], stdin: Option<&str>)
    -> io::Result<CommandOutput>;
}

/// Runs commands as child processes (with this process's environment, so `SLURM_CONF` and
/// `PATH` reach `sbatch` and, through it, the job).
#[derive(Clone, Copy, Debug, Default)]
pub struct SystemRunner;

impl CommandRunner for SystemRunner {
    fn run(
        &self,
        program: &str,
        args: &[String],
        stdin: Option<&str>,
    ) -> io::Result<CommandOutput> {
        let mut child = Command::new(program)
            .args(args)
            .stdin(if stdin.is_some() {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let input = child.stdin.take();
        // Feed stdin while the output is read, so neither pipe can fill up and block.
        let output = std::thread::scope(|scope| {
            if let (Some(mut pipe), Some(text)) = (input, stdin) {
                scope.spawn(move || pipe.write_all(text.as_bytes()));
            }
            child.wait_with_output()
        })?;
        Ok(CommandOutput {
            success: output.status.success(),
            stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        })
    }
}

/// How many last lines of a failed job's stderr a [`JobReport`] carries.
pub const STDERR_LINES: usize = 20;

/// How many job ids one `squeue`/`sacct`/`scancel` call names at most (a command line of a
/// few kilobytes, well below any system's limit).
pub const POLL_CHUNK: usize = 500;

/// Slurm, through `sbatch`, `squeue`, `sacct` and `scancel`.
#[derive(Debug)]
pub struct Slurm<R: CommandRunner = SystemRunner> {
    runner: R,
    /// Whether `sacct` may have records: true until it says accounting is disabled.
    accounting: AtomicBool,
}

impl Slurm<SystemRunner> {
    /// Slurm through the client commands on `PATH`.
    pub fn new() -> Self {
        Self::with_runner(SystemRunner)
    }
}

impl Default for Slurm<SystemRunner> {
    fn default() -> Self {
        Self::new()
    }
}

impl<R: CommandRunner> Slurm<R> {
    /// Slurm through `runner`.
    pub fn with_runner(runner: R) -> Self {
        Slurm {
            runner,
            accounting: AtomicBool::new(true),
        }
    }

    /// Runs a client command (a failure to start it is an error, a non-zero exit is not).
    fn run(
        &self,
        program: &str,
        args: &[String],
        stdin: Option<&str>,
    ) -> Result<CommandOutput, SchedulerError> {
        self.runner
            .run(program, args, stdin)
            .map_err(|source| SchedulerError::Spawn {
                program: program.to_owned(),
                source,
            })
    }

    /// The states of `ids` that `squeue` knows (one call per chunk).
    fn squeue(&self, ids: &[&JobId]) -> Result<Vec<(JobId, JobState)>, SchedulerError> {
        let mut found = Vec::new();
        for chunk in ids.chunks(POLL_CHUNK) {
            found.extend(self.query(&SQUEUE, chunk)?.unwrap_or_default());
        }
        Ok(found)
    }

    /// The final states of `ids` that `sacct` has (none if the cluster has no accounting).
    fn sacct(&self, ids: &[&JobId]) -> Result<Vec<(JobId, JobState)>, SchedulerError> {
        let mut found = Vec::new();
        for chunk in ids.chunks(POLL_CHUNK) {
            if !self.accounting.load(Ordering::Relaxed) {
                break;
            }
            match self.query(&SACCT, chunk)? {
                Some(states) => found.extend(states),
                None => self.accounting.store(false, Ordering::Relaxed),
            }
        }
        Ok(found)
    }

    /// Runs `query` for the jobs `ids`: their states, or `None` if it failed saying it has
    /// no records. Lines of job steps (`12.batch`, `12.0`: sacct repeats its job's line for
    /// each) are skipped.
    fn query(
        &self,
        query: &Query,
        ids: &[&JobId],
    ) -> Result<Option<Vec<(JobId, JobState)>>, SchedulerError> {
        let mut args: Vec<String> = query.options.iter().map(|&o| o.to_owned()).collect();
        args.push(format!("--jobs={}", join_ids(ids)));
        let out = self.run(query.program, &args, None)?;
        if !out.success {
            if out.stderr.contains(query.no_records) {
                return Ok(None);
            }
            return Err(command_error(query.program, &args, &out));
        }
        let is_step = |line: &str| line.split('|').next().is_some_and(|id| id.contains('.'));
        out.stdout
            .lines()
            .filter(|line| !line.trim().is_empty() && !is_step(line))
            .map(|line| {
                (query.parse)(line).ok_or_else(|| SchedulerError::Unexpected {
                    command: command_line(query.program, &args),
                    output: line.to_owned(),
                    expected: query.expected,
                })
            })
            .collect::<Result<_, _>>()
            .map(Some)
    }
}

/// The controller's jobs, finished ones included while it keeps them (`MinJobAge`); the exit
/// status is a raw wait status.
const SQUEUE: Query = Query {
    program: "squeue",
    options: &[
        "--noheader",
        "--states=all",
        "--Format=JobID:|,State:|,Reason:|,exit_code:|",
    ],
    // Said when none of the ids is known; a partly known list succeeds.
    no_records: "Invalid job id specified",
    parse: parse_squeue_line,
    expected: "`JobID|State|Reason|ExitStatus|` with a known Slurm state",
};

/// The accounting database's jobs.
const SACCT: Query = Query {
    program: "sacct",
    options: &[
        "--noheader",
        "--parsable2",
        "--format=JobID,State,ExitCode,Reason",
    ],
    no_records: "accounting storage is disabled",
    parse: parse_sacct_line,
    expected: "`JobID|State|ExitCode|Reason` with a known Slurm state",
};

/// A bulk state query: `program options… --jobs=a,b,c`, one line per job.
struct Query {
    program: &'static str,
    options: &'static [&'static str],
    /// What it says on stderr, exiting non-zero, when it has no record of any of the jobs.
    no_records: &'static str,
    /// A line to a job's state (`None`: not understood).
    parse: fn(&str) -> Option<(JobId, JobState)>,
    /// The line format, for the error.
    expected: &'static str,
}

impl<R: CommandRunner> Scheduler for Slurm<R> {
    fn submit(&self, job: &JobSpec) -> Result<Submitted, SchedulerError> {
        if job.argv.is_empty() {
            return Err(SchedulerError::EmptyCommand {
                name: job.name.clone(),
            });
        }
        for file in [&job.stdout, &job.stderr] {
            if let Some(dir) = job.workdir.join(file).parent() {
                std::fs::create_dir_all(dir).map_err(|source| SchedulerError::OutputFolder {
                    name: job.name.clone(),
                    path: dir.to_owned(),
                    source,
                })?;
            }
        }
        let args = sbatch_args(job);
        let out = self.run("sbatch", &args, Some(&job_script(&job.argv)))?;
        if !out.success {
            return Err(command_error("sbatch", &args, &out));
        }
        // `--parsable` prints `id` or `id;cluster`.
        let printed = out.stdout.trim();
        let id = printed.split(';').next().unwrap_or_default();
        if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
            return Err(SchedulerError::Unexpected {
                command: command_line("sbatch", &args),
                output: printed.to_owned(),
                expected: "a job id (`--parsable`)",
            });
        }
        Ok(Submitted {
            id: JobId(id.to_owned()),
            name: job.name.clone(),
            stderr: job.workdir.join(&job.stderr),
        })
    }

    fn poll(&self, jobs: &[Submitted]) -> Result<Vec<JobReport>, SchedulerError> {
        let ids: Vec<&JobId> = jobs.iter().map(|j| &j.id).collect();
        let mut known: HashMap<JobId, JobState> = self.squeue(&ids)?.into_iter().collect();
        let missing: Vec<&JobId> = ids
            .iter()
            .copied()
            .filter(|id| !known.contains_key(*id))
            .collect();
        if !missing.is_empty() {
            known.extend(self.sacct(&missing)?);
        }
        Ok(jobs
            .iter()
            .map(|job| {
                let state = known.get(&job.id).cloned().unwrap_or(JobState::Unknown);
                let ran_and_ended = matches!(
                    state,
                    JobState::Failed { .. }
                        | JobState::TimedOut
                        | JobState::Unknown
                        | JobState::Cancelled {
                            dependency_failed: false
                        }
                );
                JobReport {
                    id: job.id.clone(),
                    stderr_tail: if ran_and_ended {
                        tail_lines(&job.stderr, STDERR_LINES)
                    } else {
                        Vec::new()
                    },
                    state,
                }
            })
            .collect())
    }

    fn cancel(&self, jobs: &[JobId]) -> Result<(), SchedulerError> {
        for chunk in jobs.chunks(POLL_CHUNK) {
            let args: Vec<String> = chunk.iter().map(|id| id.0.clone()).collect();
            let out = self.run("scancel", &args, None)?;
            // scancel exits 0 for ids that already ended or are unknown (it says so on
            // stderr); a non-zero exit is a real failure (e.g. no controller).
            if !out.success {
                return Err(command_error("scancel", &args, &out));
            }
        }
        Ok(())
    }
}

/// The `sbatch` options of `job` (the script comes on stdin).
fn sbatch_args(job: &JobSpec) -> Vec<String> {
    let mut args = vec![
        "--parsable".to_owned(),
        format!("--job-name={}", job.name),
        format!("--chdir={}", job.workdir.display()),
        format!("--output={}", slurm_file_name(&job.stdout)),
        format!("--error={}", slurm_file_name(&job.stderr)),
        "--ntasks=1".to_owned(),
        format!("--cpus-per-task={}", job.cpus),
    ];
    if let Some(mib) = job.memory_mib {
        args.push(format!("--mem={mib}M"));
    }
    if let Some(limit) = job.time_limit {
        args.push(format!("--time={}", time_limit_minutes(limit)));
    }
    if let Some(partition) = &job.partition {
        args.push(format!("--partition={partition}"));
    }
    if !job.after_ok.is_empty() {
        let ids: Vec<&str> = job.after_ok.iter().map(|id| id.0.as_str()).collect();
        args.push(format!("--dependency=afterok:{}", ids.join(":")));
        args.push("--kill-on-invalid-dep=yes".to_owned());
    }
    args.extend(job.extra_args.iter().cloned());
    args
}

/// Whole minutes for `--time`, rounded up (Slurm's granularity), at least 1.
fn time_limit_minutes(limit: Duration) -> u64 {
    let seconds = limit.as_secs() + u64::from(limit.subsec_nanos() > 0);
    seconds.div_ceil(60).max(1)
}

/// A path as `--output`/`--error` take it: `%` starts a replacement (`%j` is the job id), so
/// a literal one is doubled; a path with a backslash disables the replacements altogether.
fn slurm_file_name(path: &Path) -> String {
    let text = path.display().to_string();
    if text.contains('\\') {
        text
    } else {
        text.replace('%', "%%")
    }
}

/// The batch script: `exec` of the argv, each word single-quoted for `sh`.
fn job_script(argv: &[String]) -> String {
    let words: Vec<String> = argv.iter().map(|w| shell_quote(w)).collect();
    format!("#!/bin/sh\nexec {}\n", words.join(" "))
}

/// `word` in single quotes for `sh` (a quote inside becomes `'\''`).
fn shell_quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

fn join_ids(ids: &[&JobId]) -> String {
    let ids: Vec<&str> = ids.iter().map(|id| id.0.as_str()).collect();
    ids.join(",")
}

fn command_line(program: &str, args: &[String]) -> String {
    std::iter::once(program)
        .chain(args.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(" ")
}

fn command_error(program: &str, args: &[String], out: &CommandOutput) -> SchedulerError {
    SchedulerError::Command {
        command: command_line(program, args),
        stderr: out.stderr.trim().to_owned(),
    }
}

/// One line of `squeue --Format=JobID:|,State:|,Reason:|,exit_code:|`: the exit status is a
/// raw wait status (768 = exit code 3, 15 = SIGTERM).
fn parse_squeue_line(line: &str) -> Option<(JobId, JobState)> {
    let mut fields = line.split('|').map(str::trim);
    let id = fields.next().filter(|id| !id.is_empty())?;
    let state = fields.next()?;
    let reason = fields.next()?;
    let status: i32 = fields.next()?.parse().ok()?;
    let exit = match (status & 0x7f, (status >> 8) & 0xff) {
        (0, 0) => None,
        (0, code) => Some(Exit::Code(code)),
        (signal, _) => Some(Exit::Signal(signal)),
    };
    Some((JobId(id.to_owned()), job_state(state, reason, exit)?))
}

/// One job line of `sacct --parsable2 --format=JobID,State,ExitCode,Reason`: the state may
/// read `CANCELLED by 1000`, the exit code is `code:signal`.
fn parse_sacct_line(line: &str) -> Option<(JobId, JobState)> {
    let mut fields = line.split('|').map(str::trim);
    let id = fields.next().filter(|id| !id.is_empty())?;
    let state = fields.next()?.split(' ').next()?;
    let (code, signal) = fields.next()?.split_once(':')?;
    let (code, signal): (i32, i32) = (code.parse().ok()?, signal.parse().ok()?);
    let reason = fields.next()?;
    let exit = match (code, signal) {
        (0, 0) => None,
        (_, 0) => Some(Exit::Code(code)),
        _ => Some(Exit::Signal(signal)),
    };
    // sacct's reason for a job Slurm cancelled because a dependency failed is `Dependency`.
    let reason = if state == "CANCELLED" && reason == "Dependency" {
        "DependencyNeverSatisfied"
    } else {
        reason
    };
    Some((JobId(id.to_owned()), job_state(state, reason, exit)?))
}

/// A Slurm job state (squeue's long names, sacct's first word) with its reason; `None` for a
/// state this module does not know.
fn job_state(state: &str, reason: &str, exit: Option<Exit>) -> Option<JobState> {
    let never_satisfied = reason == "DependencyNeverSatisfied";
    Some(match state {
        "PENDING" if never_satisfied => JobState::Blocked,
        "PENDING" | "REQUEUED" | "REQUEUE_FED" | "REQUEUE_HOLD" | "RESV_DEL_HOLD"
        | "SPECIAL_EXIT" => JobState::Pending,
        "RUNNING" | "CONFIGURING" | "COMPLETING" | "SIGNALING" | "STAGE_OUT" | "SUSPENDED"
        | "STOPPED" | "RESIZING" => JobState::Running,
        "COMPLETED" => JobState::Completed,
        "FAILED" | "BOOT_FAIL" | "NODE_FAIL" | "OUT_OF_MEMORY" | "DEADLINE" | "PREEMPTED" => {
            JobState::Failed {
                exit,
                cause: if reason.is_empty() || reason == "None" {
                    state.to_owned()
                } else {
                    format!("{state} {reason}")
                },
            }
        }
        "CANCELLED" | "REVOKED" => JobState::Cancelled {
            dependency_failed: never_satisfied,
        },
        "TIMEOUT" => JobState::TimedOut,
        _ => return None,
    })
}

/// The last `n` lines of a text file (reading at most its last 64 KiB); empty if it cannot
/// be read.
fn tail_lines(path: &Path, n: usize) -> Vec<String> {
    const WINDOW: u64 = 64 * 1024;
    let Ok(mut file) = std::fs::File::open(path) else {
        return Vec::new();
    };
    let len = file.metadata().map_or(0, |m| m.len());
    let start = len.saturating_sub(WINDOW);
    let mut bytes = Vec::new();
    if file.seek(SeekFrom::Start(start)).is_err() || file.read_to_end(&mut bytes).is_err() {
        return Vec::new();
    }
    let text = String::from_utf8_lossy(&bytes);
    let mut lines: Vec<&str> = text.lines().collect();
    if start > 0 && !lines.is_empty() {
        // The window's first line is cut.
        lines.remove(0);
    }
    let skip = lines.len().saturating_sub(n);
    lines[skip..]
        .iter()
        .map(|l| l.trim_end_matches('\r').to_owned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;
    use std::sync::Mutex;
    use std::time::Instant;

    // Outputs of Slurm 22.05.8's commands, captured on the one-node test cluster of
    // `.ci/slurm-cluster` (the sacct lines with slurmdbd 22.05.8 and MariaDB 10.11 added to
    // it for the capture). Jobs: 1 `echo`, 2 `exit 3` with two stderr lines, 3 afterok:2
    // with --kill-on-invalid-dep=yes, 4 `kill -SEGV $$`, 5..7 `sleep 300` on 2 CPUs.
    const SQUEUE_RUNNING: &str = "3|CANCELLED|DependencyNeverSatisfied|0|
1|COMPLETED|None|0|
2|FAILED|NonZeroExitCode|768|
4|FAILED|JobLaunchFailure|11|
7|PENDING|Resources|0|
5|RUNNING|None|0|
6|RUNNING|None|0|
";
    // Later: 5 and 6 cancelled with scancel (6 still in its epilog), 8 `sleep 300` with
    // --time=1, 3 `true` with --output in a missing folder, 5 afterok on a failed job with
    // --kill-on-invalid-dep=no.
    const SQUEUE_ENDED: &str = "5|CANCELLED|None|15|
6|COMPLETING|None|15|
8|TIMEOUT|TimeLimit|15|
3|FAILED|JobLaunchFailure|4021|
5|PENDING|DependencyNeverSatisfied|0|
";
    const SQUEUE_NONE_KNOWN: &str = "slurm_load_jobs error: Invalid job id specified\n";
    const SQUEUE_NO_CONTROLLER: &str =
        "slurm_load_jobs error: Unable to contact slurm controller (connect failure)\n";
    // Jobs 9..16 as 1..5, 14 and 15 `sleep 300` cancelled, 16 `sleep 300` with --time=1.
    const SACCT: &str = "9|COMPLETED|0:0|None
9.batch|COMPLETED|0:0|
10|FAILED|3:0|None
10.batch|FAILED|3:0|
11|CANCELLED|0:0|Dependency
12|FAILED|0:11|None
12.batch|CANCELLED|0:11|
13|CANCELLED by 0|0:0|None
13.batch|CANCELLED|0:15|
14|CANCELLED by 0|0:0|None
14.batch|CANCELLED|0:15|
15|CANCELLED by 0|0:0|None
15.batch|CANCELLED|0:15|
16|TIMEOUT|0:0|None
16.batch|CANCELLED|0:15|
";
    const SACCT_NO_DATABASE: &str = "Slurm accounting storage is disabled\n";
    const SCANCEL_ENDED: &str = "scancel: error: Kill job error on job id 1: Job/step already \
                                 completing or completed\n";

    /// A call: program, arguments, stdin.
    type Call = (String, Vec<String>, Option<String>);

    /// Replays recorded outputs, in order, and records the calls.
    #[derive(Debug)]
    struct Replay {
        outputs: Mutex<VecDeque<CommandOutput>>,
        calls: Mutex<Vec<Call>>,
    }

    impl Replay {
        fn new(outputs: Vec<CommandOutput>) -> Self {
            Replay {
                outputs: Mutex::new(outputs.into()),
                calls: Mutex::new(Vec::new()),
            }
        }
    }

    impl CommandRunner for Replay {
        fn run(
            &self,
            program: &str,
            args: &[String],
            stdin: Option<&str>,
        ) -> io::Result<CommandOutput> {
            self.calls.lock().unwrap().push((
                program.to_owned(),
                args.to_vec(),
                stdin.map(str::to_owned),
            ));
            let next = self.outputs.lock().unwrap().pop_front();
            Ok(next.unwrap_or_else(|| panic!("unexpected call of {program} {args:?}")))
        }
    }

    fn ok(stdout: &str) -> CommandOutput {
        CommandOutput {
            success: true,
            stdout: stdout.to_owned(),
            stderr: String::new(),
        }
    }

    fn failed(stderr: &str) -> CommandOutput {
        CommandOutput {
            success: false,
            stdout: String::new(),
            stderr: stderr.to_owned(),
        }
    }

    fn calls(slurm: &Slurm<Replay>) -> Vec<Call> {
        slurm.runner.calls.lock().unwrap().clone()
    }

    fn submitted(id: &str, stderr: &Path) -> Submitted {
        Submitted {
            id: JobId(id.to_owned()),
            name: format!("job{id}"),
            stderr: stderr.to_owned(),
        }
    }

    fn states(reports: &[JobReport]) -> Vec<JobState> {
        reports.iter().map(|r| r.state.clone()).collect()
    }

    fn failed_state(exit: Option<Exit>, cause: &str) -> JobState {
        JobState::Failed {
            exit,
            cause: cause.to_owned(),
        }
    }

    /// `true` named `x` on `cpus` cores, its output discarded.
    fn true_job(cpus: u32) -> JobSpec {
        JobSpec {
            name: "x".into(),
            argv: vec!["true".into()],
            workdir: "/".into(),
            stdout: "/dev/null".into(),
            stderr: "/dev/null".into(),
            cpus,
            ..JobSpec::default()
        }
    }

    #[test]
    fn submit_passes_the_spec_to_sbatch_and_reads_the_job_id() {
        let dir = tempfile::tempdir().unwrap();
        let slurm = Slurm::with_runner(Replay::new(vec![ok("1\n")]));
        let job = JobSpec {
            name: "characterise/imu1".into(),
            argv: vec!["/opt/driftlab".into(), "run".into(), "p.toml".into()],
            workdir: dir.path().to_owned(),
            stdout: "logs/imu1.out".into(),
            stderr: "logs/err/imu1.err".into(),
            after_ok: vec![JobId("7".into()), JobId("9".into())],
            cpus: 2,
            memory_mib: Some(1500),
            time_limit: Some(Duration::from_secs(90)),
            partition: Some("short".into()),
            extra_args: vec!["--qos=low".into()],
        };
        let sub = slurm.submit(&job).unwrap();
        assert_eq!(
            sub,
            Submitted {
                id: JobId("1".into()),
                name: "characterise/imu1".into(),
                stderr: dir.path().join("logs/err/imu1.err"),
            }
        );
        let workdir = dir.path().display();
        let expected: Vec<String> = [
            "--parsable".to_owned(),
            "--job-name=characterise/imu1".to_owned(),
            format!("--chdir={workdir}"),
            "--output=logs/imu1.out".to_owned(),
            "--error=logs/err/imu1.err".to_owned(),
            "--ntasks=1".to_owned(),
            "--cpus-per-task=2".to_owned(),
            "--mem=1500M".to_owned(),
            "--time=2".to_owned(),
            "--partition=short".to_owned(),
            "--dependency=afterok:7:9".to_owned(),
            "--kill-on-invalid-dep=yes".to_owned(),
            "--qos=low".to_owned(),
        ]
        .into();
        let script = "#!/bin/sh\nexec '/opt/driftlab' 'run' 'p.toml'\n".to_owned();
        assert_eq!(
            calls(&slurm),
            vec![("sbatch".to_owned(), expected, Some(script))]
        );
        // Slurm would not create them.
        assert!(dir.path().join("logs/err").is_dir());
    }

    #[test]
    fn submit_without_resources_or_dependencies_names_only_the_essentials() {
        let slurm = Slurm::with_runner(Replay::new(vec![ok("42;cluster-b\n")]));
        let job = true_job(1);
        // `--parsable` on a federation prints `id;cluster`.
        assert_eq!(slurm.submit(&job).unwrap().id, JobId("42".into()));
        let (_, args, _) = &calls(&slurm)[0];
        assert_eq!(
            args,
            &[
                "--parsable",
                "--job-name=x",
                "--chdir=/",
                "--output=/dev/null",
                "--error=/dev/null",
                "--ntasks=1",
                "--cpus-per-task=1"
            ]
        );
    }

    #[test]
    fn submit_reports_sbatch_errors_and_odd_output() {
        let job = true_job(0);
        let refused = "sbatch: error: Invalid numeric value \"0\" for --cpus-per-task.\n";
        let slurm = Slurm::with_runner(Replay::new(vec![
            failed(refused),
            ok("Submitted batch job 3\n"),
        ]));
        match slurm.submit(&job) {
            Err(SchedulerError::Command { command, stderr }) => {
                assert!(command.starts_with("sbatch --parsable --job-name=x"));
                assert_eq!(stderr, refused.trim());
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            slurm.submit(&job),
            Err(SchedulerError::Unexpected { output, .. }) if output == "Submitted batch job 3"
        ));
        let nothing = JobSpec {
            argv: Vec::new(),
            ..job
        };
        assert!(matches!(
            slurm.submit(&nothing),
            Err(SchedulerError::EmptyCommand { .. })
        ));
    }

    #[test]
    fn the_job_script_runs_the_argv_word_for_word() {
        // The reference is sh itself: each word must reach printf unchanged.
        let words = ["it's", "a b", "$HOME", "`id`", "\\n", "*", ""];
        let mut argv = vec!["printf".to_owned(), "[%s]\\n".to_owned()];
        argv.extend(words.iter().map(|w| (*w).to_owned()));
        let out = SystemRunner
            .run("sh", &["-s".to_owned()], Some(&job_script(&argv)))
            .unwrap();
        assert!(out.success, "{}", out.stderr);
        let expected: String = words.iter().map(|w| format!("[{w}]\n")).collect();
        assert_eq!(out.stdout, expected);
    }

    #[test]
    fn time_limits_round_up_to_whole_minutes() {
        let minutes = |s: f64| time_limit_minutes(Duration::from_secs_f64(s));
        assert_eq!(minutes(0.0), 1);
        assert_eq!(minutes(1.0), 1);
        assert_eq!(minutes(60.0), 1);
        assert_eq!(minutes(60.5), 2);
        assert_eq!(minutes(61.0), 2);
        assert_eq!(minutes(3600.0), 60);
    }

    #[test]
    fn output_paths_keep_a_literal_percent() {
        // Checked on the cluster: `--output='pct%%j dir/ok.out'` wrote `pct%j dir/ok.out`.
        assert_eq!(
            slurm_file_name(Path::new("/c/pct%j dir/ok.out")),
            "/c/pct%%j dir/ok.out"
        );
        assert_eq!(slurm_file_name(Path::new(r"/c/a\b%j")), r"/c/a\b%j");
    }

    #[test]
    fn poll_reads_every_state_from_one_squeue_call() {
        let dir = tempfile::tempdir().unwrap();
        let err = |id: &str| dir.path().join(format!("{id}.err"));
        std::fs::write(err("2"), "line1\nline2\n").unwrap();
        // A completed job's stderr is not read.
        std::fs::write(err("1"), "a warning\n").unwrap();
        let slurm = Slurm::with_runner(Replay::new(vec![ok(SQUEUE_RUNNING)]));
        let jobs: Vec<Submitted> = ["1", "2", "3", "4", "5", "6", "7"]
            .iter()
            .map(|id| submitted(id, &err(id)))
            .collect();
        let reports = slurm.poll(&jobs).unwrap();
        assert_eq!(
            states(&reports),
            vec![
                JobState::Completed,
                failed_state(Some(Exit::Code(3)), "FAILED NonZeroExitCode"),
                JobState::Cancelled {
                    dependency_failed: true
                },
                failed_state(Some(Exit::Signal(11)), "FAILED JobLaunchFailure"),
                JobState::Running,
                JobState::Running,
                JobState::Pending,
            ]
        );
        assert_eq!(reports[1].stderr_tail, ["line1", "line2"]);
        assert!(reports[0].stderr_tail.is_empty());
        assert_eq!(
            reports[1].state.to_string(),
            "failed with exit code 3 (FAILED NonZeroExitCode)"
        );
        let (program, args, _) = &calls(&slurm)[0];
        assert_eq!(program, "squeue");
        assert_eq!(
            args,
            &[
                "--noheader",
                "--states=all",
                "--Format=JobID:|,State:|,Reason:|,exit_code:|",
                "--jobs=1,2,3,4,5,6,7"
            ]
        );
        assert_eq!(calls(&slurm).len(), 1);
    }

    #[test]
    fn poll_decodes_cancellation_timeout_and_launch_failure() {
        let slurm = Slurm::with_runner(Replay::new(vec![ok(SQUEUE_ENDED)]));
        let none = Path::new("/nonexistent/err");
        // The fixture lists two states of job 5 (two captures); ask for each line's job.
        let lines: Vec<(JobId, JobState)> = SQUEUE_ENDED
            .lines()
            .map(|l| parse_squeue_line(l).unwrap())
            .collect();
        assert_eq!(
            lines.iter().map(|(_, s)| s.clone()).collect::<Vec<_>>(),
            vec![
                JobState::Cancelled {
                    dependency_failed: false
                },
                JobState::Running,
                JobState::TimedOut,
                // scontrol showed this job's ExitCode as 0:53.
                failed_state(Some(Exit::Signal(53)), "FAILED JobLaunchFailure"),
                JobState::Blocked,
            ]
        );
        let reports = slurm
            .poll(&[submitted("8", none), submitted("6", none)])
            .unwrap();
        assert_eq!(states(&reports), [JobState::TimedOut, JobState::Running]);
        assert!(JobState::Blocked.is_final() && !JobState::Running.is_final());
    }

    #[test]
    fn poll_asks_sacct_only_for_the_jobs_squeue_forgot() {
        let none = Path::new("/nonexistent/err");
        let slurm = Slurm::with_runner(Replay::new(vec![ok("1|COMPLETED|None|0|\n"), ok(SACCT)]));
        let ids = ["1", "9", "10", "11", "12", "13", "16", "77"];
        let jobs: Vec<Submitted> = ids.iter().map(|id| submitted(id, none)).collect();
        let reports = slurm.poll(&jobs).unwrap();
        assert_eq!(
            states(&reports),
            vec![
                JobState::Completed,
                JobState::Completed,
                failed_state(Some(Exit::Code(3)), "FAILED"),
                JobState::Cancelled {
                    dependency_failed: true
                },
                failed_state(Some(Exit::Signal(11)), "FAILED"),
                JobState::Cancelled {
                    dependency_failed: false
                },
                JobState::TimedOut,
                JobState::Unknown,
            ]
        );
        let (program, args, _) = &calls(&slurm)[1];
        assert_eq!(program, "sacct");
        assert_eq!(args[3], "--jobs=9,10,11,12,13,16,77");
    }

    #[test]
    fn a_cluster_without_accounting_is_asked_once() {
        let dir = tempfile::tempdir().unwrap();
        let err = dir.path().join("5.err");
        std::fs::write(&err, "partial\n").unwrap();
        let slurm = Slurm::with_runner(Replay::new(vec![
            failed(SQUEUE_NONE_KNOWN),
            failed(SACCT_NO_DATABASE),
            failed(SQUEUE_NONE_KNOWN),
        ]));
        let jobs = [submitted("5", &err)];
        for _ in 0..2 {
            let reports = slurm.poll(&jobs).unwrap();
            assert_eq!(states(&reports), [JobState::Unknown]);
            assert_eq!(reports[0].stderr_tail, ["partial"]);
        }
        let programs: Vec<String> = calls(&slurm).into_iter().map(|c| c.0).collect();
        assert_eq!(programs, ["squeue", "sacct", "squeue"]);
    }

    #[test]
    fn poll_reports_an_unreachable_controller_and_unknown_output() {
        let none = Path::new("/nonexistent/err");
        let slurm = Slurm::with_runner(Replay::new(vec![
            failed(SQUEUE_NO_CONTROLLER),
            ok("1|WEIRD_STATE|None|0|\n"),
        ]));
        let jobs = [submitted("1", none)];
        assert!(matches!(
            slurm.poll(&jobs),
            Err(SchedulerError::Command { stderr, .. }) if stderr.contains("Unable to contact")
        ));
        assert!(matches!(
            slurm.poll(&jobs),
            Err(SchedulerError::Unexpected { output, .. }) if output.contains("WEIRD_STATE")
        ));
    }

    #[test]
    fn cancel_names_every_job_and_accepts_ended_ones() {
        let slurm = Slurm::with_runner(Replay::new(vec![
            CommandOutput {
                success: true,
                stdout: String::new(),
                stderr: SCANCEL_ENDED.to_owned(),
            },
            failed(
                "scancel: error: Kill job error on job id 1: Unable to contact slurm controller (connect failure)\n",
            ),
        ]));
        let ids = [JobId("1".into()), JobId("5".into())];
        slurm.cancel(&ids).unwrap();
        assert_eq!(calls(&slurm)[0].1, ["1", "5"]);
        assert!(matches!(
            slurm.cancel(&ids),
            Err(SchedulerError::Command { .. })
        ));
    }

    #[test]
    fn tail_lines_reads_the_end_of_long_and_short_files() {
        let dir = tempfile::tempdir().unwrap();
        let long = dir.path().join("long.err");
        let text: String = (0..100_000).map(|i| format!("line {i}\r\n")).collect();
        std::fs::write(&long, &text).unwrap();
        let expected: Vec<String> = (99_980..100_000).map(|i| format!("line {i}")).collect();
        assert_eq!(tail_lines(&long, 20), expected);
        let short = dir.path().join("short.err");
        std::fs::write(&short, "only\nlines").unwrap();
        assert_eq!(tail_lines(&short, 20), ["only", "lines"]);
        assert!(tail_lines(&dir.path().join("missing"), 20).is_empty());
    }

    /// Against a real cluster (`.ci/slurm-cluster up`, its `SLURM_CONF` exported) when
    /// `DRIFTLAB_SLURM=1`: a two-job chain, a failing job and its dependant, and a job
    /// cancelled while it runs.
    #[test]
    fn a_real_cluster_runs_cancels_and_reports_jobs() {
        if std::env::var_os("DRIFTLAB_SLURM").is_none() {
            eprintln!("skipped: set DRIFTLAB_SLURM=1 with a Slurm cluster up");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let slurm = Slurm::new();
        let job = |name: &str, script: &str, after_ok: Vec<JobId>| JobSpec {
            name: format!("driftlab-test-{name}"),
            argv: vec!["sh".into(), "-c".into(), script.into()],
            workdir: dir.path().to_owned(),
            stdout: format!("out/{name}%1.out").into(),
            stderr: format!("out/{name}.err").into(),
            after_ok,
            cpus: 1,
            memory_mib: Some(100),
            time_limit: Some(Duration::from_secs(120)),
            ..JobSpec::default()
        };
        let first = slurm
            .submit(&job("first", "echo first >> order.txt; echo hello", vec![]))
            .unwrap();
        let second = slurm
            .submit(&job(
                "second",
                "test -s order.txt && echo second >> order.txt",
                vec![first.id.clone()],
            ))
            .unwrap();
        let failing = slurm
            .submit(&job(
                "failing",
                "echo oops >&2; echo \"it's bad\" >&2; exit 3",
                vec![],
            ))
            .unwrap();
        let never = slurm
            .submit(&job("never", "touch never", vec![failing.id.clone()]))
            .unwrap();
        let sleeper = slurm.submit(&job("sleeper", "sleep 300", vec![])).unwrap();
        let jobs = [first, second, failing, never, sleeper.clone()];
        let start = Instant::now();
        let mut cancelled = false;
        let reports = loop {
            let reports = slurm.poll(&jobs).unwrap();
            if !cancelled && reports[4].state == JobState::Running {
                slurm.cancel(std::slice::from_ref(&sleeper.id)).unwrap();
                cancelled = true;
            }
            if reports.iter().all(|r| r.state.is_final()) {
                break reports;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "jobs not done after 60 s: {reports:?}"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        assert_eq!(
            states(&reports),
            vec![
                JobState::Completed,
                JobState::Completed,
                failed_state(Some(Exit::Code(3)), "FAILED NonZeroExitCode"),
                JobState::Cancelled {
                    dependency_failed: true
                },
                JobState::Cancelled {
                    dependency_failed: false
                },
            ]
        );
        assert_eq!(reports[2].stderr_tail, ["oops", "it's bad"]);
        let read = |p: &str| std::fs::read_to_string(dir.path().join(p)).unwrap();
        assert_eq!(read("order.txt"), "first\nsecond\n");
        assert_eq!(read("out/first%1.out"), "hello\n");
        assert!(!dir.path().join("never").exists());
    }
}
