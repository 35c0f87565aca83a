//! The `report` stage: the report model built from every unit's results and the drives,
//! rendered as `report.json`, `tables/*.csv` and the HTML/PDF documents.

use std::path::Path;

use super::navigation::drives;
use super::{Ctx, RunError};
use crate::cache::timestamp::now_utc;
use crate::engine::outputs::Outputs;
use crate::engine::plan::Kind;
use crate::report::build::{BuildError, UnitReport, build};
use crate::report::model::StageProvenance;
use crate::report::outage_section::section as outage_section;
use crate::report::output::files;
use crate::report::provenance::provenance;
use crate::stages::calibrate::CalibrationResult;
use crate::stages::characterise::ChannelResult;
use crate::stages::select::ModelSelection;

/// The results of one unit the report reads.
struct UnitResults {
    calibration: Option<CalibrationResult>,
    characterisation: Option<Vec<ChannelResult>>,
    selection: Option<ModelSelection>,
}

/// `report`: build and render the report; the provenance lists every other stage with its
/// cache key and when it was computed.
pub(super) fn report(ctx: &Ctx<'_>) -> Result<Outputs, RunError> {
    let p = ctx.p;
    let spec = p.report.as_ref().expect("planned with [report]");
    let mut results = Vec::with_capacity(p.units.len());
    for u in &p.units {
        results.push(UnitResults {
            calibration: ctx.maybe(&format!("calibrate/{}", u.id))?,
            characterisation: ctx.maybe(&format!("characterise/{}", u.id))?,
            selection: ctx.maybe(&format!("select/{}", u.id))?,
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
    let drives = drives(ctx)?;
    let more = if drives.is_empty() {
        Vec::new()
    } else {
        vec![outage_section(&drives).map_err(BuildError::from)?]
    };
    let versions = Kind::ALL
        .iter()
        .filter(|k| **k != Kind::Report)
        .map(|k| (k.name().to_owned(), k.version()))
        .collect();
    let stages: Vec<StageProvenance> = ctx
        .plan
        .stages
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind != Kind::Report)
        .filter_map(|(i, s)| {
            let record = ctx.results.record(i)?;
            Some(StageProvenance {
                id: s.id.clone(),
                kind: s.kind.name().to_owned(),
                version: s.kind.version(),
                key: record.key,
                status: format!("computed {}", record.finished_at),
            })
        })
        .collect();
    let provenance = provenance(p, stages, |path| {
        ctx.hasher.hash_file(path).map_err(|e| e.to_string())
    })
    .map_err(BuildError::from)?;
    let model = build(p, &units, more, now_utc(), versions, provenance)?;
    let mut out = Outputs::new(&());
    for (path, bytes) in files(&model, spec, Path::new(""))? {
        out.file(path.to_string_lossy().replace('\\', "/"), bytes);
    }
    Ok(out)
}
