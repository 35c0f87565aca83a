//! The pipeline file: TOML schema (`schema.rs`), validation into typed structs with located
//! diagnostics (`validate.rs`, `error.rs`), simulated sources (`simulate.rs`) and unit parsing
//! (`units.rs`: "deg/h", "m/s/√h", "mg", …).

mod analysis;
mod calibration;
pub mod error;
mod models;
pub mod pipeline;
mod report;
mod schema;
mod simulate;
pub mod units;
mod validate;

use std::path::Path;

pub use error::ConfigError;
pub use pipeline::Pipeline;

/// The pipeline `driftlab run` uses when no file is given: `pipelines/demo.toml`, simulated
/// sources only.
pub const EMBEDDED_DEMO: &str = include_str!("../../pipelines/demo.toml");

/// Read and validate a pipeline file; relative paths resolve against its folder.
pub fn load(path: &Path) -> Result<Pipeline, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut p = validate::parse_pipeline(&text, &path.display().to_string(), base)?;
    p.source_name = path.display().to_string();
    Ok(p)
}

/// Validate pipeline text (e.g. the embedded demo) with relative paths against `base_dir`.
pub fn parse(text: &str, source_name: &str, base_dir: &Path) -> Result<Pipeline, ConfigError> {
    let mut p = validate::parse_pipeline(text, source_name, base_dir)?;
    p.source_name = source_name.to_owned();
    Ok(p)
}
