//! The model selection as tables: the WIC ranking per axis, the selected structure's
//! parameters in the shape of the paper's Table 5 (SI and display units, standard errors,
//! 95 % intervals), and the empirical vs implied wavelet variance per component.

use std::fmt::Write as _;

use super::ModelSelection;
use crate::display::{physical_display, si_text};
use crate::io::artefact::{CsvTable, num, opt};
use crate::stochastic::selection::SensorSelection;

/// Every artefact table of a unit's selection: (file name, table).
pub(crate) fn tables(s: &ModelSelection) -> Vec<(&'static str, CsvTable)> {
    let mut ranking = CsvTable::new(&[
        "channel",
        "index",
        "model",
        "parameters",
        "objective",
        "optimism",
        "wic",
        "gof_statistic",
        "gof_dof",
        "p_value",
        "rank",
        "converged",
        "selected_for_axis",
        "selected_for_sensor",
    ]);
    let mut params = CsvTable::new(&[
        "channel",
        "model",
        "component",
        "kind",
        "parameter",
        "symbol",
        "value_si",
        "se_si",
        "ci_low_si",
        "ci_high_si",
        "si_unit",
        "value",
        "unit",
    ]);
    let mut implied = CsvTable::new(&[
        "channel",
        "scale_samples",
        "scale_s",
        "component",
        "wv",
        "unit",
    ]);
    for r in &s.rankings {
        let Some(channel) = r.channel else { continue };
        let ch = channel.to_string();
        let sensor_index = s.sensor_choice(channel.sensor).map(|c| c.index);
        for row in &r.rows {
            ranking.push(vec![
                ch.clone(),
                row.index.to_string(),
                row.model.to_string(),
                row.parameters.to_string(),
                num(row.objective),
                num(row.optimism),
                num(row.wic),
                num(row.gof_statistic),
                row.gof_dof.to_string(),
                opt(row.p_value),
                row.rank.to_string(),
                row.converged.to_string(),
                (row.index == r.selected).to_string(),
                (Some(row.index) == sensor_index).to_string(),
            ]);
        }
        let Some(fit) = s.sensor_fit(channel) else {
            continue;
        };
        let model = fit.model.to_string();
        for p in fit.physical(s.dt_s) {
            let (v, unit) = physical_display(channel.sensor, p.param.si_unit, p.param.value_si);
            params.push(vec![
                ch.clone(),
                model.clone(),
                (p.component + 1).to_string(),
                p.kind.code().to_owned(),
                p.param.name.to_owned(),
                p.param.symbol.to_owned(),
                num(p.param.value_si),
                num(p.se),
                num(p.ci_low),
                num(p.ci_high),
                si_text(channel.sensor, p.param.si_unit).to_owned(),
                num(v),
                unit.to_owned(),
            ]);
        }
        let unit = format!("({})^2", channel.sensor.si_unit());
        for (k, tau) in fit.implied.scales.iter().enumerate() {
            let mut push = |component: String, wv: f64| {
                implied.push(vec![
                    ch.clone(),
                    num(*tau),
                    num(tau * s.dt_s),
                    component,
                    num(wv),
                    unit.clone(),
                ]);
            };
            push("total".into(), fit.implied.total[k]);
            for (c, comp) in fit.implied.components.iter().enumerate() {
                push(
                    format!("{}:{}", c + 1, fit.processes[c].kind().code()),
                    comp[k],
                );
            }
        }
    }
    vec![
        ("ranking.csv", ranking),
        ("selected_model.csv", params),
        ("implied_wv.csv", implied),
    ]
}

/// The structure chosen for a sensor type: `3GM+WN+RW (index 22, Σ WIC over 3 axes …)`.
pub(crate) fn choice_text(c: &SensorSelection) -> String {
    format!(
        "{} (index {}, Σ WIC over {} axes {:.4e}{})",
        c.model,
        c.index,
        c.axes.len(),
        c.total_wic,
        if c.fallback {
            "; no model adequate on every axis, smallest WIC used"
        } else {
            ""
        }
    )
}

/// The text summary: the structure per sensor type and the best three models per axis.
pub(crate) fn text(s: &ModelSelection, set_name: &str) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "    model selection (GMWM + WIC over `{set_name}`):");
    for c in &s.per_sensor {
        let _ = writeln!(t, "      {:<5} → {}", c.sensor.name(), choice_text(c));
    }
    for r in &s.rankings {
        let Some(channel) = r.channel else { continue };
        let best: Vec<String> = r
            .by_rank()
            .iter()
            .take(3)
            .map(|row| format!("{} ({}) WIC {:.3e}", row.model, row.index, row.wic))
            .collect();
        let _ = writeln!(
            t,
            "      {:<8} best: {}",
            channel.to_string(),
            best.join(", ")
        );
    }
    t
}
