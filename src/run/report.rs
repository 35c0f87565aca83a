//! The `report` stage: the report model built from every unit's results and the drives,
//! rendered as `report.json`, `tables/*.csv` and the HTML/PDF documents.

use std::collections::BTreeMap;
use std::path::Path;

use super::navigation::drives;
use super::{Ctx, RunError};
use crate::cache::timestamp::now_utc;
use crate::engine::outputs::Outputs;
use crate::engine::plan::{Kind, Subject};
use crate::report::build::{BuildError, UnitReport, build};
use crate::report::outage_section::section as outage_section;
use crate::report::output::files;
use crate::stages::calibrate::CalibrationResult;
use crate::stages::characterise::ChannelResult;
use crate::stages::select::ModelSelection;

/// The results of one unit the report reads.
struct UnitResults {
    calibration: Option<CalibrationResult>,
    characterisation: Option<Vec<ChannelResult>>,
    selection: Option<ModelSelection>,
}

/// `report`: build and render the report; the provenance lists every other stage's key.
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
    let mut model = build(p, &units, more, now_utc(), versions)?;
    let keys: BTreeMap<String, String> = ctx
        .plan
        .stages
        .iter()
        .enumerate()
        .filter(|(_, s)| !matches!((s.kind, &s.subject), (Kind::Report, Subject::Pipeline)))
        .filter_map(|(i, s)| Some((s.id.clone(), ctx.results.record(i)?.key)))
        .collect();
    model.provenance.cache_keys = Some(keys);
    let mut out = Outputs::new(&());
    for (path, bytes) in files(&model, spec, Path::new(""))? {
        out.file(path.to_string_lossy().replace('\\', "/"), bytes);
    }
    Ok(out)
}
