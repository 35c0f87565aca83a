//! The start of a recorded drive from its IMU increments and GNSS fixes: roll and pitch by
//! levelling at rest, a gyro bias from the rest mean, and the heading from the GNSS velocity
//! once the vehicle moves, carried back to the start through the gyros.
//!
//! * Rest: from the first fix inside the IMU log until `rest_margin_s` before the vehicle
//!   pulls away — the first of the consecutive fixes faster than `rest_speed_m_s` that lead
//!   up to the first one faster than `moving_speed_m_s` (isolated fixes above the rest speed
//!   before them are velocity noise) — or before the first withheld fix (fixes inside outages
//!   are never used, so that an evaluation's start does not see the GNSS it withholds). A
//!   speed threshold well below the heading's (`moving_speed_m_s`) matters: a car pulling out
//!   of a parking space turns at 2–10 deg/s before it reaches 1 m/s, and a "rest" that
//!   includes those seconds biases the gyro mean (drive0708: −0.09 instead of −0.17 deg/s
//!   about z).
//! * Levelling: roll = atan2(−f_y, −f_z), pitch = atan2(f_x, √(f_y² + f_z²)) of the mean
//!   specific force over the rest.
//! * Gyro bias: the mean rate over the rest less the Earth rate in the body frame (at the
//!   final attitude).
//! * Heading: a parked vehicle's heading is not observable, and the direction of the first
//!   metres is not the parked heading (the car turns as it pulls away: drive0708's velocity
//!   heading is −13° over the first 3 s above 1 m/s, the parked heading ≈ −4.5°). So the
//!   attitude is propagated from the start with yaw 0 through the bias-compensated
//!   increments (rotation of the body, less the Earth rate's rotation of NED), and for each
//!   fix in the `heading_window_s` after the first one faster than `moving_speed_m_s` the
//!   start heading is ψ_GNSS(t_k) − ψ̃(t_k) (exact for ZYX angles: a yaw rotation applied
//!   first adds to the yaw); the start heading is their circular mean.
//! * Without a rest of at least `min_rest_s`: the start is the first fix faster than
//!   `moving_speed_m_s`, with its velocity, roll and pitch 0 and the heading of the mean
//!   velocity over the window.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::attitude::{euler_from_quat, quat_from_euler, quat_from_rotvec};
use super::earth::{Geodetic, earth_rate_ned, ned_offset, offset_to_geodetic};
use super::mechanization::{ImuIncrement, NavState};
use super::start::level_roll_pitch;
use crate::position_log::Fix;

/// Settings of the start.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignmentOptions {
    /// Speed above which the vehicle is no longer at rest [m/s].
    pub rest_speed_m_s: f64,
    /// Rest left out before the vehicle moves [s].
    pub rest_margin_s: f64,
    /// Shortest rest that is levelled [s].
    pub min_rest_s: f64,
    /// Speed above which the GNSS velocity gives the heading [m/s].
    pub moving_speed_m_s: f64,
    /// The heading is averaged over the fixes this long after the first fast one [s].
    pub heading_window_s: f64,
}

impl Default for AlignmentOptions {
    /// Rest below 0.1 m/s less 0.5 s, at least 2 s; heading from 3 s above 1 m/s.
    fn default() -> Self {
        Self {
            rest_speed_m_s: 0.1,
            rest_margin_s: 0.5,
            min_rest_s: 2.0,
            moving_speed_m_s: 1.0,
            heading_window_s: 3.0,
        }
    }
}

/// How the drive starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    /// Index of the first increment at or after the start time (the previous increment of
    /// the filter's first step).
    pub first: usize,
    /// Time of the start [s] (that of the first fix used).
    pub time_s: f64,
    /// σ north, east, down of the fix the position comes from [m], if it has one.
    pub fix_sd_ned_m: Option<[f64; 3]>,
    /// The IMU state at the start: the fix moved from the antenna (`lever_b_m`) to the IMU.
    pub state: NavState,
    /// Length of the levelled rest [s] (0 when the start is moving).
    pub rest_s: f64,
    /// Gyro bias from the rest mean less the Earth rate [rad/s].
    pub gyro_bias_rad_s: Option<[f64; 3]>,
    /// The mean specific force over the rest [m/s², body FRD] roll and pitch were levelled
    /// from (`None` for a moving start).
    pub levelled_specific_force: Option<[f64; 3]>,
    /// Fixes the heading was averaged over.
    pub heading_fixes: usize,
}

/// Why a drive cannot be started.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AlignmentError {
    #[error("no GNSS fix inside the IMU log")]
    NoFix,
    #[error("the vehicle never moves faster than {0} m/s: the heading cannot be initialised")]
    NeverMoves(f64),
    #[error("the IMU log ends before the first GNSS fix used")]
    ImuTooShort,
    #[error("invalid alignment option: {0}")]
    InvalidOption(String),
}

/// The fixes' horizontal speed [m/s]: their velocity, else central position differences.
pub fn speeds(fixes: &[Fix]) -> Vec<f64> {
    (0..fixes.len())
        .map(|i| match fixes[i].vel_ned_m_s {
            Some(v) => v[0].hypot(v[1]),
            None => {
                let (a, b) = (
                    &fixes[i.saturating_sub(1)],
                    &fixes[(i + 1).min(fixes.len() - 1)],
                );
                let d = ned_offset(&fix_pos(a), &fix_pos(b));
                if b.time_s > a.time_s {
                    d.xy().norm() / (b.time_s - a.time_s)
                } else {
                    0.0
                }
            }
        })
        .collect()
}

fn fix_pos(f: &Fix) -> Geodetic {
    Geodetic::new(f.lat_rad, f.lon_rad, f.height_m)
}

/// The velocity direction of fix `i` [rad from north]: its velocity, else the displacement
/// between its neighbours.
fn course(fixes: &[Fix], i: usize) -> f64 {
    match fixes[i].vel_ned_m_s {
        Some(v) => v[1].atan2(v[0]),
        None => {
            let a = &fixes[i.saturating_sub(1)];
            let b = &fixes[(i + 1).min(fixes.len() - 1)];
            let d = ned_offset(&fix_pos(a), &fix_pos(b));
            d.y.atan2(d.x)
        }
    }
}

/// Circular mean of angles [rad].
fn circular_mean(angles: impl Iterator<Item = f64>) -> f64 {
    let (s, c) = angles.fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    s.atan2(c)
}

/// Mean of the increments lo..hi as rates (gyro, accel) [rad/s, m/s²].
fn mean_rates(increments: &[ImuIncrement], lo: usize, hi: usize) -> (Vector3<f64>, Vector3<f64>) {
    let (mut th, mut dv, mut dt) = (Vector3::zeros(), Vector3::zeros(), 0.0);
    for i in &increments[lo..hi] {
        th += i.dtheta_rad;
        dv += i.dvel_m_s;
        dt += i.dt_s;
    }
    (th / dt, dv / dt)
}

/// The start of a drive (see the module docs) from raw body-frame `increments` and `fixes`
/// (both in increasing time), the antenna at `lever_b_m` in the body frame. Fixes that
/// `withheld` marks (those of the outages) are not used: a start must not see the GNSS an
/// evaluation withholds.
///
/// # Errors
/// [`AlignmentError`].
pub fn align(
    increments: &[ImuIncrement],
    fixes: &[Fix],
    lever_b_m: &[f64; 3],
    opts: &AlignmentOptions,
    withheld: impl Fn(f64) -> bool,
) -> Result<Alignment, AlignmentError> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(opts.rest_speed_m_s)
        && ok(opts.rest_margin_s)
        && ok(opts.min_rest_s)
        && opts.moving_speed_m_s > opts.rest_speed_m_s
        && ok(opts.moving_speed_m_s)
        && ok(opts.heading_window_s))
    {
        return Err(AlignmentError::InvalidOption(format!(
            "{opts:?}: non-negative values with the moving speed above the rest speed"
        )));
    }
    let t_imu0 = increments.first().map_or(f64::INFINITY, |i| i.time_s);
    // The rest cannot outlast the GNSS that shows it: it ends at the first withheld fix.
    let first_withheld = fixes
        .iter()
        .find(|f| f.time_s >= t_imu0 && withheld(f.time_s))
        .map_or(f64::INFINITY, |f| f.time_s);
    let fixes: Vec<Fix> = fixes
        .iter()
        .filter(|f| f.time_s >= t_imu0 && !withheld(f.time_s))
        .cloned()
        .collect();
    let fixes = fixes.as_slice();
    if fixes.is_empty() {
        return Err(AlignmentError::NoFix);
    }
    let v = speeds(fixes);
    let i_move = v
        .iter()
        .position(|&s| s > opts.moving_speed_m_s)
        .ok_or(AlignmentError::NeverMoves(opts.moving_speed_m_s))?;
    // The run of fixes faster than the rest speed that leads into the motion: isolated
    // fixes above it before that are velocity noise (σ 0.05 m/s per axis exceeds 0.1 m/s
    // horizontally on 14 % of the fixes of a parked vehicle).
    let i_rest_end = (0..i_move)
        .rev()
        .take_while(|&k| v[k] > opts.rest_speed_m_s)
        .last()
        .unwrap_or(i_move);
    let t_move = fixes[i_move].time_s;
    let window: Vec<usize> = (i_move..fixes.len())
        .take_while(|&k| fixes[k].time_s <= t_move + opts.heading_window_s)
        .collect();
    let at_or_after = |t: f64| increments.partition_point(|i| i.time_s < t - 1e-9);
    let rest_end = fixes[i_rest_end].time_s.min(first_withheld) - opts.rest_margin_s;
    let rest_s = rest_end - fixes[0].time_s;
    if rest_s < opts.min_rest_s {
        // Moving start at the first fast fix.
        let f = &fixes[i_move];
        let heading = circular_mean(window.iter().map(|&k| course(fixes, k)));
        let vel = f.vel_ned_m_s.map_or_else(
            || Vector3::new(heading.cos(), heading.sin(), 0.0) * v[i_move],
            Vector3::from,
        );
        let first = at_or_after(f.time_s);
        if first >= increments.len() {
            return Err(AlignmentError::ImuTooShort);
        }
        let att = quat_from_euler(0.0, 0.0, heading);
        return Ok(Alignment {
            first,
            time_s: f.time_s,
            fix_sd_ned_m: f.sd_ned_m,
            state: at_imu(f, vel, att, lever_b_m),
            rest_s: 0.0,
            gyro_bias_rad_s: None,
            levelled_specific_force: None,
            heading_fixes: window.len(),
        });
    }
    let first = at_or_after(fixes[0].time_s);
    let rest_hi = at_or_after(rest_end).max(first + 1);
    if rest_hi > increments.len() {
        return Err(AlignmentError::ImuTooShort);
    }
    let (w_mean, f_mean) = mean_rates(increments, first, rest_hi);
    let [roll, pitch] = level_roll_pitch(&f_mean);
    let lat = fixes[0].lat_rad;
    let w_ie = earth_rate_ned(lat);
    // Heading, twice: the Earth-rate part of the bias depends on it (by < 15 deg/h).
    let mut heading = circular_mean(window.iter().map(|&k| course(fixes, k)));
    let mut bias = Vector3::zeros();
    for _ in 0..2 {
        let att0 = quat_from_euler(roll, pitch, heading);
        bias = w_mean - att0.inverse() * w_ie;
        heading =
            carried_back_heading(increments, first, fixes, &window, roll, pitch, &bias, &w_ie);
    }
    let att = quat_from_euler(roll, pitch, heading);
    Ok(Alignment {
        first,
        time_s: fixes[0].time_s,
        fix_sd_ned_m: fixes[0].sd_ned_m,
        state: at_imu(&fixes[0], Vector3::zeros(), att, lever_b_m),
        rest_s,
        gyro_bias_rad_s: Some(bias.into()),
        levelled_specific_force: Some(f_mean.into()),
        heading_fixes: window.len(),
    })
}

/// The start heading from the window's GNSS courses, each less the yaw the gyros turned
/// between the start and its fix (module docs).
#[allow(clippy::too_many_arguments)]
fn carried_back_heading(
    increments: &[ImuIncrement],
    first: usize,
    fixes: &[Fix],
    window: &[usize],
    roll: f64,
    pitch: f64,
    bias: &Vector3<f64>,
    w_ie: &Vector3<f64>,
) -> f64 {
    let mut q: UnitQuaternion<f64> = quat_from_euler(roll, pitch, 0.0);
    let mut i = first + 1;
    let mut offsets = Vec::with_capacity(window.len());
    for &k in window {
        let t = fixes[k].time_s;
        while i < increments.len() && increments[i].time_s <= t {
            let inc = &increments[i];
            let body = quat_from_rotvec(&(inc.dtheta_rad - bias * inc.dt_s));
            let nav = quat_from_rotvec(&(-w_ie * inc.dt_s));
            q = nav * q * body;
            i += 1;
        }
        offsets.push(course(fixes, k) - euler_from_quat(&q)[2]);
    }
    circular_mean(offsets.into_iter())
}

/// The IMU state for antenna fix `f`, velocity `vel` and attitude `att`.
fn at_imu(f: &Fix, vel: Vector3<f64>, att: UnitQuaternion<f64>, lever_b_m: &[f64; 3]) -> NavState {
    NavState {
        pos: offset_to_geodetic(&fix_pos(f), &-(att * Vector3::from(*lever_b_m))),
        vel_ned_m_s: vel,
        att,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::error_model::CHANNELS;
    use crate::nav::mechanization::increments_from_log;
    use crate::sim::trajectory::{
        AxisError, GnssSpec, ImuErrors, ImuSampling, Segment, TrajectorySpec, simulate_drive,
    };

    /// A drive parked for 30 s at heading 20°, pulling away to 1.2 m/s in 2 s and turning
    /// right by 90° over the next 6 s: the mean velocity heading of the first 3 s above 1 m/s
    /// is far from the parked heading; the carried-back heading is not. A gyro bias of
    /// (0.01, −0.02, −0.17) deg/s is in the data.
    #[test]
    fn the_parked_heading_is_carried_back_from_the_first_metres() {
        let deg = |d: f64| d.to_radians();
        let spec = TrajectorySpec {
            start_time_s: 1000.0,
            start: Geodetic::from_degrees(40.1, -105.1, 1600.0),
            initial_heading_rad: deg(20.0),
            initial_speed_m_s: 0.0,
            segments: vec![
                Segment::Stop { duration_s: 30.0 },
                Segment::Speed {
                    duration_s: 2.0,
                    to_speed_m_s: 1.2,
                },
                Segment::Turn {
                    duration_s: 6.0,
                    angle_rad: deg(90.0),
                },
                Segment::Cruise { duration_s: 10.0 },
            ],
            ramp_s: 0.5,
            pitch_per_accel_rad: 0.0,
            roll_per_lateral_accel_rad: 0.0,
        };
        let gnss = GnssSpec {
            rate_hz: 4.0,
            sd_ned_m: [0.01, 0.01, 0.02],
            vel_sd_ned_m_s: Some([0.01; 3]),
            lever_arm_b_m: [0.0, -0.05, 0.0],
            seed: 3,
        };
        let bias = [deg(0.01), deg(-0.02), deg(-0.17)];
        let axes: Vec<AxisError> = CHANNELS
            .iter()
            .enumerate()
            .map(|(c, id)| AxisError {
                id: *id,
                bias: if c < 3 { bias[c] } else { 0.0 },
                model: Vec::new(),
            })
            .collect();
        let d = simulate_drive(
            &spec,
            &ImuSampling::uniform(100.0),
            ImuErrors::Model {
                axes: &axes,
                seed: 1,
            },
            &gnss,
        )
        .unwrap();
        let inc = increments_from_log(&d.imu).unwrap();
        let opts = AlignmentOptions::default();
        let a = align(&inc, &d.gnss.fixes, &[0.0, -0.05, 0.0], &opts, |_| false).unwrap();
        let [roll, pitch, yaw] = a.state.euler_rad();
        assert!(a.rest_s > 29.0 && a.rest_s <= 30.25, "{}", a.rest_s);
        assert!(
            (yaw.to_degrees() - 20.0).abs() < 0.2,
            "yaw {}",
            yaw.to_degrees()
        );
        assert!(roll.abs() < 1e-3 && pitch.abs() < 1e-3, "{roll} {pitch}");
        let b = a.gyro_bias_rad_s.unwrap();
        for i in 0..3 {
            assert!((b[i] - bias[i]).abs() < deg(1e-3), "bias {i}: {b:?}");
        }
        // The plain mean velocity heading over the same window is off by tens of degrees.
        let fixes = &d.gnss.fixes;
        let v = speeds(fixes);
        let i = v.iter().position(|&s| s > 1.0).unwrap();
        let naive = circular_mean(
            (i..fixes.len())
                .take_while(|&k| fixes[k].time_s <= fixes[i].time_s + 3.0)
                .map(|k| course(fixes, k)),
        );
        assert!(
            (naive.to_degrees() - 20.0).abs() > 15.0,
            "{}",
            naive.to_degrees()
        );
        // With the GNSS of the pull-away withheld (an outage from 29 s to 45 s), the rest
        // ends before it and the heading comes from the fixes after it, carried back over
        // the turn: as good.
        let outage = |t: f64| t > 1029.0 && t <= 1045.0;
        let b = align(&inc, &d.gnss.fixes, &[0.0, -0.05, 0.0], &opts, outage).unwrap();
        assert!(b.heading_fixes > 10 && b.rest_s <= 29.0, "{b:?}");
        let yaw = b.state.euler_rad()[2].to_degrees();
        assert!((yaw - 20.0).abs() < 0.2, "yaw {yaw}");
        // GNSS velocity noise of σ 0.05 m/s per axis (a simulated drive's): 14 % of the
        // parked fixes exceed the 0.1 m/s rest speed, and the rest still lasts until the
        // car pulls away.
        let noisy = simulate_drive(
            &spec,
            &ImuSampling::uniform(100.0),
            ImuErrors::Model {
                axes: &axes,
                seed: 1,
            },
            &GnssSpec {
                vel_sd_ned_m_s: Some([0.05; 3]),
                ..gnss
            },
        )
        .unwrap();
        let v = speeds(&noisy.gnss.fixes);
        assert!(v[..100].iter().filter(|s| **s > 0.1).count() > 3);
        let c = align(&inc, &noisy.gnss.fixes, &[0.0, -0.05, 0.0], &opts, |_| {
            false
        })
        .unwrap();
        assert!(c.rest_s > 28.0 && c.rest_s <= 30.25, "{}", c.rest_s);
    }
}
