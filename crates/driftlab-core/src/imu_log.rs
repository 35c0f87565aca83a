//! The in-memory IMU log every source produces: SI rates on named channels.
//!
//! Files (`io`) and simulators (`sim`) both yield an [`ImuLog`]; the stages consume it. Values
//! are always *rates* in SI: gyroscopes in rad/s, accelerometers in m/s² (specific force),
//! already rotated into the body FRD frame when the source declared a rotation.

use serde::{Deserialize, Serialize};

/// Which kind of inertial sensor a channel comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sensor {
    /// Angular rate [rad/s].
    Gyro,
    /// Specific force [m/s²].
    Accel,
}

impl Sensor {
    /// Lower-case name used in pipeline files and reports (`gyro`, `accel`).
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Gyro => "gyro",
            Sensor::Accel => "accel",
        }
    }

    /// The SI unit of this sensor's rate output.
    pub fn si_unit(self) -> &'static str {
        match self {
            Sensor::Gyro => "rad/s",
            Sensor::Accel => "m/s^2",
        }
    }
}

/// A body axis (FRD: x forward, y right, z down).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// All three axes in order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// Index 0, 1, 2 for x, y, z.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Lower-case letter (`x`, `y`, `z`).
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }
}

/// One sensor axis, e.g. gyro x.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ChannelId {
    pub sensor: Sensor,
    pub axis: Axis,
}

impl ChannelId {
    /// The six channels, gyro x … accel z.
    pub const ALL: [ChannelId; 6] = [
        ChannelId {
            sensor: Sensor::Gyro,
            axis: Axis::X,
        },
        ChannelId {
            sensor: Sensor::Gyro,
            axis: Axis::Y,
        },
        ChannelId {
            sensor: Sensor::Gyro,
            axis: Axis::Z,
        },
        ChannelId {
            sensor: Sensor::Accel,
            axis: Axis::X,
        },
        ChannelId {
            sensor: Sensor::Accel,
            axis: Axis::Y,
        },
        ChannelId {
            sensor: Sensor::Accel,
            axis: Axis::Z,
        },
    ];

    /// The channel named like its display, e.g. `gyro_x`.
    pub fn from_name(name: &str) -> Option<ChannelId> {
        Self::ALL.into_iter().find(|c| c.to_string() == name)
    }
}

impl std::fmt::Display for ChannelId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}_{}", self.sensor.name(), self.axis.name())
    }
}

/// The sampling times of a log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Timebase {
    /// No time column: sample k is at `t0_s + k · dt_s`.
    Uniform { t0_s: f64, dt_s: f64 },
    /// One time stamp per sample [s], strictly increasing after ingestion checks.
    Stamped(#[serde(with = "crate::float_bytes")] Vec<f64>),
}

/// One channel's samples, in the SI rate unit of its sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Channel {
    pub id: ChannelId,
    #[serde(with = "crate::float_bytes")]
    pub values: Vec<f64>,
}

/// An IMU log in SI units: a timebase, its nominal sampling interval and any subset of the six
/// channels (static analyses accept e.g. a single gyro axis).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuLog {
    pub time: Timebase,
    /// Nominal sampling interval [s] (declared, or the median stamp difference).
    pub dt_s: f64,
    pub channels: Vec<Channel>,
}

impl ImuLog {
    /// Number of samples (every channel has the same length).
    pub fn len(&self) -> usize {
        self.channels.first().map_or(0, |c| c.values.len())
    }

    /// True when the log holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channel with this id, if the log has it.
    pub fn channel(&self, id: ChannelId) -> Option<&Channel> {
        self.channels.iter().find(|c| c.id == id)
    }

    /// Samples `range` of every channel, with their time stamps.
    ///
    /// # Panics
    /// If `range` goes beyond the log.
    pub fn segment(&self, range: std::ops::Range<usize>) -> ImuLog {
        let time = match &self.time {
            Timebase::Uniform { t0_s, dt_s } => Timebase::Uniform {
                t0_s: t0_s + range.start as f64 * dt_s,
                dt_s: *dt_s,
            },
            Timebase::Stamped(t) => Timebase::Stamped(t[range.clone()].to_vec()),
        };
        ImuLog {
            time,
            dt_s: self.dt_s,
            channels: self
                .channels
                .iter()
                .map(|c| Channel {
                    id: c.id,
                    values: c.values[range.clone()].to_vec(),
                })
                .collect(),
        }
    }

    /// Duration covered by the samples [s].
    pub fn duration_s(&self) -> f64 {
        match &self.time {
            Timebase::Uniform { dt_s, .. } => *dt_s * self.len() as f64,
            Timebase::Stamped(t) => match (t.first(), t.last()) {
                (Some(a), Some(b)) => b - a + self.dt_s,
                _ => 0.0,
            },
        }
    }
}
