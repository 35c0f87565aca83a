//! Parametric land-vehicle trajectories: truth, ideal IMU signals, IMU errors and GNSS fixes.
//!
//! A trajectory is a list of [`Segment`]s (stops, straight cruising, smooth speed changes,
//! constant-rate turns with smooth entry and exit, hills) driven on the WGS-84 ellipsoid. The
//! kinematics are closed-form functions of time: speed v(t), heading ψ(t) and road grade γ(t),
//! with ground velocity v^n = v [cos γ cos ψ, cos γ sin ψ, −sin γ] (no side slip) and body
//! attitude yaw = ψ, pitch = γ + k_p v̇ (nose up when accelerating), roll = −k_r v ψ̇
//! (rolling out of the turn), each rate profile C² (quintic smoothstep ramps).
//!
//! Truth positions are integrated from v^n(t) with classical Runge-Kutta (RK4) at the IMU
//! rate. The ideal IMU signals follow from the continuous kinematics:
//! ω_ib^b = ω_nb^b + C_n^b (ω_ie^n + ω_en^n) with ω_nb^b from the Euler-angle rates, and
//! f^b = C_n^b [v̇^n + (2ω_ie^n + ω_en^n) × v^n − g^n], with the normal gravity of
//! [`crate::nav::earth`]. Each sample is the increment over the interval ending at its stamp,
//! integrated by 3-point Gauss-Legendre quadrature (positions inside the interval by cubic
//! Hermite interpolation), i.e. what a perfect IMU measures; it is *not* reverse-engineered
//! from the mechanization, so INS-only mechanization of the ideal signals tests both: on the
//! 30-minute preset at 200 Hz it closes to about 1 mm horizontally (see the tests).
//!
//! Random streams (of `seed`, see [`crate::sim::rng`]): IMU model errors on channel c use
//! stream 100 + `static_log::channel_stream(c)` (100–105),
//! GNSS position noise stream 110, GNSS velocity noise stream 111, time-stamp jitter
//! stream 112.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::rng;
use super::simulate_model;
use super::static_log::channel_stream;
use crate::imu_log::{Axis, Channel, ChannelId, ImuLog, Sensor, Timebase};
use crate::nav::attitude::{dcm_from_euler, quat_from_euler};
use crate::nav::earth::{
    Geodetic, earth_rate_ned, normal_gravity, offset_to_geodetic, radii, transport_rate_ned,
};
use crate::nav::mechanization::{ImuIncrement, NavEpoch, NavState};
use crate::position_log::{Fix, PositionLog};
use crate::stochastic::process::Process;

/// Stream of IMU model errors on a channel: 100 + the static-log channel stream.
pub const IMU_ERROR_STREAM_BASE: u64 = 100;
/// Stream of GNSS position noise.
pub const GNSS_POSITION_STREAM: u64 = 110;
/// Stream of GNSS velocity noise.
pub const GNSS_VELOCITY_STREAM: u64 = 111;
/// Stream of IMU time-stamp jitter.
pub const JITTER_STREAM: u64 = 112;

/// One piece of a drive. Durations in s; the vehicle state (speed, heading) carries over.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Segment {
    /// Standing still; the speed must be 0 on entry.
    Stop { duration_s: f64 },
    /// Straight ahead at constant speed and heading on a level road.
    Cruise { duration_s: f64 },
    /// Speed change from the current speed to `to_speed_m_s` [m/s] (≥ 0) in a straight line;
    /// the acceleration is a smooth trapezoid (ramps of the spec's `ramp_s`).
    Speed { duration_s: f64, to_speed_m_s: f64 },
    /// Heading change by `angle_rad` [rad] (positive = right, clockwise seen from above) at
    /// constant speed; the turn rate is constant between smooth ramps of the spec's `ramp_s`.
    Turn { duration_s: f64, angle_rad: f64 },
    /// A hump (or dip, for negative `peak_grade_rad`) at constant speed and heading: the road
    /// grade is γ(t) = γ_peak sin²(π t / duration), level at both ends [rad].
    Hill {
        duration_s: f64,
        peak_grade_rad: f64,
    },
}

impl Segment {
    /// The segment's duration [s].
    pub fn duration_s(&self) -> f64 {
        match *self {
            Segment::Stop { duration_s }
            | Segment::Cruise { duration_s }
            | Segment::Speed { duration_s, .. }
            | Segment::Turn { duration_s, .. }
            | Segment::Hill { duration_s, .. } => duration_s,
        }
    }
}

/// A drive to simulate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySpec {
    /// Time of the start [s] (the first truth epoch and IMU stamp).
    pub start_time_s: f64,
    /// Position at the start.
    pub start: Geodetic,
    /// Heading at the start [rad] (0 = north, π/2 = east).
    pub initial_heading_rad: f64,
    /// Speed at the start [m/s].
    pub initial_speed_m_s: f64,
    /// The drive, in order.
    pub segments: Vec<Segment>,
    /// Duration of the smooth ramps of turn-rate and acceleration profiles [s] (capped at
    /// half a segment; 0 gives rate steps).
    pub ramp_s: f64,
    /// Pitch per longitudinal acceleration k_p [rad per m/s²] (squat / dive).
    pub pitch_per_accel_rad: f64,
    /// Roll per lateral acceleration k_r [rad per m/s²] (body roll out of the turn).
    pub roll_per_lateral_accel_rad: f64,
}

impl TrajectorySpec {
    /// The 30-minute preset "straight-with-turns", after the drive of the paper ("a long
    /// straight line with multi turns"): 60 s stop, acceleration to 15 m/s, a 5-minute
    /// straight, a hill, right and left 90° turns, slower and faster stretches, a dip, a
    /// stop-and-go, two 45° kinks, a final deceleration and a 60 s stop; 1800 s in all,
    /// 23.3 km, height +13.5 m and −9 m on the hill and dip, peak lateral acceleration 2.9 m/s², 2 s ramps, k_p = k_r = 0.01 rad/(m/s²).
    /// Every segment lasts a whole number of seconds.
    pub fn straight_with_turns(start_time_s: f64, start: Geodetic) -> Self {
        use Segment::*;
        let deg = |d: f64| d.to_radians();
        let segments = vec![
            Stop { duration_s: 60.0 },
            Speed {
                duration_s: 20.0,
                to_speed_m_s: 15.0,
            },
            Cruise { duration_s: 300.0 },
            Hill {
                duration_s: 60.0,
                peak_grade_rad: 0.03,
            },
            Cruise { duration_s: 120.0 },
            Turn {
                duration_s: 10.0,
                angle_rad: deg(90.0),
            },
            Cruise { duration_s: 90.0 },
            Turn {
                duration_s: 10.0,
                angle_rad: deg(-90.0),
            },
            Speed {
                duration_s: 10.0,
                to_speed_m_s: 10.0,
            },
            Cruise { duration_s: 100.0 },
            Turn {
                duration_s: 12.0,
                angle_rad: deg(120.0),
            },
            Hill {
                duration_s: 60.0,
                peak_grade_rad: -0.03,
            },
            Speed {
                duration_s: 10.0,
                to_speed_m_s: 15.0,
            },
            Cruise { duration_s: 200.0 },
            Turn {
                duration_s: 10.0,
                angle_rad: deg(-90.0),
            },
            Cruise { duration_s: 120.0 },
            Speed {
                duration_s: 15.0,
                to_speed_m_s: 0.0,
            },
            Stop { duration_s: 30.0 },
            Speed {
                duration_s: 20.0,
                to_speed_m_s: 15.0,
            },
            Cruise { duration_s: 150.0 },
            Turn {
                duration_s: 8.0,
                angle_rad: deg(45.0),
            },
            Cruise { duration_s: 100.0 },
            Turn {
                duration_s: 8.0,
                angle_rad: deg(-45.0),
            },
            Cruise { duration_s: 200.0 },
            Speed {
                duration_s: 17.0,
                to_speed_m_s: 0.0,
            },
            Stop { duration_s: 60.0 },
        ];
        Self {
            start_time_s,
            start,
            initial_heading_rad: deg(30.0),
            initial_speed_m_s: 0.0,
            segments,
            ramp_s: 2.0,
            pitch_per_accel_rad: 0.01,
            roll_per_lateral_accel_rad: 0.01,
        }
    }

    /// Total duration [s].
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(Segment::duration_s).sum()
    }

    /// The same drive cut to `duration_s` [s]: the segments that end by then, then a
    /// `Cruise` (constant speed and heading, level) for the time left, so a cut inside a turn
    /// or a speed change drives straight on at the speed and heading the last whole segment
    /// ended with. A duration at least the drive's leaves it unchanged.
    pub fn cut_to(&self, duration_s: f64) -> Self {
        let duration_s = duration_s.min(self.duration_s());
        let mut segments = Vec::new();
        let mut end = 0.0;
        for s in &self.segments {
            if end + s.duration_s() > duration_s + 1e-9 {
                break;
            }
            end += s.duration_s();
            segments.push(*s);
        }
        if duration_s - end > 1e-9 {
            segments.push(Segment::Cruise {
                duration_s: duration_s - end,
            });
        }
        Self {
            segments,
            ..self.clone()
        }
    }
}

/// How the IMU is sampled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuSampling {
    /// Nominal rate [Hz]; stamps are t_k = start + k / rate for k = 0, …, ⌊duration · rate⌋.
    pub rate_hz: f64,
    /// Time-stamp jitter as a fraction of the interval, in [0, 1): stamps k ≥ 1 move by
    /// u_k · fraction · Δt / 2 with u_k uniform on [−1, 1] (stream [`JITTER_STREAM`]), so
    /// intervals stay within (1 ± fraction) Δt. 0 gives a uniform timebase.
    pub jitter_fraction: f64,
    /// Seed of the jitter stream.
    pub seed: u64,
}

impl ImuSampling {
    /// Uniform sampling at `rate_hz` [Hz].
    pub fn uniform(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            jitter_fraction: 0.0,
            seed: 0,
        }
    }
}

/// GNSS fixes to simulate from the truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssSpec {
    /// Rate [Hz]; epochs at start + j / rate within the truth's time span.
    pub rate_hz: f64,
    /// Position noise standard deviations north, east, down [m] (white, Gaussian); also
    /// written to each fix's `sd_ned_m`.
    pub sd_ned_m: [f64; 3],
    /// Velocity noise standard deviations north, east, down [m/s], or `None` for fixes
    /// without velocity.
    pub vel_sd_ned_m_s: Option<[f64; 3]>,
    /// Antenna position in the body FRD frame relative to the IMU [m] (the lever arm).
    pub lever_arm_b_m: [f64; 3],
    /// Seed of the noise streams ([`GNSS_POSITION_STREAM`], [`GNSS_VELOCITY_STREAM`]).
    pub seed: u64,
}

/// Errors added to one IMU channel: a constant (turn-on) bias plus a stochastic model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisError {
    pub id: ChannelId,
    /// Constant bias [rad/s or m/s²].
    pub bias: f64,
    /// Error model, per-sample parameters at the IMU rate [rad/s or m/s² per sample].
    pub model: Vec<Process>,
}

/// What to do with a recorded static log before its samples are added as IMU errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RecordedNoise {
    /// Subtract each channel's mean over the *whole* recorded channel first: removes gravity,
    /// the Earth rate and the turn-on bias of the static unit, keeps the noise and the slow
    /// wander of the used samples about the long-run mean. The default.
    Demeaned,
    /// Add the samples as they are (for logs whose ideal static signal is already removed,
    /// e.g. simulated without gravity).
    AsRecorded,
}

/// The IMU errors of a simulated drive.
#[derive(Clone, Copy, Debug)]
pub enum ImuErrors<'a> {
    /// An ideal IMU.
    None,
    /// Constant bias + model per channel, from streams 100–105 of `seed`.
    Model { axes: &'a [AxisError], seed: u64 },
    /// Samples of a recorded static log at the same rate, channel by channel.
    Recorded {
        log: &'a ImuLog,
        mode: RecordedNoise,
    },
}

/// Why a drive cannot be simulated.
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectoryError {
    /// A parameter of the trajectory, sampling or GNSS spec is out of range.
    InvalidSpec(String),
    /// A `Stop` segment entered at non-zero speed [m/s].
    StopWhileMoving { segment: usize, speed_m_s: f64 },
    /// An error was specified for a channel the IMU log does not have.
    UnknownChannel(ChannelId),
    /// Two errors were specified for one channel.
    DuplicateChannel(ChannelId),
    /// The recorded log lacks a channel of the IMU log.
    MissingRecordedChannel(ChannelId),
    /// The recorded log's channel is shorter than the IMU log.
    RecordedTooShort {
        channel: ChannelId,
        len: usize,
        needed: usize,
    },
    /// The recorded log's sampling interval differs from the IMU's [s]; logs are never
    /// resampled.
    RateMismatch { recorded_dt_s: f64, imu_dt_s: f64 },
}

impl std::fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::InvalidSpec(what) => write!(f, "invalid simulation spec: {what}"),
            Self::StopWhileMoving { segment, speed_m_s } => write!(
                f,
                "segment {segment} is a stop but the vehicle moves at {speed_m_s} m/s"
            ),
            Self::UnknownChannel(id) => write!(f, "the IMU has no {id} channel"),
            Self::DuplicateChannel(id) => write!(f, "errors for {id} given twice"),
            Self::MissingRecordedChannel(id) => {
                write!(f, "the recorded static log has no {id} channel")
            }
            Self::RecordedTooShort {
                channel,
                len,
                needed,
            } => write!(
                f,
                "the recorded {channel} channel has {len} samples, the drive needs {needed}"
            ),
            Self::RateMismatch {
                recorded_dt_s,
                imu_dt_s,
            } => write!(
                f,
                "the recorded log is sampled every {recorded_dt_s} s, the IMU every {imu_dt_s} s \
                 (logs are not resampled)"
            ),
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// Closed-form vehicle kinematics at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Kinematics {
    /// Speed v [m/s].
    pub speed: f64,
    /// Longitudinal acceleration v̇ [m/s²].
    pub accel: f64,
    /// Jerk v̈ [m/s³].
    pub jerk: f64,
    /// Heading ψ [rad] (0 = north, positive clockwise seen from above).
    pub heading: f64,
    /// Turn rate ψ̇ [rad/s].
    pub heading_rate: f64,
    /// Turn acceleration ψ̈ [rad/s²].
    pub heading_accel: f64,
    /// Road grade γ [rad] (positive uphill).
    pub grade: f64,
    /// Grade rate γ̇ [rad/s].
    pub grade_rate: f64,
}

#[derive(Clone, Copy, Debug)]
enum PieceKind {
    Hold,
    Speed { delta: f64, ramp: f64 },
    Turn { delta: f64, ramp: f64 },
    Hill { peak: f64 },
}

#[derive(Clone, Copy, Debug)]
struct Piece {
    /// Start, relative to the trajectory start [s].
    start: f64,
    duration: f64,
    speed0: f64,
    heading0: f64,
    kind: PieceKind,
}

/// A validated trajectory: closed-form kinematics, attitude, velocity and IMU signals at any
/// time, and the simulators built on them.
#[derive(Clone, Debug)]
pub struct Trajectory {
    spec: TrajectorySpec,
    pieces: Vec<Piece>,
    duration: f64,
    final_speed: f64,
    final_heading: f64,
}

/// Quintic smoothstep S(x) = 10x³ − 15x⁴ + 6x⁵, its derivative and its integral from 0.
#[inline]
fn smoothstep(x: f64) -> (f64, f64, f64) {
    let x2 = x * x;
    let x3 = x2 * x;
    let s = x3 * (10.0 + x * (-15.0 + 6.0 * x));
    let ds = 30.0 * x2 * (1.0 - x) * (1.0 - x);
    let is = x2 * x2 * (2.5 + x * (-3.0 + x));
    (s, ds, is)
}

/// A smooth trapezoid pulse on [0, T] with ramps of length R ≤ T/2, normalised to unit area:
/// returns (fraction of the area up to t, value [1/s], derivative [1/s²]). The fraction is
/// exactly 0 for t ≤ 0 and exactly 1 for t ≥ T.
#[inline]
fn trapezoid(t: f64, duration: f64, ramp: f64) -> (f64, f64, f64) {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if t >= duration {
        return (1.0, 0.0, 0.0);
    }
    let area = duration - ramp;
    if ramp > 0.0 && t < ramp {
        let (s, ds, is) = smoothstep(t / ramp);
        (ramp * is / area, s / area, ds / (ramp * area))
    } else if ramp > 0.0 && t > duration - ramp {
        let (s, ds, is) = smoothstep((duration - t) / ramp);
        ((area - ramp * is) / area, s / area, -ds / (ramp * area))
    } else {
        ((t - 0.5 * ramp) / area, 1.0 / area, 0.0)
    }
}

/// d(lat, lon, h)/dt [rad/s, rad/s, m/s] for NED velocity `v` at position `p`.
#[inline]
fn geodetic_rate(p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let (rm, rn) = radii(p.x);
    Vector3::new(v.x / (rm + p.z), v.y / ((rn + p.z) * p.x.cos()), -v.z)
}

fn to_vec(p: &Geodetic) -> Vector3<f64> {
    Vector3::new(p.lat_rad, p.lon_rad, p.height_m)
}

fn to_geodetic(p: &Vector3<f64>) -> Geodetic {
    Geodetic::new(p.x, p.y, p.z)
}

/// 3-point Gauss-Legendre nodes on [0, 1] and weights (sum 1).
const GL3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

impl Trajectory {
    /// Validates `spec` and precomputes the segment table.
    pub fn new(spec: &TrajectorySpec) -> Result<Self, TrajectoryError> {
        let invalid = |what: String| Err(TrajectoryError::InvalidSpec(what));
        let finite = [
            spec.start_time_s,
            spec.start.lat_rad,
            spec.start.lon_rad,
            spec.start.height_m,
            spec.initial_heading_rad,
            spec.pitch_per_accel_rad,
            spec.roll_per_lateral_accel_rad,
        ];
        if finite.iter().any(|x| !x.is_finite()) {
            return invalid(
                "start time, position, heading and attitude gains must be finite".into(),
            );
        }
        if spec.start.lat_rad.abs() > 85f64.to_radians() {
            return invalid("the start latitude must be within ±85°".into());
        }
        if !(spec.initial_speed_m_s.is_finite() && spec.initial_speed_m_s >= 0.0) {
            return invalid(format!("initial speed {} m/s", spec.initial_speed_m_s));
        }
        if !(spec.ramp_s.is_finite() && spec.ramp_s >= 0.0) {
            return invalid(format!("ramp {} s", spec.ramp_s));
        }
        if spec.segments.is_empty() {
            return invalid("no segments".into());
        }
        let mut pieces = Vec::with_capacity(spec.segments.len());
        let (mut start, mut speed, mut heading) =
            (0.0, spec.initial_speed_m_s, spec.initial_heading_rad);
        for (i, segment) in spec.segments.iter().enumerate() {
            let duration = segment.duration_s();
            if !(duration.is_finite() && duration > 0.0) {
                return invalid(format!("segment {i}: duration {duration} s"));
            }
            let ramp = spec.ramp_s.min(0.5 * duration);
            let piece = |kind| Piece {
                start,
                duration,
                speed0: speed,
                heading0: heading,
                kind,
            };
            let p = match *segment {
                Segment::Stop { .. } => {
                    if speed != 0.0 {
                        return Err(TrajectoryError::StopWhileMoving {
                            segment: i,
                            speed_m_s: speed,
                        });
                    }
                    piece(PieceKind::Hold)
                }
                Segment::Cruise { .. } => piece(PieceKind::Hold),
                Segment::Speed { to_speed_m_s, .. } => {
                    if !(to_speed_m_s.is_finite() && to_speed_m_s >= 0.0) {
                        return invalid(format!("segment {i}: target speed {to_speed_m_s} m/s"));
                    }
                    let p = piece(PieceKind::Speed {
                        delta: to_speed_m_s - speed,
                        ramp,
                    });
                    speed = to_speed_m_s;
                    p
                }
                Segment::Turn { angle_rad, .. } => {
                    if !angle_rad.is_finite() {
                        return invalid(format!("segment {i}: turn angle {angle_rad} rad"));
                    }
                    let p = piece(PieceKind::Turn {
                        delta: angle_rad,
                        ramp,
                    });
                    heading += angle_rad;
                    p
                }
                Segment::Hill { peak_grade_rad, .. } => {
                    if !(peak_grade_rad.is_finite() && peak_grade_rad.abs() < 0.5) {
                        return invalid(format!("segment {i}: grade {peak_grade_rad} rad"));
                    }
                    piece(PieceKind::Hill {
                        peak: peak_grade_rad,
                    })
                }
            };
            pieces.push(p);
            start += duration;
        }
        Ok(Self {
            spec: spec.clone(),
            pieces,
            duration: start,
            final_speed: speed,
            final_heading: heading,
        })
    }

    /// The spec this trajectory was built from.
    pub fn spec(&self) -> &TrajectorySpec {
        &self.spec
    }

    /// Total duration [s].
    pub fn duration_s(&self) -> f64 {
        self.duration
    }

    /// Kinematics at absolute time `t_s` [s]; before the start the initial speed and heading
    /// hold (straight, level, unaccelerated), after the end the final ones.
    pub fn kinematics(&self, t_s: f64) -> Kinematics {
        let tau = t_s - self.spec.start_time_s;
        let hold = |speed, heading| Kinematics {
            speed,
            heading,
            ..Kinematics::default()
        };
        if tau < 0.0 {
            return hold(self.spec.initial_speed_m_s, self.spec.initial_heading_rad);
        }
        if tau >= self.duration {
            return hold(self.final_speed, self.final_heading);
        }
        let i = self.pieces.partition_point(|p| p.start <= tau) - 1;
        let p = &self.pieces[i];
        let t = tau - p.start;
        let mut k = hold(p.speed0, p.heading0);
        match p.kind {
            PieceKind::Hold => {}
            PieceKind::Speed { delta, ramp } => {
                let (frac, rate, rate_dot) = trapezoid(t, p.duration, ramp);
                k.speed = p.speed0 + delta * frac;
                k.accel = delta * rate;
                k.jerk = delta * rate_dot;
            }
            PieceKind::Turn { delta, ramp } => {
                let (frac, rate, rate_dot) = trapezoid(t, p.duration, ramp);
                k.heading = p.heading0 + delta * frac;
                k.heading_rate = delta * rate;
                k.heading_accel = delta * rate_dot;
            }
            PieceKind::Hill { peak } => {
                let w = std::f64::consts::PI / p.duration;
                let (s, c) = (w * t).sin_cos();
                k.grade = peak * s * s;
                k.grade_rate = peak * w * 2.0 * s * c;
            }
        }
        k
    }

    /// Roll, pitch, yaw [rad] and their rates [rad/s] from the kinematics.
    fn euler_and_rates(&self, k: &Kinematics) -> ([f64; 3], [f64; 3]) {
        let (kp, kr) = (
            self.spec.pitch_per_accel_rad,
            self.spec.roll_per_lateral_accel_rad,
        );
        let roll = -kr * k.speed * k.heading_rate;
        let roll_rate = -kr * (k.accel * k.heading_rate + k.speed * k.heading_accel);
        let pitch = k.grade + kp * k.accel;
        let pitch_rate = k.grade_rate + kp * k.jerk;
        (
            [roll, pitch, k.heading],
            [roll_rate, pitch_rate, k.heading_rate],
        )
    }

    /// Ground velocity v^n [m/s] and its derivative [m/s²] from the kinematics.
    fn velocity_and_derivative(k: &Kinematics) -> (Vector3<f64>, Vector3<f64>) {
        let (sg, cg) = k.grade.sin_cos();
        let (sp, cp) = k.heading.sin_cos();
        let u = Vector3::new(cg * cp, cg * sp, -sg);
        let du = Vector3::new(
            -sg * k.grade_rate * cp - cg * sp * k.heading_rate,
            -sg * k.grade_rate * sp + cg * cp * k.heading_rate,
            -cg * k.grade_rate,
        );
        (u * k.speed, u * k.accel + du * k.speed)
    }

    /// Ground velocity v^n (north, east, down) [m/s] at time `t_s`.
    pub fn velocity_ned(&self, t_s: f64) -> Vector3<f64> {
        Self::velocity_and_derivative(&self.kinematics(t_s)).0
    }

    /// Roll, pitch, yaw [rad] (ZYX, body FRD w.r.t. NED) at time `t_s`.
    pub fn euler(&self, t_s: f64) -> [f64; 3] {
        self.euler_and_rates(&self.kinematics(t_s)).0
    }

    /// Ideal angular rate ω_ib^b [rad/s] and specific force f^b [m/s²] at time `t_s` for the
    /// vehicle at `pos`.
    pub fn imu_signals(&self, t_s: f64, pos: &Geodetic) -> (Vector3<f64>, Vector3<f64>) {
        let k = self.kinematics(t_s);
        let ([r, p, _], [dr, dp, dy]) = self.euler_and_rates(&k);
        let c_bn = dcm_from_euler(r, p, k.heading);
        let c_nb: Matrix3<f64> = c_bn.matrix().transpose();
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let w_nb = Vector3::new(
            dr - dy * sp,
            dp * cr + dy * sr * cp,
            -dp * sr + dy * cr * cp,
        );
        let (v, dv) = Self::velocity_and_derivative(&k);
        let wie = earth_rate_ned(pos.lat_rad);
        let wen = transport_rate_ned(pos, &v);
        let g = Vector3::new(0.0, 0.0, normal_gravity(pos.lat_rad, pos.height_m));
        let f_n = dv + (2.0 * wie + wen).cross(&v) - g;
        (w_nb + c_nb * (wie + wen), c_nb * f_n)
    }

    /// The true state at `t_s` for the vehicle at `pos`.
    fn state_at(&self, t_s: f64, pos: Geodetic) -> NavState {
        let k = self.kinematics(t_s);
        let ([r, p, y], _) = self.euler_and_rates(&k);
        NavState {
            pos,
            vel_ned_m_s: Self::velocity_and_derivative(&k).0,
            att: quat_from_euler(r, p, y),
        }
    }

    /// One RK4 step of the position ODE from (`t_s`, `p`) by `h` [s] (either sign).
    fn rk4(&self, t_s: f64, p: &Vector3<f64>, h: f64) -> Vector3<f64> {
        let v0 = self.velocity_ned(t_s);
        let vm = self.velocity_ned(t_s + 0.5 * h);
        let v1 = self.velocity_ned(t_s + h);
        let k1 = geodetic_rate(p, &v0);
        let k2 = geodetic_rate(&(p + 0.5 * h * k1), &vm);
        let k3 = geodetic_rate(&(p + 0.5 * h * k2), &vm);
        let k4 = geodetic_rate(&(p + h * k3), &v1);
        p + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    }

    /// The increment of a perfect IMU over (t_a, t_b], with the vehicle at `pa` and `pb` at
    /// the ends [lat, lon, h].
    fn ideal_increment(
        &self,
        ta: f64,
        tb: f64,
        pa: &Vector3<f64>,
        pb: &Vector3<f64>,
    ) -> ImuIncrement {
        let dt = tb - ta;
        let fa = geodetic_rate(pa, &self.velocity_ned(ta)) * dt;
        let fb = geodetic_rate(pb, &self.velocity_ned(tb)) * dt;
        let mut dth = Vector3::zeros();
        let mut dv = Vector3::zeros();
        for (x, w) in GL3 {
            // Cubic Hermite interpolation of the position inside the interval.
            let (x2, x3) = (x * x, x * x * x);
            let p = pa * (2.0 * x3 - 3.0 * x2 + 1.0)
                + fa * (x3 - 2.0 * x2 + x)
                + pb * (-2.0 * x3 + 3.0 * x2)
                + fb * (x3 - x2);
            let (w_ib, f_b) = self.imu_signals(ta + x * dt, &to_geodetic(&p));
            dth += w_ib * (w * dt);
            dv += f_b * (w * dt);
        }
        ImuIncrement {
            time_s: tb,
            dt_s: dt,
            dtheta_rad: dth,
            dvel_m_s: dv,
        }
    }

    /// The IMU stamps for `sampling`: t_k = start + k/rate (+ jitter for k ≥ 1),
    /// k = 0, …, ⌊duration · rate⌋.
    fn stamps(&self, sampling: &ImuSampling) -> Result<Vec<f64>, TrajectoryError> {
        if !(sampling.rate_hz.is_finite() && sampling.rate_hz > 0.0) {
            return Err(TrajectoryError::InvalidSpec(format!(
                "IMU rate {} Hz",
                sampling.rate_hz
            )));
        }
        if !(0.0..1.0).contains(&sampling.jitter_fraction) {
            return Err(TrajectoryError::InvalidSpec(format!(
                "jitter fraction {} (must be in [0, 1))",
                sampling.jitter_fraction
            )));
        }
        let dt = 1.0 / sampling.rate_hz;
        let n = (self.duration * sampling.rate_hz + 1e-9).floor() as usize + 1;
        let t0 = self.spec.start_time_s;
        let mut stamps: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
        if sampling.jitter_fraction > 0.0 {
            let mut rng = rng::stream(sampling.seed, JITTER_STREAM);
            let half = 0.5 * sampling.jitter_fraction * dt;
            for t in stamps.iter_mut().skip(1) {
                *t += half * rng.random_range(-1.0..=1.0);
            }
        }
        Ok(stamps)
    }

    /// Truth at every IMU stamp and the ideal (error-free) IMU increments: increment k covers
    /// (t_k − Δt_k, t_k] with Δt_0 = 1/rate (before the start the vehicle holds its initial
    /// speed and heading), so increment 0 serves as the previous increment of the first
    /// mechanization step. Increments are computed in parallel; results do not depend on the
    /// thread count.
    pub fn simulate_ideal(
        &self,
        sampling: &ImuSampling,
    ) -> Result<(Vec<NavEpoch>, Vec<ImuIncrement>), TrajectoryError> {
        let stamps = self.stamps(sampling)?;
        let dt0 = 1.0 / sampling.rate_hz;
        let start = to_vec(&self.spec.start);
        // Positions at every stamp, and one interval before the start.
        let mut positions = Vec::with_capacity(stamps.len());
        positions.push(start);
        for w in stamps.windows(2) {
            let last = positions[positions.len() - 1];
            positions.push(self.rk4(w[0], &last, w[1] - w[0]));
        }
        let before = self.rk4(stamps[0], &start, -dt0);
        let increments: Vec<ImuIncrement> = (0..stamps.len())
            .into_par_iter()
            .map(|k| {
                if k == 0 {
                    self.ideal_increment(stamps[0] - dt0, stamps[0], &before, &start)
                } else {
                    self.ideal_increment(stamps[k - 1], stamps[k], &positions[k - 1], &positions[k])
                }
            })
            .collect();
        let truth = stamps
            .iter()
            .zip(&positions)
            .map(|(&t, p)| NavEpoch {
                time_s: t,
                state: self.state_at(t, to_geodetic(p)),
            })
            .collect();
        Ok((truth, increments))
    }

    /// The true state at any time `t_s` within the span of `truth` (the output of
    /// [`Trajectory::simulate_ideal`]): the position is advanced from the last truth epoch at
    /// or before `t_s` by one RK4 step, velocity and attitude are closed-form.
    ///
    /// # Panics
    /// If `truth` is empty or `t_s` precedes its first epoch.
    pub fn truth_at(&self, truth: &[NavEpoch], t_s: f64) -> NavState {
        let i = truth.partition_point(|e| e.time_s <= t_s);
        assert!(i > 0, "time {t_s} s precedes the truth");
        let e = &truth[i - 1];
        let h = t_s - e.time_s;
        if h == 0.0 {
            return e.state;
        }
        let p = self.rk4(e.time_s, &to_vec(&e.state.pos), h);
        self.state_at(t_s, to_geodetic(&p))
    }

    /// GNSS fixes at start + j/rate (within the truth's span): the antenna position
    /// p + C_b^n ℓ (exact NED offset) and velocity v + C_b^n (ω_eb^b × ℓ), plus white
    /// Gaussian noise of the given σ's, drawn N, E, D per epoch from streams 110 (position,
    /// metres in NED, converted exactly to geodetic) and 111 (velocity). Each fix carries
    /// `sd_ned_m`; quality and attitude are left empty.
    pub fn simulate_gnss(
        &self,
        truth: &[NavEpoch],
        spec: &GnssSpec,
    ) -> Result<PositionLog, TrajectoryError> {
        let bad_sd = |sd: &[f64; 3]| sd.iter().any(|s| !(s.is_finite() && *s >= 0.0));
        if !(spec.rate_hz.is_finite() && spec.rate_hz > 0.0)
            || bad_sd(&spec.sd_ned_m)
            || spec.vel_sd_ned_m_s.as_ref().is_some_and(bad_sd)
            || spec.lever_arm_b_m.iter().any(|x| !x.is_finite())
        {
            return Err(TrajectoryError::InvalidSpec(format!("GNSS spec {spec:?}")));
        }
        let (Some(first), Some(last)) = (truth.first(), truth.last()) else {
            return Ok(PositionLog { fixes: Vec::new() });
        };
        let mut pos_rng = rng::stream(spec.seed, GNSS_POSITION_STREAM);
        let mut vel_rng = rng::stream(spec.seed, GNSS_VELOCITY_STREAM);
        let lever = Vector3::from(spec.lever_arm_b_m);
        let mut fixes = Vec::new();
        let t0 = self.spec.start_time_s;
        let mut j = ((first.time_s - t0) * spec.rate_hz - 1e-9).ceil().max(0.0) as u64;
        loop {
            let t = t0 + j as f64 / spec.rate_hz;
            if t > last.time_s + 1e-9 {
                break;
            }
            let t = t.min(last.time_s);
            let state = self.truth_at(truth, t);
            let c_bn = state.att.to_rotation_matrix();
            let antenna = offset_to_geodetic(&state.pos, &(c_bn * lever));
            let noisy = offset_to_geodetic(&antenna, &normal3(&mut pos_rng, &spec.sd_ned_m));
            let vel_ned_m_s = spec.vel_sd_ned_m_s.map(|sd| {
                let (w_ib, _) = self.imu_signals(t, &state.pos);
                let w_ie_b = c_bn.inverse() * earth_rate_ned(state.pos.lat_rad);
                let v_antenna = state.vel_ned_m_s + c_bn * (w_ib - w_ie_b).cross(&lever);
                (v_antenna + normal3(&mut vel_rng, &sd)).into()
            });
            fixes.push(Fix {
                time_s: t,
                lat_rad: noisy.lat_rad,
                lon_rad: noisy.lon_rad,
                height_m: noisy.height_m,
                vel_ned_m_s,
                sd_ned_m: Some(spec.sd_ned_m),
                quality: None,
                attitude_rad: None,
            });
            j += 1;
        }
        Ok(PositionLog { fixes })
    }
}

/// Independent N(0, σ_i²) draws for the three axes, in order N, E, D.
fn normal3(rng: &mut impl Rng, sd: &[f64; 3]) -> Vector3<f64> {
    let mut z = [0.0; 3];
    for (zi, s) in z.iter_mut().zip(sd) {
        *zi = s * rng.sample::<f64, _>(StandardNormal);
    }
    Vector3::from(z)
}

/// The six channels gyro x, y, z, accel x, y, z.
fn all_channels() -> [ChannelId; 6] {
    let mut out = [ChannelId {
        sensor: Sensor::Gyro,
        axis: Axis::X,
    }; 6];
    for (i, sensor) in [Sensor::Gyro, Sensor::Accel].into_iter().enumerate() {
        for axis in Axis::ALL {
            out[3 * i + axis.index()] = ChannelId { sensor, axis };
        }
    }
    out
}

/// An IMU log of mean rates (Δθ/Δt [rad/s], Δv/Δt [m/s²]) from increments, all six channels.
/// With `uniform` the timebase is `Uniform { t0_s: first stamp, dt_s: nominal_dt_s }` (the
/// stamps must then be t0 + k·dt), else `Stamped` with the increments' stamps; the log's
/// `dt_s` is `nominal_dt_s` [s].
pub fn imu_log_from_increments(
    increments: &[ImuIncrement],
    nominal_dt_s: f64,
    uniform: bool,
) -> ImuLog {
    let channels = all_channels()
        .into_iter()
        .map(|id| Channel {
            id,
            values: increments
                .iter()
                .map(|inc| {
                    let v = match id.sensor {
                        Sensor::Gyro => inc.dtheta_rad,
                        Sensor::Accel => inc.dvel_m_s,
                    };
                    v[id.axis.index()] / inc.dt_s
                })
                .collect(),
        })
        .collect();
    let time = if uniform {
        Timebase::Uniform {
            t0_s: increments.first().map_or(0.0, |i| i.time_s),
            dt_s: nominal_dt_s,
        }
    } else {
        Timebase::Stamped(increments.iter().map(|i| i.time_s).collect())
    };
    ImuLog {
        time,
        dt_s: nominal_dt_s,
        channels,
    }
}

/// The error path of one channel: its model from stream 100 + channel stream of `seed`, plus
/// the constant bias, e_k = X_k + b.
pub fn channel_error(axis: &AxisError, n: usize, seed: u64) -> Vec<f64> {
    let mut e = simulate_model(
        &axis.model,
        n,
        seed,
        IMU_ERROR_STREAM_BASE + channel_stream(axis.id),
    );
    for x in &mut e {
        *x += axis.bias;
    }
    e
}

/// Adds model errors to the channels of `log`: sample k of channel c becomes
/// y_k + e_k with e_k from [`channel_error`]. Channels without an entry stay error-free.
pub fn add_model_errors(
    log: &mut ImuLog,
    axes: &[AxisError],
    seed: u64,
) -> Result<(), TrajectoryError> {
    for (i, axis) in axes.iter().enumerate() {
        if axes[..i].iter().any(|a| a.id == axis.id) {
            return Err(TrajectoryError::DuplicateChannel(axis.id));
        }
        if log.channel(axis.id).is_none() {
            return Err(TrajectoryError::UnknownChannel(axis.id));
        }
    }
    let n = log.len();
    let errors: Vec<(ChannelId, Vec<f64>)> = axes
        .par_iter()
        .map(|axis| (axis.id, channel_error(axis, n, seed)))
        .collect();
    for (id, e) in errors {
        let channel = log
            .channels
            .iter_mut()
            .find(|c| c.id == id)
            .expect("checked above");
        for (y, e) in channel.values.iter_mut().zip(e) {
            *y += e;
        }
    }
    Ok(())
}

/// Adds the samples of a recorded static log to every channel of `log`, sample by sample
/// (sample k of the recorded channel to sample k of the IMU channel), after removing each
/// recorded channel's mean over its whole length when `mode` is [`RecordedNoise::Demeaned`].
/// The recorded log must have every channel of `log`, at least as many samples, and the
/// same sampling interval (relative difference ≤ 10⁻⁹); it is never resampled.
pub fn add_recorded_errors(
    log: &mut ImuLog,
    recorded: &ImuLog,
    mode: RecordedNoise,
) -> Result<(), TrajectoryError> {
    if (recorded.dt_s - log.dt_s).abs() > 1e-9 * log.dt_s {
        return Err(TrajectoryError::RateMismatch {
            recorded_dt_s: recorded.dt_s,
            imu_dt_s: log.dt_s,
        });
    }
    let n = log.len();
    for channel in &log.channels {
        let source = recorded
            .channel(channel.id)
            .ok_or(TrajectoryError::MissingRecordedChannel(channel.id))?;
        if source.values.len() < n {
            return Err(TrajectoryError::RecordedTooShort {
                channel: channel.id,
                len: source.values.len(),
                needed: n,
            });
        }
    }
    for channel in &mut log.channels {
        let source = &recorded.channel(channel.id).expect("checked above").values;
        let mean = match mode {
            RecordedNoise::Demeaned => source.iter().sum::<f64>() / source.len() as f64,
            RecordedNoise::AsRecorded => 0.0,
        };
        for (y, x) in channel.values.iter_mut().zip(source) {
            *y += x - mean;
        }
    }
    Ok(())
}

/// A simulated drive: truth at every IMU stamp, the IMU log (rates, with errors) and the
/// GNSS fixes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulatedDrive {
    pub truth: Vec<NavEpoch>,
    /// `Timebase::Uniform` without jitter, `Stamped` with.
    pub imu: ImuLog,
    pub gnss: PositionLog,
}

/// Simulates a whole drive: truth and ideal IMU ([`Trajectory::simulate_ideal`]), the IMU
/// errors, and GNSS ([`Trajectory::simulate_gnss`]).
pub fn simulate_drive(
    spec: &TrajectorySpec,
    sampling: &ImuSampling,
    errors: ImuErrors<'_>,
    gnss: &GnssSpec,
) -> Result<SimulatedDrive, TrajectoryError> {
    let trajectory = Trajectory::new(spec)?;
    let (truth, increments) = trajectory.simulate_ideal(sampling)?;
    let mut imu = imu_log_from_increments(
        &increments,
        1.0 / sampling.rate_hz,
        sampling.jitter_fraction == 0.0,
    );
    drop(increments);
    match errors {
        ImuErrors::None => {}
        ImuErrors::Model { axes, seed } => add_model_errors(&mut imu, axes, seed)?,
        ImuErrors::Recorded { log, mode } => add_recorded_errors(&mut imu, log, mode)?,
    }
    let gnss = trajectory.simulate_gnss(&truth, gnss)?;
    Ok(SimulatedDrive { truth, imu, gnss })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::earth::ned_offset;
    use crate::nav::mechanization::{run_increments, run_log};
    use crate::sim::static_log::{AxisSpec, StaticSpec, simulate_static};

    fn start() -> Geodetic {
        Geodetic::from_degrees(30.528, 114.356, 22.0)
    }

    fn preset() -> Trajectory {
        Trajectory::new(&TrajectorySpec::straight_with_turns(456_300.0, start())).unwrap()
    }

    /// Horizontal and vertical error [m] and attitude error [rad] of `nav` against `truth`,
    /// maximum over the run and at the end.
    fn errors(nav: &[NavEpoch], truth: &[NavEpoch]) -> ([f64; 3], [f64; 3]) {
        assert_eq!(nav.len(), truth.len());
        let mut max = [0.0f64; 3];
        let mut end = [0.0; 3];
        for (a, b) in nav.iter().zip(truth) {
            assert_eq!(a.time_s, b.time_s);
            let d = ned_offset(&b.state.pos, &a.state.pos);
            end = [d.xy().norm(), d.z.abs(), a.state.att.angle_to(&b.state.att)];
            for (m, e) in max.iter_mut().zip(end) {
                *m = m.max(e);
            }
        }
        (max, end)
    }

    #[test]
    fn a_cut_drive_follows_the_preset_then_cruises_on() {
        let full = TrajectorySpec::straight_with_turns(0.0, start());
        // 400 s: the first three segments end at 380 s (stop 60, speed 20, cruise 300); the
        // hill would end at 440 s, so a 20 s cruise at 15 m/s follows.
        let cut = full.cut_to(400.0);
        assert_eq!(cut.duration_s(), 400.0);
        assert_eq!(cut.segments.len(), 4);
        assert_eq!(cut.segments[3], Segment::Cruise { duration_s: 20.0 });
        let (a, b) = (
            Trajectory::new(&full).unwrap(),
            Trajectory::new(&cut).unwrap(),
        );
        for t in [0.0, 70.0, 379.0] {
            assert_eq!(a.kinematics(t).speed, b.kinematics(t).speed);
        }
        assert_eq!(b.kinematics(395.0).speed, 15.0);
        assert_eq!(full.cut_to(2000.0), full);
    }

    #[test]
    fn preset_shape() {
        let spec = TrajectorySpec::straight_with_turns(0.0, start());
        assert_eq!(spec.duration_s(), 1800.0);
        let t = Trajectory::new(&spec).unwrap();
        // Ends at rest; net heading change +30° + 90 − 90 + 120 − 90 + 45 − 45 = 60°.
        let k = t.kinematics(1800.0);
        assert_eq!(k.speed, 0.0);
        assert!((k.heading - 60f64.to_radians()).abs() < 1e-12);
        // Peak lateral acceleration (v ψ̇) and roll; distance (symmetric speed ramps average
        // exactly (v0 + v1)/2: 23 300 m by hand).
        let (mut lat_max, mut roll_max, mut distance) = (0.0f64, 0.0f64, 0.0);
        for i in 0..180_000 {
            let k = t.kinematics((i as f64 + 0.5) * 0.01);
            lat_max = lat_max.max((k.speed * k.heading_rate).abs());
            roll_max = roll_max.max(t.euler(i as f64 * 0.01)[0].abs());
            distance += k.speed * 0.01;
        }
        assert!((lat_max - 2.95).abs() < 0.01, "{lat_max}");
        assert!(roll_max < 0.03);
        assert!((distance - 23_300.0).abs() < 0.01, "{distance}");
        // Height gain over the hill ≈ v γ_peak T / 2 = 13.5 m, back down by 9 m in the dip.
        let (truth, _) = t.simulate_ideal(&ImuSampling::uniform(10.0)).unwrap();
        let h = |time: f64| truth[(time * 10.0) as usize].state.pos.height_m - 22.0;
        assert!((h(440.0) - 13.5).abs() < 0.01, "{}", h(440.0));
        assert!((h(852.0) - 4.5).abs() < 0.01, "{}", h(852.0));
    }

    #[test]
    fn kinematics_are_consistent_derivatives() {
        // Central differences of the closed forms match the stated derivatives (start at
        // t = 0 so that t ± h is exact to ~1e-13 s).
        let t = Trajectory::new(&TrajectorySpec::straight_with_turns(0.0, start())).unwrap();
        let h = 1e-4;
        for time in [
            70.0, 381.0, 410.5, 563.0, 566.0, 679.0, 1066.0, 1201.0, 1735.0,
        ] {
            let (a, b, k) = (
                t.kinematics(time - h),
                t.kinematics(time + h),
                t.kinematics(time),
            );
            let d = |x: f64, y: f64| (y - x) / (2.0 * h);
            assert!((d(a.speed, b.speed) - k.accel).abs() < 1e-6);
            assert!((d(a.accel, b.accel) - k.jerk).abs() < 1e-5);
            assert!((d(a.heading, b.heading) - k.heading_rate).abs() < 1e-7);
            assert!((d(a.heading_rate, b.heading_rate) - k.heading_accel).abs() < 1e-6);
            assert!((d(a.grade, b.grade) - k.grade_rate).abs() < 1e-8);
        }
    }

    #[test]
    fn stop_while_moving_and_bad_specs_are_rejected() {
        let mut spec = TrajectorySpec::straight_with_turns(0.0, start());
        spec.segments.insert(2, Segment::Stop { duration_s: 1.0 });
        assert_eq!(
            Trajectory::new(&spec).unwrap_err(),
            TrajectoryError::StopWhileMoving {
                segment: 2,
                speed_m_s: 15.0
            }
        );
        spec.segments[2] = Segment::Cruise { duration_s: -1.0 };
        assert!(matches!(
            Trajectory::new(&spec),
            Err(TrajectoryError::InvalidSpec(_))
        ));
        let t = preset();
        let bad = ImuSampling {
            rate_hz: 100.0,
            jitter_fraction: 1.0,
            seed: 0,
        };
        assert!(t.simulate_ideal(&bad).is_err());
    }

    #[test]
    fn ins_only_closes_on_the_ideal_imu_at_200_hz() {
        let t = preset();
        let (truth, incs) = t.simulate_ideal(&ImuSampling::uniform(200.0)).unwrap();
        assert_eq!(truth.len(), 360_001);
        let nav = run_increments(&truth[0].state, &incs);
        let (max, end) = errors(&nav, &truth);
        eprintln!(
            "INS-only, ideal increments, 200 Hz, 1800 s: horizontal end {:.3e} m (max {:.3e}), \
             vertical end {:.3e} m (max {:.3e}), attitude end {:.3e} rad (max {:.3e})",
            end[0], max[0], end[1], max[1], end[2], max[2]
        );
        // Measured (2026-12-18): horizontal max 1.14 mm, vertical 0.44 mm, attitude 2e-10 rad.
        assert!(end[0] < 3e-3 && max[0] < 3e-3, "{max:?}");
        assert!(max[1] < 1.5e-3 && max[2] < 1e-9, "{max:?}");
        // Same through an ImuLog of rates (uniform timebase).
        let log = imu_log_from_increments(&incs, 0.005, true);
        assert!(
            matches!(log.time, Timebase::Uniform { t0_s, dt_s } if t0_s == 456_300.0 && dt_s == 0.005)
        );
        let from_rates = run_log(&truth[0].state, &log).unwrap();
        let (max_r, end_r) = errors(&from_rates, &truth);
        eprintln!(
            "INS-only, rate log, 200 Hz: horizontal end {:.3e} m (max {:.3e}), vertical end {:.3e} m",
            end_r[0], max_r[0], end_r[1]
        );
        assert!(end_r[0] < 3e-3 && max_r[0] < 3e-3, "{max_r:?}");
        let (_, diff) = errors(&from_rates, &nav);
        assert!(diff[0] < 1e-6, "rates vs increments: {diff:?}");
    }

    #[test]
    fn ins_only_closes_with_jittered_stamps() {
        let t = preset();
        let sampling = ImuSampling {
            rate_hz: 200.0,
            jitter_fraction: 0.2,
            seed: 7,
        };
        let (truth, incs) = t.simulate_ideal(&sampling).unwrap();
        let dts: Vec<f64> = incs.iter().map(|i| i.dt_s).collect();
        let (lo, hi) = dts
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
        assert!(lo >= 0.004 - 1e-12 && hi <= 0.006 + 1e-12 && hi - lo > 0.0015);
        let log = imu_log_from_increments(&incs, 0.005, false);
        assert!(matches!(log.time, Timebase::Stamped(_)));
        let nav = run_log(&truth[0].state, &log).unwrap();
        let (max, end) = errors(&nav, &truth);
        eprintln!(
            "INS-only, jittered ±10 % stamps, 200 Hz: horizontal end {:.3e} m (max {:.3e}), \
             vertical end {:.3e} m, attitude end {:.3e} rad",
            end[0], max[0], end[1], end[2]
        );
        // Measured: horizontal max 1.16 mm.
        assert!(end[0] < 3e-3 && max[0] < 3e-3, "{max:?}");
    }

    #[test]
    fn ins_only_closes_at_100_hz() {
        // A lower rate exercises the two-sample terms harder (errors scale with Δt²).
        let t = preset();
        let (truth, incs) = t.simulate_ideal(&ImuSampling::uniform(100.0)).unwrap();
        let nav = run_increments(&truth[0].state, &incs);
        let (max, end) = errors(&nav, &truth);
        eprintln!(
            "INS-only, ideal increments, 100 Hz: horizontal end {:.3e} m (max {:.3e}), vertical end {:.3e} m",
            end[0], max[0], end[1]
        );
        // Measured: horizontal max 4.5 mm (four times the 200 Hz error: Δt²).
        assert!(end[0] < 1e-2 && max[0] < 1e-2, "{max:?}");
    }

    #[test]
    fn truth_at_matches_epochs_and_interpolates() {
        let t = preset();
        let (truth, _) = t.simulate_ideal(&ImuSampling::uniform(50.0)).unwrap();
        // At an epoch it is the epoch; half-way it is between neighbours.
        assert_eq!(t.truth_at(&truth, truth[1000].time_s), truth[1000].state);
        let mid = t.truth_at(&truth, truth[30_000].time_s + 0.01);
        let a = &truth[30_000].state.pos;
        let b = &truth[30_001].state.pos;
        let d_ab = ned_offset(a, b);
        let d_am = ned_offset(a, &mid.pos);
        assert!((d_am - 0.5 * d_ab).norm() < 1e-3, "{d_am} vs {d_ab}");
        // Advancing from the epoch before by a whole step reproduces the next epoch.
        let next = t.rk4(truth[30_000].time_s, &to_vec(a), 0.02);
        assert!(ned_offset(b, &to_geodetic(&next)).norm() < 1e-9);
    }

    #[test]
    fn gnss_noise_matches_sigma_and_is_white() {
        let t = preset();
        let (truth, _) = t.simulate_ideal(&ImuSampling::uniform(20.0)).unwrap();
        let spec = GnssSpec {
            rate_hz: 10.0,
            sd_ned_m: [0.5, 0.8, 1.5],
            vel_sd_ned_m_s: Some([0.05, 0.1, 0.2]),
            lever_arm_b_m: [0.0; 3],
            seed: 3,
        };
        let gnss = t.simulate_gnss(&truth, &spec).unwrap();
        assert_eq!(gnss.fixes.len(), 18_001);
        assert_eq!(gnss.fixes[0].time_s, 456_300.0);
        assert!((gnss.fixes[18_000].time_s - 458_100.0).abs() < 1e-9);
        let n = gnss.fixes.len() as f64;
        let mut pos_err = Vec::new();
        let mut vel_err = Vec::new();
        for fix in &gnss.fixes {
            assert_eq!(fix.sd_ned_m, Some(spec.sd_ned_m));
            let truth_state = t.truth_at(&truth, fix.time_s);
            let p = Geodetic::new(fix.lat_rad, fix.lon_rad, fix.height_m);
            pos_err.push(ned_offset(&truth_state.pos, &p));
            vel_err.push(Vector3::from(fix.vel_ned_m_s.unwrap()) - truth_state.vel_ned_m_s);
        }
        for (errs, sd) in [
            (&pos_err, spec.sd_ned_m),
            (&vel_err, spec.vel_sd_ned_m_s.unwrap()),
        ] {
            for axis in 0..3 {
                let x: Vec<f64> = errs.iter().map(|e| e[axis]).collect();
                let mean = x.iter().sum::<f64>() / n;
                let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
                let lag1 = x
                    .windows(2)
                    .map(|w| (w[0] - mean) * (w[1] - mean))
                    .sum::<f64>()
                    / (var * (n - 1.0));
                // SE of the mean σ/√N, of the std σ/√(2N) (0.53 %), of ρ(1) 1/√N; 5 SE each.
                assert!(mean.abs() < 5.0 * sd[axis] / n.sqrt(), "mean {mean}");
                assert!(
                    (var.sqrt() / sd[axis] - 1.0).abs() < 5.0 / (2.0 * n).sqrt(),
                    "axis {axis}: std {} vs {}",
                    var.sqrt(),
                    sd[axis]
                );
                assert!(lag1.abs() < 5.0 / n.sqrt(), "lag-1 autocorrelation {lag1}");
            }
        }
        // Reproducible from the seed, different for another seed.
        assert_eq!(gnss, t.simulate_gnss(&truth, &spec).unwrap());
        let other = t
            .simulate_gnss(&truth, &GnssSpec { seed: 4, ..spec })
            .unwrap();
        assert_ne!(gnss.fixes[5].lat_rad, other.fixes[5].lat_rad);
    }

    #[test]
    fn gnss_lever_arm_moves_the_antenna() {
        let t = preset();
        let (truth, _) = t.simulate_ideal(&ImuSampling::uniform(20.0)).unwrap();
        let lever = [0.5, -0.3, -1.2];
        let spec = GnssSpec {
            rate_hz: 1.0,
            sd_ned_m: [0.0; 3],
            vel_sd_ned_m_s: Some([0.0; 3]),
            lever_arm_b_m: lever,
            seed: 0,
        };
        let gnss = t.simulate_gnss(&truth, &spec).unwrap();
        for fix in gnss.fixes.iter().step_by(7) {
            let s = t.truth_at(&truth, fix.time_s);
            let expected = s.att.to_rotation_matrix() * Vector3::from(lever);
            let p = Geodetic::new(fix.lat_rad, fix.lon_rad, fix.height_m);
            assert!((ned_offset(&s.pos, &p) - expected).norm() < 1e-6);
            // Antenna velocity by differencing antenna positions ±1 ms.
            let ant = |tt: f64| {
                let s = t.truth_at(&truth, tt);
                offset_to_geodetic(&s.pos, &(s.att.to_rotation_matrix() * Vector3::from(lever)))
            };
            if fix.time_s > truth[0].time_s + 1.0 && fix.time_s < truth.last().unwrap().time_s - 1.0
            {
                let d = ned_offset(&ant(fix.time_s - 1e-3), &ant(fix.time_s + 1e-3)) / 2e-3;
                let v = Vector3::from(fix.vel_ned_m_s.unwrap());
                assert!((d - v).norm() < 1e-4, "{d} vs {v} at {}", fix.time_s);
            }
        }
    }

    fn ideal_log(rate_hz: f64) -> (Trajectory, ImuLog) {
        let t = preset();
        let (_, incs) = t.simulate_ideal(&ImuSampling::uniform(rate_hz)).unwrap();
        let log = imu_log_from_increments(&incs, 1.0 / rate_hz, true);
        (t, log)
    }

    #[test]
    fn model_errors_add_exactly_the_simulated_process_values() {
        let (_, ideal) = ideal_log(10.0);
        let gm = Process::gauss_markov(1.0 / 300.0, 1e-6, 0.1);
        let axes = vec![
            AxisError {
                id: ChannelId {
                    sensor: Sensor::Gyro,
                    axis: Axis::Z,
                },
                bias: 1e-4,
                model: vec![Process::WhiteNoise { sigma2: 1e-8 }, gm],
            },
            AxisError {
                id: ChannelId {
                    sensor: Sensor::Accel,
                    axis: Axis::X,
                },
                bias: -0.02,
                model: vec![Process::RandomWalk { gamma2: 1e-10 }],
            },
        ];
        let mut noisy = ideal.clone();
        add_model_errors(&mut noisy, &axes, 42).unwrap();
        let n = ideal.len();
        for (clean, dirty) in ideal.channels.iter().zip(&noisy.channels) {
            match axes.iter().find(|a| a.id == clean.id) {
                None => assert_eq!(clean, dirty),
                Some(axis) => {
                    let path = simulate_model(
                        &axis.model,
                        n,
                        42,
                        IMU_ERROR_STREAM_BASE + channel_stream(axis.id),
                    );
                    for ((d, c), x) in dirty.values.iter().zip(&clean.values).zip(&path) {
                        let e = x + axis.bias;
                        assert_eq!(*d, c + e);
                    }
                }
            }
        }
        // Errors are rejected for unknown or repeated channels.
        let mut partial = ideal.clone();
        partial.channels.truncate(3);
        assert_eq!(
            add_model_errors(&mut partial, &axes, 1).unwrap_err(),
            TrajectoryError::UnknownChannel(axes[1].id)
        );
        let twice = vec![axes[0].clone(), axes[0].clone()];
        assert_eq!(
            add_model_errors(&mut noisy, &twice, 1).unwrap_err(),
            TrajectoryError::DuplicateChannel(axes[0].id)
        );
    }

    fn static_log(rate_hz: f64, samples: usize, gravity: bool) -> ImuLog {
        let axes = all_channels()
            .into_iter()
            .enumerate()
            .map(|(i, id)| AxisSpec {
                id,
                bias: 1e-3 * (i as f64 + 1.0),
                model: vec![Process::WhiteNoise { sigma2: 1e-6 }],
            })
            .collect();
        simulate_static(&StaticSpec {
            rate_hz,
            samples,
            seed: 9,
            axes,
            gravity_m_s2: gravity.then_some(9.79),
        })
    }

    #[test]
    fn recorded_errors_are_added_channel_by_channel() {
        let (_, ideal) = ideal_log(10.0);
        let n = ideal.len();
        let recorded = static_log(10.0, n + 500, true);
        let mut demeaned = ideal.clone();
        add_recorded_errors(&mut demeaned, &recorded, RecordedNoise::Demeaned).unwrap();
        let mut raw = ideal.clone();
        add_recorded_errors(&mut raw, &recorded, RecordedNoise::AsRecorded).unwrap();
        for ((clean, dm), rw) in ideal
            .channels
            .iter()
            .zip(&demeaned.channels)
            .zip(&raw.channels)
        {
            let src = &recorded.channel(clean.id).unwrap().values;
            let mean = src.iter().sum::<f64>() / src.len() as f64;
            assert_eq!(dm.values.len(), n);
            for (((d, r), c), x) in dm.values.iter().zip(&rw.values).zip(&clean.values).zip(src) {
                assert_eq!(*d, c + (x - mean));
                assert_eq!(*r, c + x);
            }
        }
        // Rate mismatch, too short, missing channel.
        let mut log = ideal.clone();
        assert!(matches!(
            add_recorded_errors(
                &mut log,
                &static_log(20.0, 2 * n, true),
                RecordedNoise::Demeaned
            ),
            Err(TrajectoryError::RateMismatch { .. })
        ));
        assert!(matches!(
            add_recorded_errors(&mut log, &static_log(10.0, n - 1, true), RecordedNoise::Demeaned),
            Err(TrajectoryError::RecordedTooShort { needed, .. }) if needed == n
        ));
        let mut gyro_only = static_log(10.0, n, false);
        gyro_only.channels.truncate(3);
        assert_eq!(
            add_recorded_errors(&mut log, &gyro_only, RecordedNoise::AsRecorded).unwrap_err(),
            TrajectoryError::MissingRecordedChannel(all_channels()[3])
        );
        assert_eq!(log, ideal, "a failed call leaves the log untouched");
    }

    #[test]
    fn simulate_drive_puts_it_together() {
        let spec = TrajectorySpec::straight_with_turns(0.0, start());
        let sampling = ImuSampling::uniform(20.0);
        let gnss = GnssSpec {
            rate_hz: 1.0,
            sd_ned_m: [1.0, 1.0, 2.0],
            vel_sd_ned_m_s: None,
            lever_arm_b_m: [0.0; 3],
            seed: 5,
        };
        let axes: Vec<AxisError> = all_channels()
            .into_iter()
            .map(|id| AxisError {
                id,
                bias: 0.0,
                model: vec![Process::WhiteNoise { sigma2: 1e-6 }],
            })
            .collect();
        let drive = simulate_drive(
            &spec,
            &sampling,
            ImuErrors::Model {
                axes: &axes,
                seed: 1,
            },
            &gnss,
        )
        .unwrap();
        assert_eq!(drive.truth.len(), 36_001);
        assert_eq!(drive.imu.len(), 36_001);
        assert_eq!(drive.gnss.fixes.len(), 1801);
        assert!(drive.gnss.fixes.iter().all(|f| f.vel_ned_m_s.is_none()));
        let ideal = simulate_drive(&spec, &sampling, ImuErrors::None, &gnss).unwrap();
        assert_eq!(ideal.truth, drive.truth);
        assert_eq!(ideal.gnss, drive.gnss);
        assert_ne!(ideal.imu, drive.imu);
        let recorded = static_log(20.0, 40_000, true);
        let with_recorded = simulate_drive(
            &spec,
            &sampling,
            ImuErrors::Recorded {
                log: &recorded,
                mode: RecordedNoise::Demeaned,
            },
            &gnss,
        )
        .unwrap();
        assert_ne!(with_recorded.imu, ideal.imu);
    }

    #[test]
    fn ideal_signals_are_independent_of_thread_count() {
        let t = preset();
        let sampling = ImuSampling::uniform(10.0);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| t.simulate_ideal(&sampling).unwrap());
        let many = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap()
            .install(|| t.simulate_ideal(&sampling).unwrap());
        assert_eq!(one, many);
    }
}
