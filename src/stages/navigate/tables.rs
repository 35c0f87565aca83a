//! Navigation results as tables and text: a variant's solution (`solution.csv`), its
//! per-outage errors (`outages.csv`), and the comparison of the variants on a drive in the
//! shape of the paper's Table 6 (`navigation.csv`: per outage the maximum horizontal error of
//! every variant, then RMS, mean and maximum over the outages and the drift in % of the
//! distance travelled).

use std::fmt::Write as _;

use super::{Constraints, DriveSummary, Tuning, VariantRun, VariantSummary};
use crate::io::artefact::{CsvTable, num, opt};
use crate::nav::error_model::StateKind;
use crate::nav::outage::{OutageReport, Stats};
use crate::nav::tuning::verdict;

/// Picks one statistic over the outages.
type StatPick = fn(&Stats) -> f64;

/// The statistics of the per-outage maxima the comparison reports, with their names.
pub(crate) const SUMMARY_STATS: [(&str, StatPick); 3] =
    [("rms", |s| s.rms), ("mean", |s| s.mean), ("max", |s| s.max)];

/// The SI unit of a sensor state's value.
fn state_unit(kind: StateKind, sensor_unit: &str) -> String {
    match kind {
        StateKind::RampSlope => format!("{sensor_unit}/s"),
        StateKind::ScaleFactor { .. } => "-".to_owned(),
        _ => sensor_unit.to_owned(),
    }
}

/// The solution of one variant: time, position, velocity, attitude, their σ, the per-channel
/// bias estimates and every sensor-state estimate, units in the headers.
pub(super) fn solution_table(v: &VariantRun) -> CsvTable {
    let mut header: Vec<String> = [
        "time_s",
        "lat_deg",
        "lon_deg",
        "height_m",
        "vn_m_s",
        "ve_m_s",
        "vd_m_s",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "sd_n_m",
        "sd_e_m",
        "sd_d_m",
        "sd_vn_m_s",
        "sd_ve_m_s",
        "sd_vd_m_s",
        "sd_att_n_deg",
        "sd_att_e_deg",
        "sd_att_d_deg",
        "gnss_updated",
        "in_outage",
    ]
    .map(str::to_owned)
    .to_vec();
    for s in v.model.model.states() {
        let unit = state_unit(s.kind, s.channel_id().sensor.si_unit());
        header.push(format!("{} [{unit}]", s.label()));
    }
    let mut t = CsvTable::with_columns(header);
    for e in &v.solution.epochs {
        let [roll, pitch, yaw] = e.euler_rad().map(f64::to_degrees);
        let sd = e.pos_sd_ned_m();
        let att_sd = e.att_sd_rad();
        let mut row = vec![
            num(e.time_s),
            num(e.state.pos.lat_rad.to_degrees()),
            num(e.state.pos.lon_rad.to_degrees()),
            num(e.state.pos.height_m),
            num(e.state.vel_ned_m_s.x),
            num(e.state.vel_ned_m_s.y),
            num(e.state.vel_ned_m_s.z),
            num(roll),
            num(pitch),
            num(yaw),
            num(sd[0]),
            num(sd[1]),
            num(sd[2]),
            num(e.vel_sd_ned_m_s[0]),
            num(e.vel_sd_ned_m_s[1]),
            num(e.vel_sd_ned_m_s[2]),
            num(att_sd[0].to_degrees()),
            num(att_sd[1].to_degrees()),
            num(att_sd[2].to_degrees()),
            e.gnss_updated.to_string(),
            e.in_outage.to_string(),
        ];
        let n = v.model.model.n_sensor_states();
        match &e.sensor_states {
            Some(x) => row.extend(x.iter().map(|x| num(*x))),
            None => row.extend(std::iter::repeat_n(String::new(), n)),
        }
        t.push(row);
    }
    t
}

/// Per outage: window, maximum horizontal error, horizontal error at the end, maximum
/// |height| and 3D error, maximum attitude errors and the distance travelled.
pub(super) fn outages_table(r: &OutageReport) -> CsvTable {
    let mut t = CsvTable::new(&[
        "outage",
        "start_s",
        "end_s",
        "length_s",
        "samples",
        "max_horizontal_m",
        "end_horizontal_m",
        "max_abs_height_m",
        "max_3d_m",
        "max_abs_roll_deg",
        "max_abs_pitch_deg",
        "max_abs_heading_deg",
        "distance_m",
        "max_horizontal_percent_of_distance",
    ]);
    for o in &r.outages {
        let att = o.max_abs_att_rad.map(|a| a.map(f64::to_degrees));
        t.push(vec![
            o.index.to_string(),
            num(o.window.start_s),
            num(o.window.end_s),
            num(o.window.length_s()),
            o.samples.to_string(),
            num(o.max_horizontal_m),
            num(o.end_horizontal_m),
            num(o.max_abs_height_m),
            num(o.max_3d_m),
            opt(att.map(|a| a[0])),
            opt(att.map(|a| a[1])),
            opt(att.map(|a| a[2])),
            num(o.distance_m),
            num(if o.distance_m > 0.0 {
                100.0 * o.max_horizontal_m / o.distance_m
            } else {
                f64::NAN
            }),
        ]);
    }
    t
}

/// The consistency tuning of a variant: per noise scale and tuning set the RMS of the
/// per-outage maxima [m], the share of outage epochs inside 3σ horizontally, the mean NEES
/// per outage with its band, the verdict of the factor and whether it was chosen.
pub(super) fn tuning_table(t: &Tuning) -> CsvTable {
    let mut table = CsvTable::new(&[
        "noise_scale",
        "set",
        "rms_max_horizontal_m",
        "share_horizontal_within_3sigma",
        "mean_nees_per_outage",
        "mean_nees_band_low",
        "mean_nees_band_high",
        "verdict",
        "chosen",
    ]);
    for (i, p) in t.points.iter().enumerate() {
        let v = verdict(p, t.share);
        for (set, (rms, c)) in t.sets.iter().zip(&p.schemes) {
            table.push(vec![
                num(p.noise_scale),
                set.clone(),
                num(*rms),
                num(c.share_horizontal_within_3sigma),
                num(c.mean_group_nees),
                num(c.mean_nees_band[0]),
                num(c.mean_nees_band[1]),
                format!("{v:?}").to_lowercase(),
                (t.chosen == Some(i)).to_string(),
            ]);
        }
    }
    table
}

/// The drift curve: horizontal error [m] against time since the outage start [s], over the
/// outages still running at that time (their count, mean, RMS, median and maximum).
pub(super) fn drift_table(r: &OutageReport) -> CsvTable {
    let c = &r.curve;
    let mut t = CsvTable::new(&[
        "time_since_outage_start_s",
        "outages",
        "mean_horizontal_m",
        "rms_horizontal_m",
        "median_horizontal_m",
        "max_horizontal_m",
    ]);
    for k in 0..c.time_s.len() {
        t.push(vec![
            num(c.time_s[k]),
            c.count[k].to_string(),
            num(c.mean_m[k]),
            num(c.rms_m[k]),
            num(c.median_m[k]),
            num(c.max_m[k]),
        ]);
    }
    t
}

/// The variants side by side (the paper's Table 6): one row per outage with its start [s
/// after the first filter epoch], length and distance, and each variant's maximum horizontal
/// error [m]; then rows `rms`, `mean`, `max` of those maxima and `percent_of_distance`
/// (Σ max / Σ distance × 100).
pub(crate) fn comparison_table(run: &DriveSummary) -> CsvTable {
    let mut header: Vec<String> = ["outage", "start_s", "length_s", "distance_m"]
        .map(str::to_owned)
        .to_vec();
    for v in &run.variants {
        header.push(format!("{}_max_horizontal_m", v.name));
    }
    let mut t = CsvTable::with_columns(header);
    let t0 = run.start.time_s;
    for (i, w) in run.windows.iter().enumerate() {
        let (distance, maxima) = outage_maxima(run, i);
        let mut row = vec![
            (i + 1).to_string(),
            num(w.start_s - t0),
            num(w.length_s()),
            num(distance),
        ];
        row.extend(maxima.into_iter().map(opt));
        t.push(row);
    }
    for (name, get) in SUMMARY_STATS {
        let mut row = vec![name.to_owned(), String::new(), String::new(), String::new()];
        row.extend(
            run.variants
                .iter()
                .map(|v| num(get(&v.summary.max_horizontal))),
        );
        t.push(row);
    }
    let mut row = vec![
        "percent_of_distance".to_owned(),
        String::new(),
        String::new(),
        run.variants
            .first()
            .map_or(String::new(), |v| num(v.summary.total_distance_m)),
    ];
    row.extend(
        run.variants
            .iter()
            .map(|v| num(v.summary.relative_horizontal_percent)),
    );
    t.push(row);
    t
}

/// Outage `i`'s distance travelled [m] and each variant's maximum horizontal error [m]
/// (`None` where the outage could not be evaluated).
fn outage_maxima(run: &DriveSummary, i: usize) -> (f64, Vec<Option<f64>>) {
    let metric = |v: &VariantSummary| v.outages.iter().find(|o| o.index == i).copied();
    let distance = run
        .variants
        .iter()
        .find_map(metric)
        .map_or(f64::NAN, |o| o.distance_m);
    let maxima = run
        .variants
        .iter()
        .map(|v| metric(v).map(|o| o.max_horizontal_m))
        .collect();
    (distance, maxima)
}

/// The text block of one drive: start, variants (states, origin, notes, run time) and the
/// per-outage comparison.
pub(super) fn text(run: &DriveSummary) -> String {
    let mut t = String::new();
    let s = &run.start;
    let _ = writeln!(t, "\nnavigation: {} ({})", run.label(), run.source);
    let _ = writeln!(
        t,
        "  start at t = {:.3} s, {} (rest {:.1} s): roll {:.3} deg, pitch {:.3} deg, heading {:.3} deg",
        s.time_s, s.method, s.rest_s, s.rpy_deg[0], s.rpy_deg[1], s.rpy_deg[2]
    );
    if let Some(b) = s.gyro_bias_rad_s {
        let _ = writeln!(
            t,
            "  gyro bias from the rest mean, removed before filtering: [{:.4}, {:.4}, {:.4}] deg/s",
            b[0].to_degrees(),
            b[1].to_degrees(),
            b[2].to_degrees()
        );
    }
    for v in &run.variants {
        let scale = if v.noise_scale == 1.0 {
            String::new()
        } else {
            format!("; sensor noise × {}", v.noise_scale)
        };
        let _ = writeln!(
            t,
            "  filter `{}`: {} states, {}{scale}; filter run {:.3} s",
            v.name, v.states, v.origin, v.filter_s
        );
        for n in &v.notes {
            let _ = writeln!(t, "    note: {n}");
        }
        if v.constraints != Constraints::default() {
            let u = v.constraint_updates;
            let _ = writeln!(
                t,
                "    constraints: {} ({} NHC, {} ZUPT, {} ZARU updates){}",
                v.constraints.label(),
                u.nhc,
                u.zupt,
                u.zaru,
                v.unconstrained
                    .as_ref()
                    .map(|n| format!("; without them: `{n}`"))
                    .unwrap_or_default()
            );
        }
        if let Some(c) = &v.consistency_outages {
            let _ = writeln!(
                t,
                "    consistency in outages: {:.1} % of epochs inside 3σ on all axes, {:.1} % horizontally; NEES inside its 95 % band on {:.1} %; mean NEES {:.2} (per outage: {:.2}, band [{:.2}, {:.2}] for {} outages)",
                100.0 * c.share_all_within_3sigma,
                100.0 * c.share_horizontal_within_3sigma,
                100.0 * c.share_nees_in_band,
                c.mean_nees,
                c.mean_group_nees,
                c.mean_nees_band[0],
                c.mean_nees_band[1],
                c.groups
            );
        }
    }
    if run.windows.is_empty() {
        let _ = writeln!(t, "  no outage");
        return t;
    }
    let _ = write!(t, "  outage  start [s]  length [s]  distance [m]");
    for v in &run.variants {
        let _ = write!(t, "  {:>14}", format!("{} [m]", v.name));
    }
    let _ = writeln!(t, "   (max horizontal error)");
    for (i, w) in run.windows.iter().enumerate() {
        let (d, maxima) = outage_maxima(run, i);
        let _ = write!(
            t,
            "  {:>6}  {:>9.1}  {:>10.1}  {:>12.1}",
            i + 1,
            w.start_s - s.time_s,
            w.length_s(),
            d
        );
        for m in maxima {
            match m {
                Some(x) => {
                    let _ = write!(t, "  {x:>14.2}");
                }
                None => {
                    let _ = write!(t, "  {:>14}", "—");
                }
            }
        }
        let _ = writeln!(t);
    }
    for (name, get) in SUMMARY_STATS {
        let _ = write!(t, "  {:>43}", format!("{name} [m]"));
        for v in &run.variants {
            let _ = write!(t, "  {:>14.2}", get(&v.summary.max_horizontal));
        }
        let _ = writeln!(t);
    }
    let _ = write!(t, "  {:>43}", "% of distance");
    for v in &run.variants {
        let _ = write!(t, "  {:>14.3}", v.summary.relative_horizontal_percent);
    }
    let _ = writeln!(t);
    t
}
