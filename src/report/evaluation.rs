//! Models at given parameters as tables: their objective beside the GMWM fit's, and the
//! empirical, given-implied and fitted-implied wavelet variance per scale.

use std::fmt::Write as _;

use crate::io::artefact::{CsvTable, num};
use crate::stages::evaluate::GivenEvaluation;
use crate::stochastic::selection::AxisInput;

/// The artefact tables: (file name, table).
pub fn tables(
    evaluations: &[GivenEvaluation],
    axes: &[AxisInput],
    dt_s: f64,
) -> Vec<(&'static str, CsvTable)> {
    let mut summary = CsvTable::new(&[
        "name",
        "channel",
        "model",
        "objective_given",
        "objective_fitted",
        "objective_ratio",
    ]);
    let mut wv = CsvTable::new(&[
        "name",
        "channel",
        "scale_samples",
        "scale_s",
        "empirical",
        "implied_given",
        "implied_fitted",
        "unit",
    ]);
    for e in evaluations {
        let ch = e.channel.to_string();
        summary.push(vec![
            e.name.clone(),
            ch.clone(),
            e.model.to_string(),
            num(e.given.objective),
            num(e.fitted.objective),
            num(e.given.objective / e.fitted.objective),
        ]);
        let Some(axis) = axes.iter().find(|a| a.channel == e.channel) else {
            continue;
        };
        let unit = format!("({})^2", e.channel.sensor.si_unit());
        for (k, tau) in e.given.implied.scales.iter().enumerate() {
            let empirical = axis
                .wv
                .scales
                .iter()
                .position(|s| s == tau)
                .map_or(f64::NAN, |j| axis.wv.variance[j]);
            wv.push(vec![
                e.name.clone(),
                ch.clone(),
                num(*tau),
                num(tau * dt_s),
                num(empirical),
                num(e.given.implied.total[k]),
                num(e.fitted.implied.total[k]),
                unit.clone(),
            ]);
        }
    }
    vec![("evaluation.csv", summary), ("evaluation_wv.csv", wv)]
}

/// The text summary: one line per model and axis.
pub fn text(evaluations: &[GivenEvaluation]) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "    models at given parameters (GMWM objective [-]):");
    for e in evaluations {
        let _ = writeln!(
            t,
            "      {:<12} {:<8} {:<12} given {:.4e}, fitted {:.4e} ({:.3}×)",
            e.name,
            e.channel.to_string(),
            e.model.to_string(),
            e.given.objective,
            e.fitted.objective,
            e.given.objective / e.fitted.objective
        );
    }
    t
}
