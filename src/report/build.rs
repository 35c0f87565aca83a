//! Assemble the report model from a run's results: one section per unit (calibration,
//! characterisation, contamination, model selection), the comparison across units when there
//! are several, then any sections other stages add; tables and figures numbered in order.

use std::collections::BTreeMap;

use crate::config::Pipeline;
use crate::report::model::{Block, Provenance, REPORT_SCHEMA, Report, RunInfo, Section};
use crate::report::plots::PlotError;
use crate::report::provenance::ProvenanceError;
use crate::report::{comparison, figures, tables};
use crate::stages::calibrate::CalibrationResult;
use crate::stages::characterise::ChannelResult;
use crate::stages::select::{ModelSelection, choice_text};

/// Why the report could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Provenance(#[from] ProvenanceError),
}

/// One unit's results, as the report reads them.
#[derive(Clone, Copy, Debug)]
pub struct UnitReport<'a> {
    pub id: &'a str,
    pub label: Option<&'a str>,
    pub calibration: Option<&'a CalibrationResult>,
    pub characterisation: Option<&'a [ChannelResult]>,
    pub selection: Option<&'a ModelSelection>,
}

/// The section of one unit.
fn unit_section(u: &UnitReport) -> Result<Section, PlotError> {
    let id = u.id;
    let mut blocks = Vec::new();
    let heading = |text: &str| Block::Heading { text: text.into() };
    if let Some(c) = u.calibration {
        blocks.push(heading("Calibration"));
        blocks.extend(tables::calibration(id, c).into_iter().map(Block::Table));
    }
    if let Some(results) = u.characterisation {
        blocks.push(heading("Stochastic characterisation of the static log"));
        let sensors = tables::sensors_in(results);
        for &s in &sensors {
            blocks.extend(tables::gauss_markov(id, s, results).map(Block::Table));
            blocks.extend(figures::acf(id, s, results)?.map(Block::Figure));
        }
        for &s in &sensors {
            blocks.extend(tables::allan_terms(id, s, results).map(Block::Table));
            blocks.extend(figures::allan(id, s, results)?.map(Block::Figure));
        }
        blocks.extend(tables::contamination(id, results).map(Block::Table));
        for &s in &sensors {
            blocks.extend(figures::classical_vs_robust(id, s, results)?.map(Block::Figure));
        }
        if let Some(sel) = u.selection {
            blocks.push(heading("Model selection (GMWM + WIC)"));
            for choice in &sel.per_sensor {
                blocks.push(Block::Note {
                    text: format!(
                        "{}: selected {}.",
                        tables::sensor_title(choice.sensor),
                        choice_text(choice)
                    ),
                });
            }
            blocks.extend(tables::rankings(id, sel).into_iter().map(Block::Table));
            for &s in &sensors {
                blocks.extend(figures::wic(id, s, sel)?.map(Block::Figure));
            }
            blocks.extend(
                tables::selected_parameters(id, sel)
                    .into_iter()
                    .map(Block::Table),
            );
            for r in results {
                blocks.extend(figures::implied(id, r.channel, r, sel)?.map(Block::Figure));
            }
        }
    }
    Ok(Section {
        id: format!("unit-{id}"),
        title: match u.label {
            Some(l) => format!("Unit {id} — {l}"),
            None => format!("Unit {id}"),
        },
        blocks,
    })
}

/// The report of a run of `p`: `units` in pipeline order, `more` sections (e.g. navigation)
/// after the comparison; `date_utc` is the run date, `stage_versions` name → algorithm
/// version, `provenance` the run's (see [`provenance`](crate::report::provenance::provenance)).
pub fn build(
    p: &Pipeline,
    units: &[UnitReport],
    more: Vec<Section>,
    date_utc: String,
    stage_versions: BTreeMap<String, u32>,
    provenance: Provenance,
) -> Result<Report, BuildError> {
    let mut sections = Vec::with_capacity(units.len() + 1 + more.len());
    for u in units {
        sections.push(unit_section(u)?);
    }
    if units.len() > 1 {
        sections.push(comparison::section(units)?);
    }
    sections.extend(more);
    let mut report = Report {
        schema: REPORT_SCHEMA,
        title: p
            .report
            .as_ref()
            .and_then(|r| r.title.clone())
            .unwrap_or_else(|| p.title.clone()),
        run: RunInfo {
            pipeline: p.name.clone(),
            date_utc,
            tool_version: env!("CARGO_PKG_VERSION").to_owned(),
            stage_versions,
            units: units.iter().map(|u| u.id.to_owned()).collect(),
        },
        provenance,
        sections,
    };
    report.number();
    Ok(report)
}
