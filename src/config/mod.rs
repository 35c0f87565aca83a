//! The pipeline file: TOML schema (`schema.rs`), validation into typed structs with located
//! diagnostics (`validate.rs`, `error.rs`), simulated sources (`simulate.rs`) and unit parsing
//! (`units.rs`: "deg/h", "m/s/√h", "mg", …).

mod analysis;
mod calibration;
mod defaults;
mod executor;
pub(crate) use defaults::wildcard_match;
pub mod error;
mod models;
mod navigation;
pub mod overrides;
pub mod pipeline;
mod report;
mod schema;
mod simulate;
mod study;
pub mod units;
mod validate;
mod wv_input;

#[cfg(test)]
mod reference_tests;
#[cfg(test)]
mod robustness_tests;

use std::path::{Path, PathBuf};

pub use error::ConfigError;
pub use pipeline::Pipeline;

/// The pipeline `driftlab run` uses when no file is given: `pipelines/demo.toml`, simulated
/// sources only.
pub const EMBEDDED_DEMO: &str = include_str!("../../pipelines/demo.toml");

/// What the command line adds to a pipeline file.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// The folder data paths resolve against, winning over the file's `data_root`
    /// (`--data-root`, or the environment variable `DRIFTLAB_DATA_ROOT`).
    pub data_root: Option<PathBuf>,
    /// `--set key.path=value` overrides, in order.
    pub overrides: Vec<String>,
}

/// Read and validate a pipeline file; relative paths resolve against its folder.
pub fn load(path: &Path, options: &LoadOptions) -> Result<Pipeline, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), base, options)
}

/// Validate pipeline text (e.g. the embedded demo) with relative paths against `base_dir`.
pub fn parse(
    text: &str,
    source_name: &str,
    base_dir: &Path,
    options: &LoadOptions,
) -> Result<Pipeline, ConfigError> {
    let text = overrides::apply(text, &options.overrides)?;
    // Messages of an overridden document quote the text that was checked.
    let shown = if options.overrides.is_empty() {
        source_name.to_owned()
    } else {
        format!("{source_name} (with --set)")
    };
    let mut p = validate::parse_pipeline(&text, &shown, base_dir, options.data_root.as_deref())?;
    p.source_name = source_name.to_owned();
    p.overrides = options.overrides.clone();
    Ok(p)
}
