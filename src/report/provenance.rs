//! The provenance block of a report: the pipeline's hash, every input file with its content
//! hash, the resolved parameters, the stage instances with their cache keys and the command
//! that reproduces the run.

use std::path::{Path, PathBuf};

use crate::config::Pipeline;
use crate::config::pipeline::{CalibrationSource, ImuSource};
use crate::report::model::{InputFile, Provenance, StageProvenance};

/// Why an input could not be hashed.
#[derive(Debug, thiserror::Error)]
#[error("cannot hash input `{path}`: {message}")]
pub struct ProvenanceError {
    pub path: PathBuf,
    pub message: String,
}

/// Every data file the pipeline reads: (unit, role, path), in pipeline order.
pub(crate) fn input_files(p: &Pipeline) -> Vec<(String, &'static str, PathBuf)> {
    let mut out = Vec::new();
    for u in &p.units {
        let mut add = |role, path: &Path| out.push((u.id.clone(), role, path.to_path_buf()));
        for (role, src) in [("static", &u.static_log), ("dynamic", &u.dynamic)] {
            if let Some(ImuSource::File { spec, .. }) = src {
                add(role, &spec.path);
            }
        }
        for (role, src) in [("gnss", &u.gnss), ("reference", &u.reference)] {
            if let Some(spec) = src {
                add(role, &spec.path);
            }
        }
        if let Some(c) = &u.calibration
            && let CalibrationSource::File {
                spec,
                windows,
                static_gyro,
            } = &c.source
        {
            add("calibration", &spec.path);
            let own = windows
                .iter()
                .chain(static_gyro.as_ref().map(|g| &g.window))
                .filter_map(|w| w.path.as_deref());
            for path in own {
                add("calibration", path);
            }
        }
    }
    out.sort_by(|a, b| (&a.0, a.1, &a.2).cmp(&(&b.0, b.1, &b.2)));
    out.dedup();
    out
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
    for (unit, role, path) in input_files(p) {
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
