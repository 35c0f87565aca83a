//! The `driftlab` binary: parse the command line, call the library, render errors.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use driftlab::cache::PipelineLock;
use driftlab::cli::{CacheArgs, Cli, Command, ExecutorArg, SourceArgs, Target};
use driftlab::config::pipeline::{ReportFormat, ReportSpec};
use driftlab::config::{self, ConfigError, Pipeline};
use driftlab::engine::{
    self, Catalogue, ClusterOptions, EngineError, Executor, Failure, Locations, RunOptions, State,
};
use driftlab::stages::{StageError, Stages};

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    match cli.command {
        Command::Check { pipeline, source } => match config::load(&pipeline, &source.options()) {
            Ok(p) => {
                let sources: usize = p.units.iter().map(|u| u.source_count()).sum();
                let stages = Stages::plan(&p).stages.len();
                println!(
                    "{}: valid — pipeline `{}`, {} unit{}, {} source{}, {} stage{}",
                    pipeline.display(),
                    p.name,
                    p.units.len(),
                    plural(p.units.len()),
                    sources,
                    plural(sources),
                    stages,
                    plural(stages)
                );
                ExitCode::SUCCESS
            }
            Err(e) => config_failure(e),
        },
        Command::Run {
            target,
            only,
            force,
            force_all,
            dry_run,
            jobs,
            keep_going,
            executor,
            slurm_partition,
            slurm_args,
            detach,
            as_job,
        } => {
            let (p, at) = match located(&target) {
                Ok(x) => x,
                Err(code) => return code,
            };
            if detach && executor == ExecutorArg::Local {
                eprintln!("error: --detach needs a cluster executor (--executor slurm)");
                return ExitCode::from(2);
            }
            let executor = match executor {
                ExecutorArg::Local => Executor::Local,
                ExecutorArg::Slurm => Executor::Slurm(ClusterOptions {
                    partition: slurm_partition,
                    extra_args: slurm_args
                        .iter()
                        .flat_map(|a| a.split_whitespace().map(str::to_owned))
                        .collect(),
                    detach,
                    poll_s: 0.0,
                }),
            };
            let opts = RunOptions {
                only,
                force,
                force_all,
                dry_run,
                jobs,
                keep_going,
                cached_inputs_only: false,
                executor,
                as_job,
            };
            run(&p, &at, &opts)
        }
        Command::Report { target, format } => {
            let (mut p, at) = match located(&target) {
                Ok(x) => x,
                Err(code) => return code,
            };
            let spec = p.report.get_or_insert_with(|| ReportSpec {
                title: None,
                formats: vec![ReportFormat::Html, ReportFormat::Pdf],
                templates: None,
            });
            if !format.is_empty() {
                spec.formats = format;
            }
            let opts = RunOptions {
                only: vec!["report".into()],
                cached_inputs_only: true,
                ..RunOptions::default()
            };
            run(&p, &at, &opts)
        }
        Command::Status {
            pipeline,
            source,
            cache,
        } => {
            let (p, at) = match located_file(pipeline, source, cache) {
                Ok(x) => x,
                Err(code) => return code,
            };
            match engine::status::<Stages>(&p, &at) {
                Ok(rows) => {
                    print!("{}", engine::status_text(&rows));
                    if rows.iter().all(|r| r.state == State::Fresh) {
                        ExitCode::SUCCESS
                    } else {
                        ExitCode::from(1)
                    }
                }
                Err(e) => engine_failure(e),
            }
        }
        Command::Explain {
            pipeline,
            stage,
            source,
            cache,
        } => {
            let (p, at) = match located_file(pipeline, source, cache) {
                Ok(x) => x,
                Err(code) => return code,
            };
            match engine::explain::<Stages>(&p, &at, &stage) {
                Ok(t) => {
                    print!("{t}");
                    ExitCode::SUCCESS
                }
                Err(e) => engine_failure(e),
            }
        }
        Command::Dag {
            pipeline,
            dot,
            source,
        } => match load(Some(&pipeline), &source, None) {
            Ok(p) => {
                print!("{}", engine::dag::<Stages>(&p, dot));
                ExitCode::SUCCESS
            }
            Err(code) => code,
        },
        Command::Gc { pipelines, cache } => {
            let first = pipelines.first().map(PathBuf::as_path);
            let dir = Locations::new(first, cache.dir()).cache;
            let mut locks = Vec::new();
            let paths: Vec<PathBuf> = if pipelines.is_empty() {
                vec![Locations::new(None, cache.dir()).lock]
            } else {
                pipelines
                    .iter()
                    .map(|p| Locations::new(Some(p), cache.dir()).lock)
                    .collect()
            };
            for path in paths {
                match PipelineLock::read(&path) {
                    Ok(Some(l)) => locks.push(l),
                    Ok(None) => eprintln!(
                        "note: no lock file {}: nothing of that pipeline is kept",
                        path.display()
                    ),
                    Err(e) => return engine_failure(e.into()),
                }
            }
            match engine::gc(&dir, &locks) {
                Ok(r) => {
                    println!("{}: {r}", dir.display());
                    ExitCode::SUCCESS
                }
                Err(e) => engine_failure(e),
            }
        }
    }
}

/// The pipeline of `t` and where its cache and lock file are.
fn located(t: &Target) -> Result<(Pipeline, Locations), ExitCode> {
    let p = load(t.pipeline.as_deref(), &t.source, t.output.clone())?;
    Ok((p, Locations::new(t.pipeline.as_deref(), t.cache.dir())))
}

/// [`located`] for a verb that needs a pipeline file and writes no outputs.
fn located_file(
    pipeline: PathBuf,
    source: SourceArgs,
    cache: CacheArgs,
) -> Result<(Pipeline, Locations), ExitCode> {
    located(&Target {
        pipeline: Some(pipeline),
        output: None,
        source,
        cache,
    })
}

/// Load the pipeline (the embedded demo without a path), with the output folder override.
fn load(
    pipeline: Option<&Path>,
    source: &SourceArgs,
    output: Option<PathBuf>,
) -> Result<Pipeline, ExitCode> {
    let options = source.options();
    let loaded = match pipeline {
        Some(path) => config::load(path, &options),
        None => config::parse(
            config::EMBEDDED_DEMO,
            "<embedded demo pipeline>",
            Path::new("."),
            &options,
        ),
    };
    let mut p = loaded.map_err(config_failure)?;
    if let Some(dir) = output {
        p.output = dir;
    }
    Ok(p)
}

/// Run the engine and render its outcome: the summary on stdout, progress and failures on
/// stderr.
fn run(p: &Pipeline, at: &Locations, opts: &RunOptions) -> ExitCode {
    let outcome = match driftlab::run(p, at, opts) {
        Ok(o) => o,
        Err(e) => return engine_failure(e),
    };
    if let Some(s) = &outcome.summary {
        print!("{}", s.text);
    }
    eprint!("{}", outcome.report);
    let Some((_, first)) = outcome.errors.first() else {
        return ExitCode::SUCCESS;
    };
    let code = run_code(first);
    for (stage, e) in outcome.errors {
        eprintln!("stage {stage} failed:");
        eprintln!("{:?}", miette::Report::new(e));
    }
    ExitCode::from(code)
}

/// The exit code of a failed stage (see `cli::EXIT_CODES`).
fn run_code(e: &Failure<StageError>) -> u8 {
    match e {
        // A stage job's own exit code is the stage's (3, 4 or 5); a crash or a kill is 5.
        Failure::Job { exit, .. } => exit
            .and_then(|c| u8::try_from(c).ok())
            .filter(|c| (3..=5).contains(c))
            .unwrap_or(5),
        Failure::Stage(StageError::Input(_)) => 3,
        Failure::Stage(StageError::Analysis(_)) => 5,
        Failure::Stage(StageError::Report(_) | StageError::Result(_))
        | Failure::Cache(_)
        | Failure::Output(_) => 4,
    }
}

fn engine_failure(e: EngineError) -> ExitCode {
    let code = match &e {
        EngineError::Cache(_) | EngineError::Output(_) | EngineError::Cluster(_) => 4,
        EngineError::UnknownStage { .. } => 2,
        EngineError::NotCached { .. } => 6,
    };
    eprintln!("{:?}", miette::Report::new(e));
    ExitCode::from(code)
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// Render a pipeline error with its source snippets; exit 2 when unreadable, else 1.
fn config_failure(e: ConfigError) -> ExitCode {
    let code = match &e {
        ConfigError::Read { .. } | ConfigError::Override(_) => 2,
        ConfigError::Invalid { .. } => 1,
    };
    eprintln!("{:?}", miette::Report::new(e));
    ExitCode::from(code)
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}
