//! The `driftlab` binary: parse the command line, call the library, render errors.

use std::process::ExitCode;

use clap::Parser;
use driftlab::cli::{Cli, Command};
use driftlab::config::{self, ConfigError};
use driftlab::run::{RunError, run_pipeline};

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    match cli.command {
        Command::Check { pipeline, source } => match config::load(&pipeline, &source.options()) {
            Ok(p) => {
                let sources: usize = p.units.iter().map(|u| u.source_count()).sum();
                println!(
                    "{}: valid — pipeline `{}`, {} unit{}, {} source{}",
                    pipeline.display(),
                    p.name,
                    p.units.len(),
                    plural(p.units.len()),
                    sources,
                    plural(sources)
                );
                ExitCode::SUCCESS
            }
            Err(e) => config_failure(e),
        },
        Command::Run {
            pipeline,
            output,
            source,
        } => {
            let options = source.options();
            let loaded = match &pipeline {
                Some(path) => config::load(path, &options),
                None => config::parse(
                    config::EMBEDDED_DEMO,
                    "<embedded demo pipeline>",
                    std::path::Path::new("."),
                    &options,
                ),
            };
            let mut p = match loaded {
                Ok(p) => p,
                Err(e) => return config_failure(e),
            };
            if let Some(dir) = output {
                p.output = dir;
            }
            match run_pipeline(&p) {
                Ok(summary) => {
                    print!("{}", summary.text);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    let code = match &e {
                        RunError::Input(_) => 3,
                        RunError::Analysis(_)
                        | RunError::Calibration { .. }
                        | RunError::Selection { .. }
                        | RunError::Evaluation { .. }
                        | RunError::Joint(_)
                        | RunError::Navigation { .. } => 5,
                        RunError::Output { .. }
                        | RunError::ReportBuild(_)
                        | RunError::ReportRender(_) => 4,
                    };
                    eprintln!("{:?}", miette::Report::new(e));
                    ExitCode::from(code)
                }
            }
        }
    }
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
