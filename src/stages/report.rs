//! The report stage `report`: the report model built from every unit's results and the
//! drives, rendered as `report.json`, `tables/*.csv` and the HTML/PDF documents (see
//! [`crate::report`]); its provenance lists every other stage with its cache key.

use std::path::{Path, PathBuf};

use serde_json::json;

use super::calibrate::CalibrationResult;
use super::characterise::ChannelResult;
use super::select::ModelSelection;
use super::{Ctx, Kind, Planner, Scope, StageError, StageId};
use crate::cache::timestamp::now_utc;
use crate::engine::{Outputs, Resources};
use crate::report::build::{UnitReport, build};
use crate::report::model::StageProvenance;
use crate::report::outage_section::section as outage_section;
use crate::report::output::files;
use crate::report::provenance::provenance;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "report";

/// The version of the report: bump it when the report's content changes (2: the drive
/// stages are listed in the provenance).
pub(super) const VERSION: u32 = 2;

/// What a cluster job of this kind asks for by default (typesetting the PDF: a few seconds).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 2048,
    time_min: 30,
};

/// Plan `report` when the pipeline has a `[report]`: it reads every other stage, and the
/// files of a template folder.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let Scope::Pipeline = scope else { return };
    let Some(spec) = &b.p.report else { return };
    let reads: Vec<StageId> = b.stages().iter().map(|s| s.id.clone()).collect();
    let params = json!({
        "name": b.p.name,
        "title": b.p.title,
        "report": spec,
        "pipeline_blake3": b.p.source_blake3,
        "overrides": b.p.overrides,
    });
    let files = spec
        .templates
        .as_deref()
        .map(template_files)
        .unwrap_or_default();
    b.push(StageId::Report {}, (NAME, VERSION), &reads, params, files);
}

/// Every file of a template folder, sorted (a missing folder was refused by `check`).
fn template_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

/// The results of one unit the report reads.
struct UnitResults {
    calibration: Option<CalibrationResult>,
    characterisation: Option<Vec<ChannelResult>>,
    selection: Option<ModelSelection>,
}

/// `report`: build and render the report; the provenance lists every other stage with its
/// cache key and when it was computed.
pub(super) fn run(ctx: &Ctx<'_>) -> Result<Outputs, StageError> {
    let p = ctx.p;
    let spec = p.report.as_ref().expect("planned with [report]");
    let mut results = Vec::with_capacity(p.units.len());
    for u in &p.units {
        results.push(UnitResults {
            calibration: ctx.maybe(&StageId::Calibrate { unit: u.id.clone() })?,
            characterisation: super::characterise::results(ctx, &u.id)?,
            selection: super::select::selection(ctx, &u.id)?,
        });
    }
    let units: Vec<UnitReport<'_>> = p
        .units
        .iter()
        .zip(&results)
        .map(|(u, r)| UnitReport {
            id: &u.id,
            label: u.label.as_deref(),
            calibration: r.calibration.as_ref(),
            characterisation: r.characterisation.as_deref(),
            selection: r.selection.as_ref(),
        })
        .collect();
    let report_failed = |e: &dyn std::fmt::Display| StageError::Report(e.to_string());
    let drives = super::navigate::drives(ctx)?;
    let more = if drives.is_empty() {
        Vec::new()
    } else {
        let studies = super::study::studies(ctx)?;
        vec![outage_section(&drives, &studies).map_err(|e| report_failed(&e))?]
    };
    let versions = Kind::ALL
        .iter()
        .filter(|k| **k != Kind::Report)
        .map(|k| (k.name().to_owned(), k.version()))
        .collect();
    let stages: Vec<StageProvenance> = ctx
        .stages()
        .iter()
        .enumerate()
        .filter(|(_, s)| s.id.kind() != Kind::Report)
        .filter_map(|(i, s)| {
            let record = ctx.record(i)?;
            Some(StageProvenance {
                id: s.id.to_string(),
                kind: s.kind.to_owned(),
                version: s.version,
                key: record.key,
                status: format!("computed {}", record.finished_at),
            })
        })
        .collect();
    let provenance = provenance(p, stages, |path| {
        ctx.hasher.hash_file(path).map_err(|e| e.to_string())
    })
    .map_err(|e| report_failed(&e))?;
    let model =
        build(p, &units, more, now_utc(), versions, provenance).map_err(|e| report_failed(&e))?;
    let mut out = Outputs::new(&());
    for (path, bytes) in files(&model, spec, Path::new("")).map_err(|e| report_failed(&e))? {
        out.file(path.to_string_lossy().replace('\\', "/"), bytes);
    }
    Ok(out)
}
