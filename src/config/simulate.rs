//! `simulate` blocks → a [`StaticSpec`]: physical parameters with units → the per-sample
//! processes of the catalogue, with each value's dimension checked against its sensor.

use toml::Spanned;

use crate::config::pipeline::STATIC_MIN_SAMPLES;
use crate::config::schema::{RawAxisModel, RawSimulate};
use crate::config::units::{Dimension, parse_quantity_as};
use crate::config::validate::Validator as SpanReporter;
use crate::imu_log::{Axis, ChannelId, Sensor};
use crate::nav::earth::STANDARD_GRAVITY_M_S2;
use crate::sim::static_log::{AxisSpec, StaticSpec};
use crate::stochastic::physical_model::{PhysicalTerm, processes};

/// The dimensions of an axis model's parameters for one sensor.
struct SensorDims {
    bias: Dimension,
    wn: Dimension,
    qn: Dimension,
    rw: Dimension,
    dr: Dimension,
}

fn dims(sensor: Sensor) -> SensorDims {
    match sensor {
        Sensor::Gyro => SensorDims {
            bias: Dimension::ANGULAR_RATE,
            wn: Dimension::ANGLE_RANDOM_WALK,
            qn: Dimension::ANGLE,
            rw: Dimension::RATE_RANDOM_WALK,
            dr: Dimension::RATE_RAMP,
        },
        Sensor::Accel => SensorDims {
            bias: Dimension::ACCELERATION,
            wn: Dimension::VELOCITY_RANDOM_WALK,
            qn: Dimension::VELOCITY,
            rw: Dimension::ACCEL_RANDOM_WALK,
            dr: Dimension::ACCEL_RAMP,
        },
    }
}

/// Validate a `simulate` block.
pub(crate) fn static_spec(v: &mut SpanReporter, sim: Spanned<RawSimulate>) -> Option<StaticSpec> {
    let span = sim.span();
    let s = sim.into_inner();
    let rate = *s.rate_hz.get_ref();
    if !(rate.is_finite() && rate > 0.0) {
        v.report(
            s.rate_hz.span(),
            "`rate_hz` must be a positive number of hertz",
            None,
        );
        return None;
    }
    let dt = 1.0 / rate;
    let samples = match (&s.duration_s, &s.samples) {
        (Some(d), None) if d.get_ref().is_finite() && *d.get_ref() > 0.0 => {
            (d.get_ref() * rate).round() as usize
        }
        (None, Some(n)) => *n.get_ref() as usize,
        (Some(d), None) => {
            v.report(
                d.span(),
                "`duration_s` must be a positive number of seconds",
                None,
            );
            return None;
        }
        _ => {
            v.report(
                span,
                "a simulation needs exactly one of `duration_s` and `samples`",
                Some("e.g. `duration_s = 3600`".into()),
            );
            return None;
        }
    };
    if samples < STATIC_MIN_SAMPLES {
        let at = s
            .duration_s
            .as_ref()
            .map(Spanned::span)
            .or(s.samples.as_ref().map(Spanned::span))
            .unwrap_or(span.clone());
        v.report(
            at,
            format!(
                "{samples} samples are too few; static analyses need at least {STATIC_MIN_SAMPLES}"
            ),
            None,
        );
        return None;
    }
    let gravity = match &s.gravity {
        None => Some(STANDARD_GRAVITY_M_S2),
        Some(g) if g.get_ref() == "none" => None,
        Some(g) => match parse_quantity_as(g.get_ref(), Dimension::ACCELERATION) {
            Ok(x) => Some(x),
            Err(e) => {
                v.report(
                    g.span(),
                    e.to_string(),
                    Some("e.g. `gravity = \"9.80665 m/s^2\"`, or `\"none\"`".into()),
                );
                None
            }
        },
    };
    let mut axes = Vec::new();
    for (id, m) in per_axis_models(
        [&s.gyro, &s.accel],
        [
            &s.gyro_x, &s.gyro_y, &s.gyro_z, &s.accel_x, &s.accel_y, &s.accel_z,
        ],
    ) {
        let (bias, terms) = axis_model(v, id.sensor, m.get_ref())?;
        axes.push(AxisSpec {
            id,
            bias,
            model: processes(&terms, dt),
        });
    }
    if axes.is_empty() {
        v.report(
            span,
            "the simulation declares no sensor model",
            Some("add e.g. `[unit.static.simulate.gyro]` with `wn = \"0.3 deg/√h\"`".into()),
        );
        return None;
    }
    Some(StaticSpec {
        rate_hz: rate,
        samples,
        seed: s.seed.map_or(0, Spanned::into_inner),
        axes,
        gravity_m_s2: gravity,
    })
}

/// The model of each axis that has one, gyro x … accel z: the axis' own (`gyro_x`, …) or else
/// its sensor's (`gyro`, `accel`).
pub(crate) fn per_axis_models<'a>(
    sensors: [&'a Option<Spanned<RawAxisModel>>; 2],
    axes: [&'a Option<Spanned<RawAxisModel>>; 6],
) -> Vec<(ChannelId, &'a Spanned<RawAxisModel>)> {
    let mut out = Vec::new();
    for (i, own) in axes.into_iter().enumerate() {
        let (sensor, shared) = if i < 3 {
            (Sensor::Gyro, sensors[0])
        } else {
            (Sensor::Accel, sensors[1])
        };
        if let Some(m) = own.as_ref().or(shared.as_ref()) {
            out.push((
                ChannelId {
                    sensor,
                    axis: [Axis::X, Axis::Y, Axis::Z][i % 3],
                },
                m,
            ));
        }
    }
    out
}

/// One axis: its bias [SI] and its error terms in physical units.
pub(crate) fn axis_model(
    v: &mut SpanReporter,
    sensor: Sensor,
    m: &RawAxisModel,
) -> Option<(f64, Vec<PhysicalTerm>)> {
    let d = dims(sensor);
    let mut ok = true;
    let mut tau_ok = true;
    let mut q = |v: &mut SpanReporter, value: &Spanned<String>, dim, non_negative| {
        let x = quantity(v, value, dim, non_negative);
        ok &= x.is_some();
        x.unwrap_or(0.0)
    };
    let bias = m.bias.as_ref().map_or(0.0, |b| q(v, b, d.bias, false));
    let mut model = Vec::new();
    if let Some(x) = &m.wn {
        model.push(PhysicalTerm::WhiteNoise {
            density: q(v, x, d.wn, true),
        });
    }
    if let Some(x) = &m.qn {
        model.push(PhysicalTerm::Quantization {
            coefficient: q(v, x, d.qn, true),
        });
    }
    if let Some(x) = &m.rw {
        model.push(PhysicalTerm::RandomWalk {
            coefficient: q(v, x, d.rw, true),
        });
    }
    if let Some(x) = &m.dr {
        model.push(PhysicalTerm::Drift {
            slope: q(v, x, d.dr, false),
        });
    }
    for gm in m.gm.iter().flatten() {
        let g = gm.get_ref();
        let sigma = q(v, &g.sigma, d.bias, true);
        let tau = q(v, &g.tau, Dimension::TIME, true);
        if tau > 0.0 {
            model.push(PhysicalTerm::GaussMarkov {
                beta_per_s: 1.0 / tau,
                sigma,
            });
        } else {
            v.report(g.tau.span(), "the correlation time must be positive", None);
            tau_ok = false;
        }
    }
    (ok && tau_ok).then_some((bias, model))
}

/// A quantity of the given dimension from a pipeline string; reports and returns `None` when
/// it does not parse, has the wrong dimension, or is negative where that makes no sense.
fn quantity(
    v: &mut SpanReporter,
    value: &Spanned<String>,
    dim: Dimension,
    non_negative: bool,
) -> Option<f64> {
    match parse_quantity_as(value.get_ref(), dim) {
        Ok(x) if non_negative && x < 0.0 => {
            v.report(value.span(), "this coefficient cannot be negative", None);
            None
        }
        Ok(x) => Some(x),
        Err(e) => {
            v.report(value.span(), e.to_string(), None);
            None
        }
    }
}
