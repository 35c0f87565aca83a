//! The provenance block of a report: the pipeline's hash, every input file with its content
//! hash, the resolved parameters, the stage instances with their cache keys and the command
//! that reproduces the run.

use std::path::{Path, PathBuf};

use crate::config::Pipeline;
use crate::report::model::{InputFile, Provenance, StageProvenance};

/// Why an input could not be hashed.
#[derive(Debug, thiserror::Error)]
#[error("cannot hash input `{path}`: {message}")]
pub struct ProvenanceError {
    pub path: PathBuf,
    pub message: String,
}

/// The resolved analysis, model-selection and navigation parameters as JSON.
fn parameters(p: &Pipeline) -> serde_json::Value {
    serde_json::json!({
        "analysis": &p.analysis,
        "models": p.models.as_ref().map(|m| serde_json::json!({
            "set": &m.set,
            "options": &m.options,
            "joint": &m.joint,
            "evaluate": &m.evaluate,
        })),
        "navigation": &p.navigation,
    })
}

/// The command that reproduces the run: `driftlab run <pipeline> --output <dir>` (no file for
/// the embedded demo).
fn command(p: &Pipeline) -> String {
    let quote = |s: &str| {
        if s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:".contains(c))
        {
            s.to_owned()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let file = Path::new(&p.source_name);
    let mut cmd = "driftlab run".to_owned();
    if file.is_file() {
        cmd.push(' ');
        cmd.push_str(&quote(&p.source_name));
    }
    cmd.push_str(" --output ");
    cmd.push_str(&quote(&p.output.display().to_string()));
    cmd
}

/// The provenance of a run of `p` whose stage instances and cache keys are `stages`; input
/// files are hashed by `hash_file` (the run's memoised hasher, which has already read them).
pub fn provenance(
    p: &Pipeline,
    stages: Vec<StageProvenance>,
    hash_file: impl Fn(&Path) -> Result<String, String>,
) -> Result<Provenance, ProvenanceError> {
    let mut inputs = Vec::new();
    for (unit, role, path) in p.input_files() {
        let fail = |message: String| ProvenanceError {
            path: path.clone(),
            message,
        };
        let blake3 = hash_file(&path).map_err(fail)?;
        let bytes = std::fs::metadata(&path)
            .map_err(|e| fail(e.to_string()))?
            .len();
        inputs.push(InputFile {
            unit,
            role: role.to_owned(),
            path: path.display().to_string(),
            blake3,
            bytes,
        });
    }
    Ok(Provenance {
        pipeline_file: p.source_name.clone(),
        pipeline_blake3: p.source_blake3.clone(),
        inputs,
        parameters: parameters(p),
        command: command(p),
        stages,
    })
}
