//! The ingest stage: a source declaration → an SI log (read from a file or simulated) plus what
//! the checks found, summarised per channel.

use serde::{Deserialize, Serialize};

use crate::config::pipeline::{DeclaredUnit, ImuSource};
use crate::imu_log::{ImuLog, Sensor};
use crate::io::error::IoError;
use crate::io::imu::{IngestReport, read_imu};
use crate::sim::static_log::simulate_static;

/// Version of this stage's algorithm; bump when its outputs would change.
pub const VERSION: u32 = 1;

/// Read or simulate one IMU source.
pub fn load_imu(source: &ImuSource) -> Result<(ImuLog, Option<IngestReport>), IoError> {
    match source {
        ImuSource::File { spec, .. } => read_imu(spec).map(|(log, report)| (log, Some(report))),
        ImuSource::Simulated(spec) => Ok((simulate_static(spec), None)),
    }
}

/// Mean and standard deviation of one channel, in SI and in the unit the user declared.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelStats {
    /// e.g. `gyro_x`.
    pub channel: String,
    pub mean_si: f64,
    pub std_si: f64,
    /// `rad/s` or `m/s^2`.
    #[serde(deserialize_with = "crate::static_str::deserialize")]
    pub si_unit: crate::static_str::StaticStr,
    pub mean: f64,
    pub std: f64,
    /// The declared file unit (or `deg/s` / `m/s^2` for simulated logs).
    pub unit: String,
}

/// Per-channel statistics of a log; `units` gives the display unit per sensor.
pub fn channel_stats(
    log: &ImuLog,
    gyro_unit: Option<&DeclaredUnit>,
    accel_unit: Option<&DeclaredUnit>,
) -> Vec<ChannelStats> {
    log.channels
        .iter()
        .map(|c| {
            let (mean, std) = mean_std(&c.values);
            let (unit, factor) = match (c.id.sensor, gyro_unit, accel_unit) {
                (Sensor::Gyro, Some(u), _) | (Sensor::Accel, _, Some(u)) => {
                    (u.text.clone(), u.si_per_unit)
                }
                (Sensor::Gyro, None, _) => ("deg/s".to_owned(), 1f64.to_radians()),
                (Sensor::Accel, _, None) => ("m/s^2".to_owned(), 1.0),
            };
            ChannelStats {
                channel: c.id.to_string(),
                mean_si: mean,
                std_si: std,
                si_unit: c.id.sensor.si_unit(),
                mean: mean / factor,
                std: std / factor,
                unit,
            }
        })
        .collect()
}

/// Sample mean and standard deviation (n − 1 denominator), summed in order.
pub(crate) fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n;
    let ss: f64 = v.iter().map(|x| (x - mean) * (x - mean)).sum();
    let std = if v.len() > 1 {
        (ss / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, std)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_std_by_hand() {
        // 1, 2, 3, 4: mean 2.5, sample variance 5/3.
        let (m, s) = mean_std(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((s - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
