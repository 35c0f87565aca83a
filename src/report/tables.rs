//! One unit's report tables in the shapes of the paper: calibration (Table 7), ACF
//! Gauss–Markov parameters (Table 2), Allan noise terms (Table 3, with the densities per √Hz),
//! the contamination test per axis, the candidate models ranked by WIC (Table 4 with the
//! criterion values) and the selected model's parameters with intervals (Table 5).

use crate::display::{Quantity, display_unit, physical_display, to_display};
use crate::imu_log::Sensor;
use crate::report::model::{Cell, Column, Table};
use crate::stages::calibrate::{CalibrationResult, rows as calibration_rows};
use crate::stages::characterise::{ChannelResult, WvUsed};
use crate::stages::select::ModelSelection;
use crate::stochastic::acf::GmFit;
use crate::stochastic::allan::NoiseTerm;

/// `Gyroscopes` / `Accelerometers`.
pub(crate) fn sensor_title(s: Sensor) -> &'static str {
    match s {
        Sensor::Gyro => "Gyroscopes",
        Sensor::Accel => "Accelerometers",
    }
}

/// The sensors (gyro first) that have at least one channel in `results`.
pub(crate) fn sensors_in(results: &[ChannelResult]) -> Vec<Sensor> {
    [Sensor::Gyro, Sensor::Accel]
        .into_iter()
        .filter(|s| results.iter().any(|r| r.channel.sensor == *s))
        .collect()
}

/// The density units of white noise and random walk, per √Hz (the SI values of N and K).
fn density_units(s: Sensor) -> (&'static str, &'static str) {
    match s {
        Sensor::Gyro => ("rad/s/√Hz", "rad/s^2/√Hz"),
        Sensor::Accel => ("m/s^2/√Hz", "m/s^3/√Hz"),
    }
}

/// Table 7: biases, their standard errors and scale factors, one table per sensor type.
pub(crate) fn calibration(unit: &str, r: &CalibrationResult) -> Vec<Table> {
    let rows = calibration_rows(r);
    let mut out = Vec::new();
    for (sensor, si, shown) in [
        (Sensor::Accel, "m/s^2", "mg"),
        (Sensor::Gyro, "deg/s", "deg/h"),
    ] {
        let mine: Vec<_> = rows
            .iter()
            .filter(|row| row.sensor.starts_with(sensor.name()))
            .collect();
        if mine.is_empty() {
            continue;
        }
        let name = match sensor {
            Sensor::Accel => "bias",
            Sensor::Gyro => "drift",
        };
        let mut t = Table::new(
            format!("{unit}-calibration-{}", sensor.name()),
            format!(
                "Unit {unit}: {} calibration — {name} and scale factor per axis (cf. the paper's Table 7).",
                sensor_title(sensor).trim_end_matches('s').to_lowercase()
            ),
            vec![
                Column::text("axis"),
                Column::num(name, si),
                Column::num(name, shown),
                Column::num("SE", shown),
                Column::num("scale factor", "ppm"),
                Column::num("SE", "ppm"),
            ],
        );
        for row in mine {
            let si_value = if sensor == Sensor::Gyro {
                row.bias_si.to_degrees()
            } else {
                row.bias_si
            };
            let axis = match row.sensor.strip_prefix(sensor.name()) {
                Some(rest) if !rest.is_empty() => format!("{}{rest}", row.axis),
                _ => row.axis.to_owned(),
            };
            t.push(vec![
                Cell::text(axis),
                Cell::num(si_value),
                Cell::num(row.bias),
                Cell::num(row.bias_se),
                Cell::num(row.scale_ppm),
                Cell::num(row.scale_se_ppm),
            ]);
        }
        out.push(t);
    }
    out
}

/// Table 2: the first-order Gauss–Markov process fitted to the ACF, per axis.
pub(crate) fn gauss_markov(unit: &str, sensor: Sensor, results: &[ChannelResult]) -> Option<Table> {
    let rate = display_unit(sensor, Quantity::Rate);
    let mut t = Table::new(
        format!("{unit}-acf-gm-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — first-order Gauss–Markov parameters from the autocorrelation (cf. the paper's Table 2).",
            sensor_title(sensor)
        ),
        vec![
            Column::text("axis"),
            Column::text("status"),
            Column::num("β", "1/s"),
            Column::num("SE β", "1/s"),
            Column::num("τc", "s"),
            Column::num("σGM", rate),
            Column::num("σ²GM", &format!("({})^2", sensor.si_unit())),
            Column::num("fitted lags to", "s"),
        ],
    );
    for r in results.iter().filter(|r| r.channel.sensor == sensor) {
        let Some(a) = &r.acf else { continue };
        let axis = Cell::text(r.channel.axis.name());
        t.push(match &a.fit {
            GmFit::Fitted(e) => vec![
                axis,
                Cell::text("fitted"),
                Cell::num(e.beta),
                Cell::num(e.beta_se),
                Cell::num(e.correlation_time_s),
                Cell::num(to_display(sensor, Quantity::Rate, e.sigma_gm).0),
                Cell::num(e.sigma2_gm),
                Cell::num(e.last_lag_s),
            ],
            GmFit::NoCorrelation { .. } => {
                let mut row = vec![axis, Cell::text("no correlation")];
                row.extend((0..6).map(|_| Cell::opt(None)));
                row
            }
        });
    }
    (!t.rows.is_empty()).then_some(t)
}

/// Table 3: the Allan-variance noise terms (slope reading; B at the minimum) in the paper's
/// units, with the white-noise density and random walk per √Hz.
pub(crate) fn allan_terms(unit: &str, sensor: Sensor, results: &[ChannelResult]) -> Option<Table> {
    let u = |term| display_unit(sensor, Quantity::of_noise_term(term));
    let (nd, rw) = density_units(sensor);
    let mut t = Table::new(
        format!("{unit}-allan-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — Allan-variance noise terms (cf. the paper's Table 3) and the same white noise and random walk as densities.",
            sensor_title(sensor)
        ),
        vec![
            Column::text("axis"),
            Column::num("white noise N", u(NoiseTerm::WN)),
            Column::num("bias instability B", u(NoiseTerm::BI)),
            Column::num("B at τ", "s"),
            Column::num("random walk K", u(NoiseTerm::RW)),
            Column::num("noise density", nd),
            Column::num("random walk", rw),
        ],
    );
    for r in results.iter().filter(|r| r.channel.sensor == sensor) {
        let Some(a) = &r.allan else { continue };
        let rd = &a.reading;
        let disp = |term, v: Option<f64>| {
            v.map(|v| to_display(sensor, Quantity::of_noise_term(term), v).0)
        };
        let wn = rd.white_noise.map(|s| s.value);
        let k = rd.random_walk.map(|s| s.value);
        t.push(vec![
            Cell::text(r.channel.axis.name()),
            Cell::opt(disp(NoiseTerm::WN, wn)),
            Cell::opt(disp(NoiseTerm::BI, rd.bias_instability.map(|b| b.value))),
            Cell::opt(rd.bias_instability.map(|b| b.tau_s)),
            Cell::opt(disp(NoiseTerm::RW, k)),
            Cell::opt(wn),
            Cell::opt(k),
        ]);
    }
    (!t.rows.is_empty()).then_some(t)
}

/// The contamination test per axis: classical vs robust wavelet variance and the verdict.
pub(crate) fn contamination(unit: &str, results: &[ChannelResult]) -> Option<Table> {
    let mut t = Table::new(
        format!("{unit}-contamination"),
        format!(
            "Unit {unit}: contamination test — classical vs robust wavelet variance per axis (levels where the robust interval lies below the classical one), isolated spikes (samples whose residual against their neighbours exceeds the Bonferroni bound: their count and the largest, with its sample index from 0 and its time) and the WV the GMWM uses."
        ),
        vec![
            Column::text("channel"),
            Column::text("verdict"),
            Column::text("contaminated levels"),
            Column::num("smallest robust/classical", "-"),
            Column::text("levels tested"),
            Column::text("spikes (largest residual)"),
            Column::text("WV used"),
        ],
    );
    for r in results {
        let Some(w) = &r.wavelet else { continue };
        let c = &w.contamination;
        let min_ratio = c
            .rows
            .iter()
            .filter(|row| row.tested)
            .map(|row| row.ratio)
            .fold(f64::NAN, f64::min);
        let levels: Vec<String> = c.contaminated_levels.iter().map(u32::to_string).collect();
        t.push(vec![
            Cell::text(r.channel.to_string()),
            Cell::text(if c.contaminated {
                "contaminated"
            } else {
                "clean"
            }),
            Cell::text(if levels.is_empty() {
                "—".to_owned()
            } else {
                levels.join(" ")
            }),
            Cell::num(min_ratio),
            Cell::int(c.rows.iter().filter(|row| row.tested).count()),
            Cell::text(match &c.spikes {
                Some(scan) => match scan.largest.first() {
                    Some(top) if scan.found() => format!("{}: {top}", scan.exceedances),
                    Some(top) => format!("none ({:+.1}σ < {:.2}σ)", top.z, scan.threshold),
                    None => "—".to_owned(),
                },
                None => "—".to_owned(),
            }),
            Cell::text(match w.used {
                WvUsed::Classical => "classical",
                WvUsed::Robust => "robust",
            }),
        ]);
    }
    (!t.rows.is_empty()).then_some(t)
}

/// The candidate models of each axis, best (smallest WIC) first.
pub(crate) fn rankings(unit: &str, s: &ModelSelection) -> Vec<Table> {
    let mut out = Vec::new();
    for r in &s.rankings {
        let Some(channel) = r.channel else { continue };
        let sensor_index = s.sensor_choice(channel.sensor).map(|c| c.index);
        let mut t = Table::new(
            format!("{unit}-ranking-{channel}"),
            format!(
                "Unit {unit}, {channel}: candidate models of the set `{}` ranked by the WIC (best first); * marks the axis's choice, † the structure chosen for the sensor type.",
                r.set
            ),
            vec![
                Column::text("rank"),
                Column::text("index"),
                Column::text("model"),
                Column::text("parameters"),
                Column::num("objective", "-"),
                Column::num("optimism", "-"),
                Column::num("WIC", "-"),
                Column::num("GoF p-value", "-"),
            ],
        );
        for row in r.by_rank() {
            let mark = match (row.index == r.selected, Some(row.index) == sensor_index) {
                (true, true) => " *†",
                (true, false) => " *",
                (false, true) => " †",
                (false, false) => "",
            };
            t.push(vec![
                Cell::int(row.rank),
                Cell::int(row.index),
                Cell::text(format!("{}{mark}", row.model)),
                Cell::int(row.parameters),
                Cell::num(row.objective),
                Cell::num(row.optimism),
                Cell::num(row.wic),
                Cell::opt(row.p_value),
            ]);
        }
        out.push(t);
    }
    out
}

/// Table 5: every parameter of the structure chosen for each sensor type, per axis, in
/// display units with standard errors and 95 % intervals.
pub(crate) fn selected_parameters(unit: &str, s: &ModelSelection) -> Vec<Table> {
    let mut out = Vec::new();
    for choice in &s.per_sensor {
        let sensor = choice.sensor;
        let mut t = Table::new(
            format!("{unit}-selected-{}", sensor.name()),
            format!(
                "Unit {unit}: {} — GMWM estimates of the selected model {} (index {}) per axis, with standard errors and 95 % intervals (cf. the paper's Table 5).",
                sensor_title(sensor),
                choice.model,
                choice.index
            ),
            vec![
                Column::text("axis"),
                Column::text("component"),
                Column::text("parameter"),
                Column::text("unit"),
                Column::text("value"),
                Column::text("SE"),
                Column::text("95 % CI low"),
                Column::text("95 % CI high"),
            ],
        );
        for &channel in &choice.axes {
            let Some(fit) = s.sensor_fit(channel) else {
                continue;
            };
            for p in fit.physical(s.dt_s) {
                let d = |x: f64| physical_display(sensor, p.param.si_unit, x);
                let (value, unit_text) = d(p.param.value_si);
                // Display units are linear in SI (no offsets), so SE and bounds scale alike.
                t.push(vec![
                    Cell::text(channel.axis.name()),
                    Cell::text(format!("{}:{}", p.component + 1, p.kind.code())),
                    Cell::text(format!("{} {}", p.param.name, p.param.symbol)),
                    Cell::text(unit_text),
                    Cell::num(value),
                    Cell::num(d(p.se).0),
                    Cell::num(d(p.ci_low).0),
                    Cell::num(d(p.ci_high).0),
                ]);
            }
        }
        if !t.rows.is_empty() {
            out.push(t);
        }
    }
    out
}
