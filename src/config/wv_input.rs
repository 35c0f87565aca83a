//! `[unit.wv]` → a [`WvFileSpec`]: a precomputed wavelet-variance table, its scale column and
//! unit, its axes and the unit of the signal it was computed from.

use toml::Spanned;

use crate::config::schema::RawWvInput;
use crate::config::units::{Dimension, parse_unit_as};
use crate::config::validate::Validator;
use crate::imu_log::{ChannelId, Sensor};
use crate::io::wv_table::WvFileSpec;
use crate::suggest::suggest;

/// Validate a `[unit.wv]` table.
pub(crate) fn wv_input(v: &mut Validator, raw: Spanned<RawWvInput>) -> Option<WvFileSpec> {
    let r = raw.into_inner();
    let path = v.existing_file(&r.path);
    let rate = *r.rate_hz.get_ref();
    if !(rate.is_finite() && rate > 0.0) {
        v.report(
            r.rate_hz.span(),
            "`rate_hz` must be a positive number of hertz",
            None,
        );
    }
    let samples = *r.samples.get_ref() as usize;
    if samples < 4 {
        v.report(
            r.samples.span(),
            "the series must have at least 4 samples",
            None,
        );
    }
    let scale_in_samples = match r.scale_unit.as_ref().map(|u| u.get_ref().as_str()) {
        None | Some("s") => false,
        Some("samples") => true,
        Some(other) => {
            let at = r.scale_unit.as_ref().expect("given").span();
            v.report(
                at,
                format!("unknown scale unit `{other}`"),
                Some("`scale_unit` is `\"s\"` (seconds) or `\"samples\"`".into()),
            );
            false
        }
    };
    let alpha = match &r.confidence {
        Some(c) if !(*c.get_ref() > 0.0 && *c.get_ref() < 1.0) => {
            v.report(c.span(), "`confidence` must lie in (0, 1), e.g. 0.95", None);
            0.05
        }
        Some(c) => 1.0 - c.get_ref(),
        None => 0.05,
    };
    let names: Vec<String> = ChannelId::ALL.iter().map(ToString::to_string).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut axes = Vec::new();
    for (key, value) in r.axes.get_ref() {
        match ChannelId::from_name(key) {
            Some(c) => axes.push((c, value.get_ref().clone())),
            None => {
                let help = suggest(key, &names)
                    .map(|x| format!("did you mean `{x}`? "))
                    .unwrap_or_default();
                v.report(
                    value.span(),
                    format!("unknown channel `{key}`"),
                    Some(format!("{help}channels: {}", names.join(", "))),
                );
            }
        }
    }
    // Channels in catalogue order (gyro x … accel z), like a log's.
    axes.sort_by_key(|(c, _)| *c);
    if axes.is_empty() || (r.axis_column.is_none() && r.axes.get_ref().len() != 1) {
        v.report(
            r.axes.span(),
            if r.axis_column.is_none() {
                "without `axis_column` the table holds one channel: give exactly one in `axes`"
            } else {
                "`axes` names no channel"
            },
            Some("e.g. `axes = { gyro_x = \"Gyro.X\" }` with `axis_column = \"axis\"`".into()),
        );
    }
    let mut si_per_unit = [f64::NAN; 2];
    for (k, sensor, unit, dim) in [
        (0, Sensor::Gyro, &r.unit.gyro, Dimension::ANGULAR_RATE),
        (1, Sensor::Accel, &r.unit.accel, Dimension::ACCELERATION),
    ] {
        let used = axes.iter().any(|(c, _)| c.sensor == sensor);
        match unit {
            Some(u) => match parse_unit_as(u.get_ref(), dim) {
                Ok(parsed) => si_per_unit[k] = parsed.factor,
                Err(e) => v.report(u.span(), e.to_string(), None),
            },
            None if used => v.report(
                r.axes.span(),
                format!("the {} axes need `unit.{}`", sensor.name(), sensor.name()),
                Some("e.g. `unit = { gyro = \"deg/s\", accel = \"g\" }`".into()),
            ),
            None => {}
        }
    }
    Some(WvFileSpec {
        path: path?,
        dt_s: 1.0 / rate,
        samples,
        scale_column: r.scale_column.unwrap_or_else(|| "scale_s".into()),
        scale_in_samples,
        alpha,
        axis_column: r.axis_column,
        axes,
        si_per_unit,
    })
}
