//! The comparison across units `compare`: which model each unit (and the joint fit)
//! selected, per axis and per sensor type, and the parameters of one common structure per
//! sensor type side by side — one column per unit, then their mean, standard deviation and
//! range. Writes `across-units/selection_by_unit.csv` and `parameters_by_unit.csv`.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde_json::json;

use super::joint::DIR;
use super::select::ModelSelection;
use super::{Ctx, Planner, Scope, StageError, StageId};
use crate::display::physical_display;
use crate::engine::{Outputs, Resources};
use crate::imu_log::{ChannelId, Sensor};
use crate::io::artefact::{CsvTable, num};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "compare";

/// The version of the comparison across units; bump it when its tables change.
pub(super) const VERSION: u32 = 1;

/// What a cluster job of this kind asks for by default (tables only).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 1024,
    time_min: 10,
};

/// The selections to compare: (unit id, selection); the joint fit under the id `joint`.
type Selections<'a> = [(&'a str, &'a ModelSelection)];

/// The units with a model selection, in pipeline order.
fn selected_units<'a>(b: &Planner<'a>) -> Vec<&'a str> {
    b.stages()
        .iter()
        .filter_map(|s| match &s.id {
            StageId::Select { unit } => Some(b.p.unit(unit).id.as_str()),
            _ => None,
        })
        .collect()
}

/// Plan `compare` when at least two units have a selection, or there is a joint fit.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Pipeline, Some(models)) = (scope, &b.p.models) else {
        return;
    };
    let mut reads: Vec<StageId> = selected_units(b)
        .into_iter()
        .map(|unit| StageId::Select { unit: unit.into() })
        .collect();
    let joint = b.index(&StageId::Joint {}).is_some();
    if reads.len() < 2 && !joint {
        return;
    }
    reads.push(StageId::Joint {});
    let params = json!({ "set": models.set.name, "joint": models.joint });
    b.push(
        StageId::Compare {},
        (NAME, VERSION),
        &reads,
        params,
        Vec::new(),
    );
}

/// `compare`: which model each unit chose, and the parameters of one common structure per
/// unit with their spread.
pub(super) fn run(ctx: &Ctx<'_>) -> Result<Outputs, StageError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let mut selections: Vec<(&str, ModelSelection)> = Vec::new();
    for s in ctx.stages() {
        if let StageId::Select { unit } = &s.id {
            selections.push((unit, ctx.result(&s.id)?));
        }
    }
    let joint: Option<ModelSelection> = ctx.maybe(&StageId::Joint {})?;
    let by_unit: Vec<(&str, &ModelSelection)> = selections.iter().map(|(u, s)| (*u, s)).collect();
    let mut text = text(&by_unit, joint.as_ref(), &models.joint);
    if let Some(t) = ctx.text(&StageId::Joint {})? {
        text.push_str(&t);
    }
    let mut out = Outputs::new(&()).with_text(text);
    for (name, table) in tables(&by_unit, joint.as_ref()) {
        out.file(format!("{DIR}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// The common structure per sensor type: the joint fit's choice when given, else the index
/// chosen by most units (ties: the smaller index).
fn common_structure(
    units: &Selections<'_>,
    joint: Option<&ModelSelection>,
) -> BTreeMap<Sensor, usize> {
    if let Some(j) = joint {
        return j.per_sensor.iter().map(|c| (c.sensor, c.index)).collect();
    }
    let mut votes: BTreeMap<Sensor, BTreeMap<usize, usize>> = BTreeMap::new();
    for (_, s) in units {
        for c in &s.per_sensor {
            *votes
                .entry(c.sensor)
                .or_default()
                .entry(c.index)
                .or_default() += 1;
        }
    }
    votes
        .into_iter()
        .map(|(sensor, v)| {
            let best = v
                .iter()
                .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
                .map(|(i, _)| *i)
                .expect("a vote");
            (sensor, best)
        })
        .collect()
}

/// The tables: (file name, table).
fn tables(units: &Selections<'_>, joint: Option<&ModelSelection>) -> Vec<(&'static str, CsvTable)> {
    let mut all: Vec<(&str, &ModelSelection)> = units.to_vec();
    if let Some(j) = joint {
        all.push(("joint", j));
    }
    let mut chosen = CsvTable::new(&[
        "unit",
        "channel",
        "axis_index",
        "axis_model",
        "sensor_index",
        "sensor_model",
    ]);
    for (id, s) in &all {
        for r in &s.rankings {
            let Some(channel) = r.channel else { continue };
            let axis = r.selected_row();
            let sensor = s.sensor_choice(channel.sensor);
            chosen.push(vec![
                (*id).to_owned(),
                channel.to_string(),
                axis.index.to_string(),
                axis.model.to_string(),
                sensor.map_or_else(String::new, |c| c.index.to_string()),
                sensor.map_or_else(String::new, |c| c.model.to_string()),
            ]);
        }
    }
    let common = common_structure(units, joint);
    let mut header: Vec<String> = ["channel", "model", "component", "kind", "parameter", "unit"]
        .map(str::to_owned)
        .to_vec();
    header.extend(all.iter().map(|(id, _)| (*id).to_owned()));
    header.extend(
        [
            "mean_of_units",
            "sd_of_units",
            "min_of_units",
            "max_of_units",
        ]
        .map(str::to_owned),
    );
    let mut params = CsvTable::with_columns(header);
    for row in parameter_rows(&all, &common) {
        let of_units = &row.values[..units.len()];
        let n = of_units.len() as f64;
        let mean = of_units.iter().sum::<f64>() / n;
        let sd = if of_units.len() > 1 {
            (of_units.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            f64::NAN
        };
        let mut cells = vec![
            row.channel.to_string(),
            row.model.clone(),
            row.component.to_string(),
            row.kind.to_owned(),
            row.parameter.to_owned(),
            row.unit.to_owned(),
        ];
        cells.extend(row.values.iter().map(|v| num(*v)));
        cells.extend([
            num(mean),
            num(sd),
            num(of_units.iter().copied().fold(f64::INFINITY, f64::min)),
            num(of_units.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
        ]);
        params.push(cells);
    }
    vec![
        ("selection_by_unit.csv", chosen),
        ("parameters_by_unit.csv", params),
    ]
}

/// One parameter of the common structure on one axis, across the selections (display units).
struct ParameterRow {
    channel: ChannelId,
    model: String,
    component: usize,
    kind: &'static str,
    parameter: &'static str,
    unit: &'static str,
    values: Vec<f64>,
}

fn parameter_rows(all: &Selections<'_>, common: &BTreeMap<Sensor, usize>) -> Vec<ParameterRow> {
    let Some((_, first)) = all.first() else {
        return Vec::new();
    };
    let mut rows = Vec::new();
    for r in &first.rankings {
        let Some(channel) = r.channel else { continue };
        let Some(&index) = common.get(&channel.sensor) else {
            continue;
        };
        let per_unit: Vec<Vec<(f64, &'static str, &'static str, &'static str)>> = all
            .iter()
            .map(|(_, s)| {
                s.rankings
                    .iter()
                    .find(|x| x.channel == Some(channel))
                    .and_then(|x| x.fit(index))
                    .map(|fit| {
                        fit.physical(s.dt_s)
                            .into_iter()
                            .map(|p| {
                                let (v, unit) = physical_display(
                                    channel.sensor,
                                    p.param.si_unit,
                                    p.param.value_si,
                                );
                                (v, unit, p.kind.code(), p.param.name)
                            })
                            .collect()
                    })
                    .unwrap_or_default()
            })
            .collect();
        let model = r
            .fit(index)
            .map_or_else(String::new, |f| f.model.to_string());
        for (k, &(_, unit, kind, parameter)) in per_unit[0].iter().enumerate() {
            rows.push(ParameterRow {
                channel,
                model: model.clone(),
                component: k + 1,
                kind,
                parameter,
                unit,
                values: per_unit
                    .iter()
                    .map(|u| u.get(k).map_or(f64::NAN, |p| p.0))
                    .collect(),
            });
        }
    }
    rows
}

/// The text summary: the structure each unit chose per sensor type, and whether they agree.
fn text(units: &Selections<'_>, joint: Option<&ModelSelection>, joint_units: &[String]) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "\nacross units:");
    let mut by_sensor: BTreeMap<Sensor, Vec<String>> = BTreeMap::new();
    for (id, s) in units {
        for c in &s.per_sensor {
            by_sensor
                .entry(c.sensor)
                .or_default()
                .push(format!("{id}: {} ({})", c.model, c.index));
        }
    }
    for (sensor, choices) in &by_sensor {
        let distinct: std::collections::BTreeSet<&str> = choices
            .iter()
            .map(|c| c.split_once(": ").map_or("", |x| x.1))
            .collect();
        let _ = writeln!(
            t,
            "  {:<5} {} — {}",
            sensor.name(),
            choices.join(", "),
            if distinct.len() == 1 {
                "the same structure on every unit".to_owned()
            } else {
                format!("{} different structures", distinct.len())
            }
        );
    }
    if let Some(j) = joint {
        for c in &j.per_sensor {
            let _ = writeln!(
                t,
                "  {:<5} joint fit of {} → {} (index {}, Σ WIC {:.4e})",
                c.sensor.name(),
                joint_units.join(", "),
                c.model,
                c.index,
                c.total_wic
            );
        }
    }
    t
}
