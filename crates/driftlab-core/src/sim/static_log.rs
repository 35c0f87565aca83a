//! Simulated static IMU logs: a level, motionless unit whose channels are a constant bias plus
//! a sum of stochastic error processes (and gravity on the accelerometers).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::simulate_model;
use crate::imu_log::{Axis, Channel, ChannelId, ImuLog, Sensor, Timebase};
use crate::stochastic::process::Process;

/// One simulated channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisSpec {
    pub id: ChannelId,
    /// Constant bias [SI rate unit: rad/s or m/s²].
    pub bias: f64,
    /// Error model, per-sample parameters at the log's rate.
    pub model: Vec<Process>,
}

/// A static log to simulate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StaticSpec {
    /// Sampling rate [Hz].
    pub rate_hz: f64,
    /// Number of samples per channel.
    pub samples: usize,
    pub seed: u64,
    /// The channels, in output order; ids must be distinct.
    pub axes: Vec<AxisSpec>,
    /// Local gravity [m/s²], or `None` to simulate the accelerometers without it.
    pub gravity_m_s2: Option<f64>,
}

/// The random stream of a channel: gyro x, y, z → 0, 1, 2; accel x, y, z → 3, 4, 5. A fixed
/// function of the id, so a channel's noise does not depend on the thread count or on which
/// other channels are simulated.
pub fn channel_stream(id: ChannelId) -> u64 {
    let sensor = match id.sensor {
        Sensor::Gyro => 0,
        Sensor::Accel => 1,
    };
    3 * sensor + id.axis.index() as u64
}

/// Simulates a static log: the body (FRD) frame level and at rest, so the specific force is
/// (0, 0, −g) and, with `gravity_m_s2 = Some(g)`, −g is added to accel z. Each channel is
/// bias + its model's sample path from stream [`channel_stream`] of `seed`; channels are
/// simulated in parallel with identical results for any thread count. The timebase is uniform
/// from t = 0 s with dt = 1/`rate_hz`.
///
/// # Panics
/// If `rate_hz` is not positive and finite or two axes share an id.
pub fn simulate_static(spec: &StaticSpec) -> ImuLog {
    assert!(
        spec.rate_hz.is_finite() && spec.rate_hz > 0.0,
        "rate_hz must be positive and finite, got {}",
        spec.rate_hz
    );
    for (i, axis) in spec.axes.iter().enumerate() {
        assert!(
            spec.axes[..i].iter().all(|other| other.id != axis.id),
            "channel {} specified twice",
            axis.id
        );
    }
    let accel_z = ChannelId {
        sensor: Sensor::Accel,
        axis: Axis::Z,
    };
    let channels = spec
        .axes
        .par_iter()
        .map(|axis| {
            let gravity = match spec.gravity_m_s2 {
                Some(g) if axis.id == accel_z => -g,
                _ => 0.0,
            };
            let offset = axis.bias + gravity;
            let mut values = simulate_model(
                &axis.model,
                spec.samples,
                spec.seed,
                channel_stream(axis.id),
            );
            for v in &mut values {
                *v += offset;
            }
            Channel {
                id: axis.id,
                values,
            }
        })
        .collect();
    let dt_s = 1.0 / spec.rate_hz;
    ImuLog {
        time: Timebase::Uniform { t0_s: 0.0, dt_s },
        dt_s,
        channels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_channels() -> Vec<ChannelId> {
        [Sensor::Gyro, Sensor::Accel]
            .into_iter()
            .flat_map(|sensor| Axis::ALL.map(|axis| ChannelId { sensor, axis }))
            .collect()
    }

    /// Bias of the i-th channel [SI]: steps of 0.01, ten times the mean-test tolerance.
    fn bias(i: u32) -> f64 {
        1e-2 * f64::from(i + 1)
    }

    fn spec(model: Vec<Process>, samples: usize) -> StaticSpec {
        StaticSpec {
            rate_hz: 100.0,
            samples,
            seed: 2024,
            axes: (0u32..)
                .zip(all_channels())
                .map(|(i, id)| AxisSpec {
                    id,
                    bias: bias(i),
                    model: model.clone(),
                })
                .collect(),
            gravity_m_s2: Some(9.80665),
        }
    }

    fn noisy_model() -> Vec<Process> {
        vec![
            Process::WhiteNoise { sigma2: 1e-6 },
            Process::Ar1 {
                phi: 0.999,
                sigma2: 1e-9,
            },
            Process::RandomWalk { gamma2: 1e-12 },
        ]
    }

    #[test]
    fn channel_streams_are_distinct() {
        let streams: Vec<u64> = all_channels().into_iter().map(channel_stream).collect();
        assert_eq!(streams, [0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn bias_gravity_and_timebase_without_noise() {
        let log = simulate_static(&spec(Vec::new(), 10));
        assert_eq!(
            log.time,
            Timebase::Uniform {
                t0_s: 0.0,
                dt_s: 0.01
            }
        );
        assert_eq!(log.dt_s, 0.01);
        assert_eq!(log.len(), 10);
        let ids: Vec<ChannelId> = log.channels.iter().map(|c| c.id).collect();
        assert_eq!(ids, all_channels());
        for (i, channel) in (0u32..).zip(&log.channels) {
            let bias = bias(i);
            let expected = if channel.id.sensor == Sensor::Accel && channel.id.axis == Axis::Z {
                bias - 9.80665
            } else {
                bias
            };
            assert!(
                channel.values.iter().all(|&v| v == expected),
                "{}",
                channel.id
            );
        }
        let mut no_gravity = spec(Vec::new(), 10);
        no_gravity.gravity_m_s2 = None;
        let log = simulate_static(&no_gravity);
        assert!(log.channels[5].values.iter().all(|&v| v == bias(5)));
    }

    #[test]
    fn noisy_channel_means_are_bias_plus_gravity() {
        let log = simulate_static(&spec(noisy_model(), 50_000));
        for (i, channel) in (0u32..).zip(&log.channels) {
            let mut expected = bias(i);
            if channel.id.axis == Axis::Z && channel.id.sensor == Sensor::Accel {
                expected -= 9.80665;
            }
            let mean = channel.values.iter().sum::<f64>() / channel.values.len() as f64;
            // Noise of the mean: WN σ/√N ≈ 4.5e-6; AR1 (γ(0) ≈ 5e-7, long-run variance
            // σ²/(1 − φ)² = 1e-3) √(1e-3/N) ≈ 1.4e-4; RW mean ~ γ√(N/3) ≈ 1.3e-4. 1e-3 is
            // over 5 combined SE, and a tenth of the 0.01 steps between biases.
            assert!((mean - expected).abs() < 1e-3, "{}: {mean}", channel.id);
        }
    }

    #[test]
    fn identical_for_any_thread_count() {
        let spec = spec(noisy_model(), 20_000);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| simulate_static(&spec))
        };
        assert_eq!(run(1), run(2));
        assert_eq!(run(1), run(6));
    }

    #[test]
    fn channel_noise_independent_of_other_channels() {
        let full = spec(noisy_model(), 5_000);
        let mut subset = full.clone();
        subset.axes.retain(|a| a.id.axis == Axis::Y);
        let full_log = simulate_static(&full);
        let subset_log = simulate_static(&subset);
        for channel in &subset_log.channels {
            assert_eq!(Some(channel), full_log.channel(channel.id));
        }
        // Different channels get different noise, not the same path shifted.
        let diff: Vec<f64> = full_log.channels[0]
            .values
            .iter()
            .zip(&full_log.channels[1].values)
            .map(|(a, b)| a - b)
            .collect();
        assert!(diff.windows(2).any(|w| w[0] != w[1]));
    }

    #[test]
    #[should_panic(expected = "specified twice")]
    fn duplicate_channels_are_rejected() {
        let mut s = spec(Vec::new(), 1);
        s.axes.push(s.axes[0].clone());
        simulate_static(&s);
    }
}
