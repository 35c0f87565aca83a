//! `[unit.calibration]` → [`CalibrationSpec`]: orientations, windows and table rates of a
//! recorded run, or the known errors of a simulated one, all checked with their spans.

use std::collections::BTreeSet;

use nalgebra::Matrix3;
use toml::Spanned;

use crate::calibration::{FitMethod, Orientation};
use crate::config::pipeline::{
    CalibrationSource, CalibrationSpec, CalibrationWindow, ImuSource, StaticGyroWindow,
};
use crate::config::schema::{RawCalMethod, RawCalSimulate, RawCalibration, RawEarthRate, RawTriad};
use crate::config::units::{Dimension, parse_quantity_as};
use crate::config::validate::Validator;
use crate::imu_log::{Axis, Sensor};
use crate::nav::earth::STANDARD_GRAVITY_M_S2;
use crate::nav::earth::normal_gravity;
use crate::sim::calibration::{
    CalibrationRunSpec, TriadErrors, rate_table_windows, six_position_windows,
};
use crate::suggest::suggest;

/// Fewest samples of a calibration log.
const CALIBRATION_MIN_SAMPLES: usize = 2;

/// The orientation names accepted: `x up`, `x down`, … (`"+x"`-style is not accepted).
const ORIENTATIONS: [&str; 6] = ["x up", "x down", "y up", "y down", "z up", "z down"];

/// Validate a unit's calibration table.
pub(crate) fn calibration_spec(
    v: &mut Validator,
    raw: Spanned<RawCalibration>,
) -> Option<CalibrationSpec> {
    let span = raw.span();
    let c = raw.into_inner();
    let latitude_rad = c.latitude_deg.as_ref().and_then(|l| {
        if (-90.0..=90.0).contains(l.get_ref()) {
            Some(l.get_ref().to_radians())
        } else {
            v.report(l.span(), "`latitude_deg` must lie in [−90, 90]", None);
            None
        }
    });
    let height = c.height_m.as_ref().map_or(0.0, |h| *h.get_ref());
    let gravity_m_s2 = match (&c.gravity, latitude_rad) {
        (Some(g), lat) if g.get_ref() == "normal" => {
            match lat {
                Some(lat) => normal_gravity(lat, height),
                None => {
                    v.report(
                    g.span(),
                    "normal gravity needs the latitude",
                    Some("add `latitude_deg = …` (and `height_m`), or give gravity as a quantity".into()),
                );
                    STANDARD_GRAVITY_M_S2
                }
            }
        }
        (Some(g), _) => match parse_quantity_as(g.get_ref(), Dimension::ACCELERATION) {
            Ok(x) if x > 0.0 => x,
            Ok(_) => {
                v.report(g.span(), "gravity must be positive", None);
                STANDARD_GRAVITY_M_S2
            }
            Err(e) => {
                v.report(
                    g.span(),
                    e.to_string(),
                    Some("e.g. `\"9.80665 m/s^2\"` or `\"normal\"`".into()),
                );
                STANDARD_GRAVITY_M_S2
            }
        },
        (None, Some(lat)) => normal_gravity(lat, height),
        (None, None) => STANDARD_GRAVITY_M_S2,
    };
    let remove_earth_rate = match c.earth_rate {
        Some(RawEarthRate::Ignore) => false,
        Some(RawEarthRate::Remove) => {
            if latitude_rad.is_none() {
                v.report(
                    span.clone(),
                    "`earth_rate = \"remove\"` needs `latitude_deg`",
                    None,
                );
            }
            true
        }
        None => latitude_rad.is_some(),
    };
    let method = match c.method {
        Some(RawCalMethod::LeastSquares) => FitMethod::LeastSquares,
        _ => FitMethod::ClosedForm,
    };
    let (mut apply_static, mut apply_dynamic) = (true, true);
    if let Some(a) = &c.apply {
        apply_static = false;
        apply_dynamic = false;
        for item in a.get_ref() {
            match item.get_ref().as_str() {
                "static" => apply_static = true,
                "dynamic" => apply_dynamic = true,
                other => v.report(
                    item.span(),
                    format!("unknown log `{other}`"),
                    Some("`apply` lists `static` and/or `dynamic`".into()),
                ),
            }
        }
    }
    let source = match (c.log, c.simulate) {
        (Some(log), None) => {
            let mut windows = Vec::new();
            for p in c.positions.iter().flatten() {
                let p = p.get_ref();
                let w = recorded(v, &p.orientation, &p.window_s, &p.path, 0.0);
                windows.extend(w);
            }
            for r in c.rates.iter().flatten() {
                let r = r.get_ref();
                let rate = match parse_quantity_as(r.rate.get_ref(), Dimension::ANGULAR_RATE) {
                    Ok(x) if x != 0.0 => x,
                    Ok(_) => {
                        v.report(r.rate.span(), "a table rate must not be zero", None);
                        continue;
                    }
                    Err(e) => {
                        v.report(r.rate.span(), e.to_string(), None);
                        continue;
                    }
                };
                windows.extend(recorded(v, &r.orientation, &r.window_s, &r.path, rate));
            }
            let static_gyro = c.static_gyro.as_ref().and_then(|g| {
                let g = g.get_ref();
                recorded(v, &g.orientation, &g.window_s, &g.path, 0.0).map(|window| {
                    StaticGyroWindow {
                        window,
                        heading_rad: g.heading_deg.map(f64::to_radians),
                    }
                })
            });
            check_positions(v, &c.positions, method);
            if windows.is_empty() && static_gyro.is_none() {
                v.report(
                    span.clone(),
                    "a calibration log needs `positions` (accelerometer), `rates` (gyroscope) or `static_gyro`",
                    None,
                );
            }
            if log.get_ref().simulate.is_some() {
                v.report(
                    log.span(),
                    "simulated calibration runs go in `[unit.calibration.simulate]`",
                    None,
                );
                return None;
            }
            match v.imu_source(log, CALIBRATION_MIN_SAMPLES, true)? {
                ImuSource::File { spec, .. } => CalibrationSource::File {
                    spec,
                    windows,
                    static_gyro,
                },
                ImuSource::Simulated(_) => unreachable!("checked above"),
            }
        }
        (None, Some(sim)) => {
            CalibrationSource::Simulated(Box::new(simulated(v, sim, gravity_m_s2, latitude_rad)?))
        }
        (Some(log), Some(_)) => {
            v.report(
                log.span(),
                "a calibration has either `log` or `simulate`, not both",
                None,
            );
            return None;
        }
        (None, None) => {
            v.report(
                span,
                "the calibration has neither a `log` nor a `simulate` block",
                None,
            );
            return None;
        }
    };
    Some(CalibrationSpec {
        gravity_m_s2,
        latitude_rad,
        method,
        remove_earth_rate,
        apply_static,
        apply_dynamic,
        source,
    })
}

/// `"x up"` → [`Orientation::Up`]`(X)`.
fn orientation(v: &mut Validator, s: &Spanned<String>) -> Option<Orientation> {
    let text = s.get_ref().trim().to_lowercase();
    let mut words = text.split_whitespace();
    let axis = match words.next() {
        Some("x") => Some(Axis::X),
        Some("y") => Some(Axis::Y),
        Some("z") => Some(Axis::Z),
        _ => None,
    };
    let o = match (axis, words.next(), words.next()) {
        (Some(a), Some("up"), None) => Some(Orientation::Up(a)),
        (Some(a), Some("down"), None) => Some(Orientation::Down(a)),
        _ => None,
    };
    if o.is_none() {
        let help = suggest(&text, &ORIENTATIONS)
            .map(|x| format!("did you mean `{x}`? "))
            .unwrap_or_default();
        v.report(
            s.span(),
            format!("unknown orientation `{}`", s.get_ref()),
            Some(format!(
                "{help}an orientation names the body axis pointing up or down: {}",
                ORIENTATIONS.join(", ")
            )),
        );
    }
    o
}

/// A recorded window: its orientation, and a window in the log and/or a file of its own.
fn recorded(
    v: &mut Validator,
    orientation_text: &Spanned<String>,
    window_s: &Option<Spanned<[f64; 2]>>,
    path: &Option<Spanned<String>>,
    rate_rad_s: f64,
) -> Option<CalibrationWindow> {
    let o = orientation(v, orientation_text);
    let w = match window_s {
        Some(w) => Some(window(v, w)?),
        None if path.is_none() => {
            v.report(
                orientation_text.span(),
                "this window has neither `window_s` (in the calibration log) nor a `path` of its own",
                None,
            );
            return None;
        }
        None => None,
    };
    let file = match path {
        Some(p) => Some(v.existing_file(p)?),
        None => None,
    };
    Some(CalibrationWindow {
        orientation: o?,
        rate_rad_s,
        path: file,
        window_s: w,
    })
}

fn window(v: &mut Validator, w: &Spanned<[f64; 2]>) -> Option<[f64; 2]> {
    let [a, b] = *w.get_ref();
    if a >= 0.0 && b > a {
        Some([a, b])
    } else {
        v.report(
            w.span(),
            format!("window [{a}, {b}] s must have 0 ≤ start < end"),
            None,
        );
        None
    }
}

/// Duplicated orientations, and (closed form) every axis both up and down.
fn check_positions(
    v: &mut Validator,
    positions: &Option<Vec<Spanned<crate::config::schema::RawPosition>>>,
    method: FitMethod,
) {
    let Some(positions) = positions else { return };
    let mut seen = BTreeSet::new();
    for p in positions {
        let name = p.get_ref().orientation.get_ref().trim().to_lowercase();
        if !seen.insert(name.clone()) {
            v.report(
                p.get_ref().orientation.span(),
                format!("orientation `{name}` is listed twice"),
                Some("merge repeated positions into one window".into()),
            );
        }
    }
    if method == FitMethod::ClosedForm {
        let missing: Vec<&str> = ORIENTATIONS
            .iter()
            .copied()
            .filter(|o| !seen.contains(*o))
            .collect();
        if !missing.is_empty()
            && let Some(first) = positions.first()
        {
            v.report(
                first.span(),
                format!(
                    "the closed-form six-position test needs every axis up and down; missing: {}",
                    missing.join(", ")
                ),
                Some("add the missing positions, or use `method = \"least-squares\"` with ≥ 4 positions spanning 3-D".into()),
            );
        }
    }
}

/// A simulated run: the six positions (heading 0), then ±table rate about each axis.
fn simulated(
    v: &mut Validator,
    sim: Spanned<RawCalSimulate>,
    gravity_m_s2: f64,
    latitude_rad: Option<f64>,
) -> Option<CalibrationRunSpec> {
    let s = sim.into_inner();
    let rate_hz = *s.rate_hz.get_ref();
    let window = *s.window_s.get_ref();
    if !(rate_hz > 0.0 && window > 0.0) || (rate_hz * window) < 2.0 {
        v.report(
            s.window_s.span(),
            "a simulated calibration needs a positive rate and windows of at least two samples",
            None,
        );
        return None;
    }
    let table_rate = match &s.table_rate {
        Some(r) => match parse_quantity_as(r.get_ref(), Dimension::ANGULAR_RATE) {
            Ok(x) if x > 0.0 => x,
            Ok(_) => {
                v.report(r.span(), "the table rate must be positive", None);
                return None;
            }
            Err(e) => {
                v.report(r.span(), e.to_string(), None);
                return None;
            }
        },
        None => 90f64.to_radians(),
    };
    let accel = triad(v, s.accel.as_ref(), Sensor::Accel, rate_hz)?;
    let gyro = triad(v, s.gyro.as_ref(), Sensor::Gyro, rate_hz)?;
    let mut windows = six_position_windows(0.0);
    windows.extend(rate_table_windows(table_rate));
    Some(CalibrationRunSpec {
        rate_hz,
        window_samples: (rate_hz * window).round() as usize,
        seed: s.seed.unwrap_or(0),
        gravity_m_s2,
        latitude_rad,
        accel,
        gyro,
        windows,
    })
}

/// Known triad errors; absent fields are zero.
fn triad(
    v: &mut Validator,
    raw: Option<&Spanned<RawTriad>>,
    sensor: Sensor,
    rate_hz: f64,
) -> Option<TriadErrors> {
    let mut t = TriadErrors::ideal();
    let Some(raw) = raw else { return Some(t) };
    let r = raw.get_ref();
    let (rate_dim, wn_dim) = match sensor {
        Sensor::Gyro => (Dimension::ANGULAR_RATE, Dimension::ANGLE_RANDOM_WALK),
        Sensor::Accel => (Dimension::ACCELERATION, Dimension::VELOCITY_RANDOM_WALK),
    };
    let mut ok = true;
    if let Some(b) = &r.bias {
        for (k, q) in b.iter().enumerate() {
            match parse_quantity_as(q.get_ref(), rate_dim) {
                Ok(x) => t.bias[k] = x,
                Err(e) => {
                    v.report(q.span(), e.to_string(), None);
                    ok = false;
                }
            }
        }
    }
    if let Some(s) = r.scale_ppm {
        t.scale = s.map(|p| p * 1e-6);
    }
    if let Some(m) = &r.misalignment_mrad {
        let rows = m.get_ref();
        if (0..3).any(|i| rows[i][i] != 0.0) {
            v.report(
                m.span(),
                "the misalignment's diagonal must be 0 (scale factors go in `scale_ppm`)",
                None,
            );
            ok = false;
        }
        t.misalignment = Matrix3::from_fn(|i, j| rows[i][j] * 1e-3);
    }
    if let Some(w) = &r.wn {
        match parse_quantity_as(w.get_ref(), wn_dim) {
            // Per-sample σ = N/√dt = N·√rate.
            Ok(n) if n >= 0.0 => t.white_noise_sigma = [n * rate_hz.sqrt(); 3],
            Ok(_) => {
                v.report(w.span(), "a noise density cannot be negative", None);
                ok = false;
            }
            Err(e) => {
                v.report(w.span(), e.to_string(), None);
                ok = false;
            }
        }
    }
    ok.then_some(t)
}
