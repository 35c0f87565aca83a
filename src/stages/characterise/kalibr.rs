//! The characterise stage's `kalibr_imu.yaml`: the four noise figures of Kalibr's IMU file
//! (white noise N and random walk K of the gyroscopes and the accelerometers) from the
//! per-axis Allan-variance results, in Kalibr's layout.

use super::ChannelResult;
use crate::imu_log::Sensor;
use crate::stochastic::allan::{AvlrFit, NoiseReading, NoiseTerm};

/// The two Kalibr figures of one axis, SI: noise density = white noise N [u/√Hz] (gyro
/// rad/s/√Hz, accel m/s²/√Hz); random walk = K [u/s/√Hz] (gyro rad/s²/√Hz, accel m/s³/√Hz).
#[derive(Clone, Copy, Debug, PartialEq)]
struct AxisNoise {
    noise_density: f64,
    random_walk: f64,
}

impl AxisNoise {
    /// N and K of a slope reading, when both regions were found.
    fn of_reading(reading: &NoiseReading) -> Option<AxisNoise> {
        Some(AxisNoise {
            noise_density: reading.white_noise?.value,
            random_walk: reading.random_walk?.value,
        })
    }

    /// N and K of a least-squares fit, when both WN and RW were fitted.
    fn of_fit(fit: &AvlrFit) -> Option<AxisNoise> {
        Some(AxisNoise {
            noise_density: fit.value(NoiseTerm::WN)?,
            random_walk: fit.value(NoiseTerm::RW)?,
        })
    }
}

/// The contents of Kalibr's `imu.yaml`.
#[derive(Clone, Debug, PartialEq)]
struct KalibrImu {
    /// [m/s²/√Hz]
    accelerometer_noise_density: f64,
    /// [m/s³/√Hz]
    accelerometer_random_walk: f64,
    /// [rad/s/√Hz]
    gyroscope_noise_density: f64,
    /// [rad/s²/√Hz]
    gyroscope_random_walk: f64,
    /// The IMU topic, e.g. `/imu0`.
    rostopic: String,
    /// Sampling rate [Hz].
    update_rate: f64,
}

impl KalibrImu {
    /// Combines per-axis SI figures (gyro axes in rad/s units, accel axes in m/s² units) into
    /// one figure per sensor, the largest of its axes (conservative); `None` without an axis
    /// of each sensor.
    fn from_axes(
        gyro: &[AxisNoise],
        accel: &[AxisNoise],
        rostopic: &str,
        update_rate_hz: f64,
    ) -> Option<KalibrImu> {
        if gyro.is_empty() || accel.is_empty() {
            return None;
        }
        let reduce = |axes: &[AxisNoise], get: fn(&AxisNoise) -> f64| -> f64 {
            axes.iter().map(get).fold(f64::NEG_INFINITY, f64::max)
        };
        Some(KalibrImu {
            accelerometer_noise_density: reduce(accel, |a| a.noise_density),
            accelerometer_random_walk: reduce(accel, |a| a.random_walk),
            gyroscope_noise_density: reduce(gyro, |a| a.noise_density),
            gyroscope_random_walk: reduce(gyro, |a| a.random_walk),
            rostopic: rostopic.to_string(),
            update_rate: update_rate_hz,
        })
    }

    /// The YAML text in the layout of Kalibr's `imu.yaml` (accelerometers, gyroscopes, then
    /// topic and rate). Numbers are written as `1.234567e-04`, with a dot and a signed
    /// exponent, so YAML 1.1 parsers (PyYAML, used by Kalibr) read them as floats.
    fn to_yaml(&self) -> String {
        format!(
            "#Accelerometers\n\
             accelerometer_noise_density: {}   #Noise density (continuous-time) [m/s^2/sqrt(Hz)]\n\
             accelerometer_random_walk:   {}   #Bias random walk [m/s^3/sqrt(Hz)]\n\
             \n\
             #Gyroscopes\n\
             gyroscope_noise_density:     {}   #Noise density (continuous-time) [rad/s/sqrt(Hz)]\n\
             gyroscope_random_walk:       {}   #Bias random walk [rad/s^2/sqrt(Hz)]\n\
             \n\
             rostopic:                    {}   #the IMU ROS topic\n\
             update_rate:                 {}   #Hz (for discretization of the values above)\n",
            yaml_float(self.accelerometer_noise_density),
            yaml_float(self.accelerometer_random_walk),
            yaml_float(self.gyroscope_noise_density),
            yaml_float(self.gyroscope_random_walk),
            yaml_string(&self.rostopic),
            yaml_rate(self.update_rate),
        )
    }
}

/// The Kalibr `imu.yaml` of a unit from its channels' noise terms (the largest of the axes:
/// conservative), when every gyro and accelerometer axis has both N and K. The least-squares
/// fit is preferred; the slope reading is the fallback.
pub(super) fn imu_yaml(results: &[ChannelResult], rate_hz: f64) -> Option<String> {
    let noise = |sensor: Sensor| -> Option<Vec<AxisNoise>> {
        let axes: Vec<&ChannelResult> = results
            .iter()
            .filter(|r| r.channel.sensor == sensor)
            .collect();
        if axes.is_empty() {
            return None;
        }
        axes.iter()
            .map(|r| {
                let a = r.allan.as_ref()?;
                a.avlr
                    .as_ref()
                    .and_then(AxisNoise::of_fit)
                    .or_else(|| AxisNoise::of_reading(&a.reading))
            })
            .collect()
    };
    let imu = KalibrImu::from_axes(
        &noise(Sensor::Gyro)?,
        &noise(Sensor::Accel)?,
        "/imu0",
        rate_hz,
    )?;
    Some(imu.to_yaml())
}

/// `d.dddddde±XX`: seven significant digits, a dot and a signed, two-digit exponent.
fn yaml_float(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            ".nan".to_string()
        } else if v > 0.0 {
            ".inf".to_string()
        } else {
            "-.inf".to_string()
        };
    }
    let text = format!("{v:.6e}");
    let (mantissa, exponent) = text.split_once('e').expect("exponent notation");
    let exponent: i32 = exponent.parse().expect("integer exponent");
    let sign = if exponent < 0 { '-' } else { '+' };
    format!("{mantissa}e{sign}{:02}", exponent.abs())
}

/// A rate with a dot (`100.0`), shortest round-trip digits otherwise.
fn yaml_rate(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        yaml_float(v)
    }
}

/// A plain scalar when it is safe, else single-quoted.
fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.' | '~'))
        && !s.starts_with(['-', '.', '~']);
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stochastic::allan::{
        AllanOptions, ReadingOptions, allan_variance, read_noise_terms,
    };
    use crate::test_data::wn_rw_series;

    /// |a − b|/|b|.
    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn kalibr_yaml_layout_and_values() {
        let gyro = [
            AxisNoise {
                noise_density: 1.0e-4,
                random_walk: 2.0e-6,
            },
            AxisNoise {
                noise_density: 3.0e-4,
                random_walk: 1.0e-6,
            },
            AxisNoise {
                noise_density: 2.0e-4,
                random_walk: 3.0e-6,
            },
        ];
        let accel = [AxisNoise {
            noise_density: 1.5e-3,
            random_walk: 4.5e-5,
        }];
        let k = KalibrImu::from_axes(&gyro, &accel, "/imu0", 200.0).unwrap();
        assert_eq!(
            (k.gyroscope_noise_density, k.gyroscope_random_walk),
            (3.0e-4, 3.0e-6)
        );
        let yaml = k.to_yaml();
        // Every key once, in Kalibr's order, each value parseable.
        let keys = [
            "accelerometer_noise_density",
            "accelerometer_random_walk",
            "gyroscope_noise_density",
            "gyroscope_random_walk",
            "rostopic",
            "update_rate",
        ];
        let mut values = Vec::new();
        for line in yaml
            .lines()
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
        {
            let (key, rest) = line.split_once(':').unwrap();
            let value = rest.split('#').next().unwrap().trim();
            values.push((key.to_string(), value.to_string()));
        }
        assert_eq!(
            values.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>(),
            keys
        );
        assert_eq!(values[0].1, "1.500000e-03");
        assert_eq!(values[3].1, "3.000000e-06");
        assert_eq!(values[4].1, "/imu0");
        assert_eq!(values[5].1, "200.0");
        for (_, v) in &values[..4] {
            // PyYAML's float pattern wants a dot and a signed exponent.
            assert!(
                v.contains('.') && (v.contains("e-") || v.contains("e+")),
                "{v}"
            );
        }
        let parsed: f64 = values[2].1.parse().unwrap();
        assert_eq!(parsed, 3.0e-4);
        assert_eq!(yaml_float(12345.0), "1.234500e+04");
        assert_eq!(yaml_string("my topic"), "'my topic'");
        assert_eq!(
            KalibrImu::from_axes(&[], &accel, "/imu0", 200.0),
            None
        );
    }

    #[test]
    fn kalibr_figures_from_a_simulated_reading() {
        let (x, n_true, k_true) = wn_rw_series(502);
        // The series is sampled at 100 Hz.
        let av = allan_variance(&x, 0.01, &AllanOptions::default()).unwrap();
        let axis =
            AxisNoise::of_reading(&read_noise_terms(&av, &ReadingOptions::default())).unwrap();
        let k = KalibrImu::from_axes(&[axis], &[axis], "/imu0", 100.0).unwrap();
        // Tolerances of the allan tests' reading_recovers_white_noise_and_random_walk.
        let (n_rel, k_rel) = (
            rel(k.gyroscope_noise_density, n_true),
            rel(k.accelerometer_random_walk, k_true),
        );
        assert!(n_rel <= 0.03, "noise density: relative error {n_rel:e}");
        assert!(k_rel <= 0.30, "random walk: relative error {k_rel:e}");
    }
}
