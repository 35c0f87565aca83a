//! The stages across units: the joint (multi-replicate) fit of `[models] joint` and the
//! comparison of the units' selections. Files go under `<output>/across-units/`.

use super::unit::gmwm_input;
use super::{Ctx, RunError};
use crate::engine::outputs::Outputs;
use crate::engine::plan::Kind;
use crate::report::{across_units as unit_comparison, selection};
use crate::stages::select::{ModelSelection, Replicate, select_joint};

const DIR: &str = "across-units";

/// `joint`: one parameter set per axis fitted to the stacked wavelet variances of the
/// listed units (those with a GMWM input).
pub(super) fn joint(ctx: &Ctx<'_>) -> Result<Outputs, RunError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let mut inputs = Vec::new();
    for id in &models.joint {
        if ctx.plan.index(&format!("select/{id}")).is_some() {
            inputs.push((id.as_str(), gmwm_input(ctx, ctx.unit(id))?));
        }
    }
    let replicates: Vec<Replicate<'_>> = inputs
        .iter()
        .map(|(unit, (axes, dt_s))| Replicate {
            unit,
            axes,
            dt_s: *dt_s,
        })
        .collect();
    let joint = select_joint(&replicates, models)?;
    let mut out = Outputs::new(&joint).with_text(selection::text(&joint, &models.set.name));
    out.json_file(format!("{DIR}/joint_selection.json"), &joint);
    for (name, table) in selection::tables(&joint) {
        out.file(format!("{DIR}/joint_{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// `compare`: which model each unit chose, and the parameters of one common structure per
/// unit with their spread.
pub(super) fn compare(ctx: &Ctx<'_>) -> Result<Outputs, RunError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let mut selections: Vec<(String, ModelSelection)> = Vec::new();
    for s in ctx.plan.stages.iter().filter(|s| s.kind == Kind::Select) {
        let unit = s.id.trim_start_matches("select/").to_owned();
        selections.push((unit, ctx.maybe(&s.id)?.expect("a planned stage")));
    }
    let joint: Option<ModelSelection> = ctx.maybe("joint")?;
    let by_unit: Vec<(&str, &ModelSelection)> =
        selections.iter().map(|(u, s)| (u.as_str(), s)).collect();
    let mut text = unit_comparison::text(&by_unit, joint.as_ref(), &models.joint);
    if let Some(t) = ctx.text("joint")? {
        text.push_str(&t);
    }
    let mut out = Outputs::new(&()).with_text(text);
    for (name, table) in unit_comparison::tables(&by_unit, joint.as_ref()) {
        out.file(format!("{DIR}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}
