//! The comparison across units of one pipeline: which model each unit selected, every
//! parameter side by side with its spread, and the overlaid Allan deviations and wavelet
//! variances per channel.

use crate::display::{Quantity, physical_display, to_display};
use crate::imu_log::{ChannelId, Sensor};
use crate::report::build::UnitReport;
use crate::report::figures::{figure, tau_axes};
use crate::report::model::{Block, Cell, Column, Section, Table};
use crate::report::plots::{PlotError, Series, Stroke};
use crate::stages::characterise::{ChannelResult, WvUsed};
use crate::stochastic::allan::NoiseTerm;

/// (max − min) / |mean| [%] of the finite values; NaN with fewer than two.
pub(crate) fn spread_percent(values: &[f64]) -> f64 {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return f64::NAN;
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    100.0 * (hi - lo) / mean.abs()
}

/// The channels characterised by any unit, in channel order.
fn channels(units: &[UnitReport]) -> Vec<ChannelId> {
    let mut out: Vec<ChannelId> = units
        .iter()
        .flat_map(|u| u.characterisation.unwrap_or(&[]))
        .map(|r| r.channel)
        .collect();
    out.sort();
    out.dedup();
    out
}

fn result<'a>(u: &UnitReport<'a>, ch: ChannelId) -> Option<&'a ChannelResult> {
    u.characterisation?.iter().find(|r| r.channel == ch)
}

/// A table with the `lead` columns, one column per unit, and the spread.
fn per_unit_table(units: &[UnitReport], slug: &str, caption: String, lead: &[&str]) -> Table {
    let mut columns: Vec<Column> = lead.iter().map(|c| Column::text(c)).collect();
    columns.extend(units.iter().map(|u| Column::text(u.id)));
    columns.push(Column::num("spread (max−min)/mean", "%"));
    Table::new(slug.to_owned(), caption, columns)
}

/// Push a row: the lead cells, one value per unit, and their spread.
fn push_values(t: &mut Table, lead: Vec<Cell>, values: &[Option<f64>]) {
    let mut row = lead;
    row.extend(values.iter().map(|v| Cell::opt(*v)));
    let finite: Vec<f64> = values.iter().flatten().copied().collect();
    row.push(Cell::num(spread_percent(&finite)));
    t.push(row);
}

/// The section comparing `units` (two or more).
pub(crate) fn section(units: &[UnitReport]) -> Result<Section, PlotError> {
    let mut blocks = Vec::new();
    let mut chosen = Table::new(
        "comparison-selected-models".into(),
        "Model structure selected per sensor type in each unit (index in the model set).".into(),
        vec![
            Column::text("unit"),
            Column::text("gyroscopes"),
            Column::text("accelerometers"),
        ],
    );
    for u in units {
        let Some(s) = u.selection else { continue };
        let pick = |sensor| {
            s.sensor_choice(sensor)
                .map_or("—".to_owned(), |c| format!("{} ({})", c.model, c.index))
        };
        chosen.push(vec![
            Cell::text(u.id),
            Cell::text(pick(Sensor::Gyro)),
            Cell::text(pick(Sensor::Accel)),
        ]);
    }
    if !chosen.rows.is_empty() {
        blocks.push(Block::Table(chosen));
    }
    let mut noise = per_unit_table(
        units,
        "comparison-noise-terms",
        "Allan noise terms and the ACF Gauss–Markov β per channel, one column per unit, with their spread.".into(),
        &["channel", "parameter", "unit"],
    );
    for ch in channels(units) {
        let s = ch.sensor;
        let term = |t: NoiseTerm| {
            let unit = to_display(s, Quantity::of_noise_term(t), 1.0).1;
            let values: Vec<Option<f64>> = units
                .iter()
                .map(|u| {
                    let rd = &result(u, ch)?.allan.as_ref()?.reading;
                    let v = match t {
                        NoiseTerm::WN => rd.white_noise.map(|x| x.value),
                        NoiseTerm::BI => rd.bias_instability.map(|x| x.value),
                        _ => rd.random_walk.map(|x| x.value),
                    }?;
                    Some(to_display(s, Quantity::of_noise_term(t), v).0)
                })
                .collect();
            (unit, values)
        };
        for (t, name) in [
            (NoiseTerm::WN, "white noise N"),
            (NoiseTerm::BI, "bias instability B"),
            (NoiseTerm::RW, "random walk K"),
        ] {
            let (unit, values) = term(t);
            push_values(
                &mut noise,
                vec![
                    Cell::text(ch.to_string()),
                    Cell::text(name),
                    Cell::text(unit),
                ],
                &values,
            );
        }
        let beta: Vec<Option<f64>> = units
            .iter()
            .map(|u| Some(result(u, ch)?.acf.as_ref()?.fit.estimate()?.beta))
            .collect();
        push_values(
            &mut noise,
            vec![
                Cell::text(ch.to_string()),
                Cell::text("ACF GM β"),
                Cell::text("1/s"),
            ],
            &beta,
        );
    }
    if !noise.rows.is_empty() {
        blocks.push(Block::Table(noise));
    }
    blocks.extend(gmwm_parameters(units).into_iter().map(Block::Table));
    for ch in channels(units) {
        blocks.extend(overlays(units, ch)?.into_iter().map(Block::Figure));
    }
    Ok(Section {
        id: "comparison".into(),
        title: "Comparison across units".into(),
        blocks,
    })
}

/// Per sensor type whose selected structure is the same in every unit: its parameters per
/// channel side by side.
fn gmwm_parameters(units: &[UnitReport]) -> Vec<Table> {
    let mut out = Vec::new();
    for sensor in [Sensor::Gyro, Sensor::Accel] {
        let choices: Vec<_> = units
            .iter()
            .map(|u| {
                u.selection
                    .and_then(|s| s.sensor_choice(sensor).map(|c| (s, c)))
            })
            .collect();
        let Some(Some((_, first))) = choices.first() else {
            continue;
        };
        if choices
            .iter()
            .any(|c| c.is_none_or(|(_, c)| c.model != first.model))
        {
            continue;
        }
        let mut t = per_unit_table(
            units,
            &format!("comparison-gmwm-{}", sensor.name()),
            format!(
                "{}: GMWM estimates of the common selected model {} per channel, one column per unit, with their spread.",
                crate::report::tables::sensor_title(sensor),
                first.model
            ),
            &["channel", "component", "parameter", "unit"],
        );
        for &ch in &first.axes {
            let per_unit: Vec<Vec<_>> = choices
                .iter()
                .map(|c| {
                    let (s, _) = c.expect("checked above");
                    s.sensor_fit(ch)
                        .map(|f| f.physical(s.dt_s))
                        .unwrap_or_default()
                })
                .collect();
            for (k, p) in per_unit[0].iter().enumerate() {
                let unit = physical_display(sensor, p.param.si_unit, 1.0).1;
                let values: Vec<Option<f64>> = per_unit
                    .iter()
                    .map(|ps| {
                        ps.get(k)
                            .map(|q| physical_display(sensor, q.param.si_unit, q.param.value_si).0)
                    })
                    .collect();
                push_values(
                    &mut t,
                    vec![
                        Cell::text(ch.to_string()),
                        Cell::text(format!("{}:{}", p.component + 1, p.kind.code())),
                        Cell::text(format!("{} {}", p.param.name, p.param.symbol)),
                        Cell::text(unit),
                    ],
                    &values,
                );
            }
        }
        if !t.rows.is_empty() {
            out.push(t);
        }
    }
    out
}

/// The Allan deviations and the wavelet variances (the ones the GMWM used) of every unit on
/// `ch`, overlaid.
fn overlays(
    units: &[UnitReport],
    ch: ChannelId,
) -> Result<Vec<crate::report::model::Figure>, PlotError> {
    let si = ch.sensor.si_unit();
    let mut ad = tau_axes(
        &format!("comparison adev {ch}"),
        format!("Allan deviation σ(τ) [{si}]"),
    );
    let mut wv = tau_axes(
        &format!("comparison wv {ch}"),
        format!("wavelet variance ν²(τ) [({si})²]"),
    );
    for (k, u) in units.iter().enumerate() {
        let Some(r) = result(u, ch) else { continue };
        if let Some(a) = &r.allan {
            let tau: Vec<f64> = a.av.points.iter().map(|p| p.tau_s).collect();
            let adev: Vec<f64> = a.av.points.iter().map(|p| p.adev).collect();
            ad.series
                .push(Series::new(u.id, &tau, &adev, k, Stroke::Solid));
        }
        if let Some(w) = &r.wavelet {
            let used = match w.used {
                WvUsed::Classical => &w.classical,
                WvUsed::Robust => &w.robust,
            };
            let scale: Vec<f64> = used.scales.iter().map(|s| s * r.dt_s).collect();
            wv.series
                .push(Series::new(u.id, &scale, &used.variance, k, Stroke::Solid));
        }
    }
    let mut out = Vec::new();
    if !ad.series.is_empty() {
        out.push(figure(
            format!("comparison-adev-{ch}"),
            format!("{ch}: Allan deviation of every unit, overlaid."),
            &ad,
        )?);
    }
    if !wv.series.is_empty() {
        out.push(figure(
            format!("comparison-wv-{ch}"),
            format!("{ch}: wavelet variance (the one the GMWM used) of every unit, overlaid."),
            &wv,
        )?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_by_hand() {
        // (3 − 1) / 2 = 100 %.
        assert!((spread_percent(&[1.0, 2.0, 3.0]) - 100.0).abs() < 1e-12);
        assert!((spread_percent(&[-1.0, -3.0]) - 100.0).abs() < 1e-12);
        assert!(spread_percent(&[1.0, f64::NAN]).is_nan());
    }
}
