//! The start of a drive: the pipeline's initial state, or the automatic one — position from
//! the first GNSS fix (moved from the antenna to the IMU), roll and pitch from accelerometer
//! levelling over the rest at the start, heading from the GNSS velocity once the vehicle
//! moves, and the rest-mean gyro bias less the Earth rate.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::DriveError;
use crate::config::pipeline::{StartAttitude, StartSpec, UnitNavSpec};
use crate::nav::outage::Reference;
use crate::nav::start::{StartSd, level_roll_pitch, perturbed_truth};
use crate::imu_log::{ImuLog, Sensor, Timebase};
use crate::nav::earth::{Geodetic, earth_rate_ned, offset_to_geodetic};
use crate::nav::ekf::Initialisation;
use crate::nav::mechanization::{ImuIncrement, NavState};
use crate::position_log::{Fix, PositionLog};
use crate::sim::rng;

/// Shortest rest at the start that is levelled [s].
const MIN_REST_S: f64 = 2.0;

/// Heading from the mean GNSS velocity over this long after the vehicle starts moving [s].
const HEADING_WINDOW_S: f64 = 3.0;

/// The random stream of a truth start's perturbations ("STRT"), apart from the simulators'
/// channel and GNSS streams of the same seed.
const START_STREAM: u64 = 0x5354_5254;

/// How a drive was started.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StartReport {
    /// Time of the first filter epoch [s].
    pub time_s: f64,
    /// `pipeline`, `levelled at rest` or `moving`.
    pub method: String,
    /// Rest levelled [s] (0 when not at rest).
    pub rest_s: f64,
    /// Roll, pitch, yaw at the start [deg].
    pub rpy_deg: [f64; 3],
    /// Gyro bias from the rest mean less the Earth rate [rad/s], removed from the gyro
    /// increments of every variant (when the drive starts at rest and the start procedure
    /// removes it).
    pub gyro_bias_rad_s: Option<[f64; 3]>,
    /// The mean specific force [m/s², body FRD] roll and pitch were levelled from, when
    /// they were: the filters' P0 carries the tilt–accelerometer-error correlation it makes.
    #[serde(default)]
    pub levelled_specific_force: Option<[f64; 3]>,
}

/// A drive's start: the initial state and where the increments begin.
pub(crate) struct Start {
    pub init: Initialisation,
    /// Index of the first increment (the previous increment of the first step).
    pub first: usize,
    pub report: StartReport,
}

/// The fixes' horizontal speed [m/s]: their velocity, else central position differences.
fn speeds(fixes: &[Fix]) -> Vec<f64> {
    (0..fixes.len())
        .map(|i| match fixes[i].vel_ned_m_s {
            Some(v) => v[0].hypot(v[1]),
            None => {
                let (a, b) = (
                    &fixes[i.saturating_sub(1)],
                    &fixes[(i + 1).min(fixes.len() - 1)],
                );
                let d = crate::nav::earth::ned_offset(
                    &Geodetic::new(a.lat_rad, a.lon_rad, a.height_m),
                    &Geodetic::new(b.lat_rad, b.lon_rad, b.height_m),
                );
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

/// The automatic (or pipeline) start of a drive by the procedure `spec`; `reference` gives
/// the truth of a `truth` start, whose perturbations are drawn with `seed`.
pub(super) fn start(
    imu: &ImuLog,
    increments: &[ImuIncrement],
    gnss: &PositionLog,
    reference: &Reference,
    nav: &UnitNavSpec,
    spec: StartSpec,
    seed: u64,
) -> Result<Start, DriveError> {
    let drive = DriveError;
    let at_or_after = |t: f64| increments.partition_point(|i| i.time_s < t - 1e-9);
    let sd = |f: Option<&Fix>| f.and_then(|f| f.sd_ned_m).unwrap_or(nav.gnss_sd_ned_m);
    if let Some(i) = &nav.initial {
        let first = at_or_after(i.time_s);
        if first >= increments.len() {
            return Err(drive(format!(
                "the initial time {} s is after the IMU log",
                i.time_s
            )));
        }
        return Ok(Start {
            init: Initialisation {
                state: i.state,
                pos_sd_ned_m: nav.gnss_sd_ned_m,
                vel_sd_ned_m_s: [0.1; 3],
                att_sd_rpy_rad: nav.attitude_sd_rad,
                sensor_estimates: None,
                coupling: None,
            },
            first,
            report: StartReport {
                time_s: increments[first].time_s,
                method: "pipeline".into(),
                rest_s: 0.0,
                rpy_deg: i.state.euler_rad().map(f64::to_degrees),
                gyro_bias_rad_s: None,
                levelled_specific_force: None,
            },
        });
    }
    let t_imu0 = increments.first().map_or(f64::NAN, |i| i.time_s);
    let fixes: Vec<Fix> = gnss
        .fixes
        .iter()
        .filter(|f| f.time_s >= t_imu0)
        .cloned()
        .collect();
    let Some(first_fix) = fixes.first() else {
        return Err(drive("no GNSS fix inside the IMU log".into()));
    };
    let v = speeds(&fixes);
    let Some(i_move) = v.iter().position(|&s| s > nav.moving_speed_m_s) else {
        return Err(drive(format!(
            "the vehicle never moves faster than {} m/s: the heading cannot be initialised",
            nav.moving_speed_m_s
        )));
    };
    let t_move = fixes[i_move].time_s;
    // Heading: the mean GNSS velocity over the first seconds of motion, else the
    // displacement from the start to the first fix 10 m away.
    let window: Vec<&Fix> = fixes[i_move..]
        .iter()
        .take_while(|f| f.time_s <= t_move + HEADING_WINDOW_S)
        .collect();
    let heading = if window.iter().all(|f| f.vel_ned_m_s.is_some()) {
        let (n, e) = window.iter().fold((0.0, 0.0), |(n, e), f| {
            let v = f.vel_ned_m_s.expect("checked");
            (n + v[0], e + v[1])
        });
        e.atan2(n)
    } else {
        let p0 = fix_pos(&fixes[i_move.saturating_sub(1)]);
        let far = fixes[i_move..]
            .iter()
            .map(|f| crate::nav::earth::ned_offset(&p0, &fix_pos(f)))
            .find(|d| d.xy().norm() >= 10.0)
            .ok_or_else(|| drive("the vehicle never gets 10 m from its start".into()))?;
        far.y.atan2(far.x)
    };
    let rest_s = t_move - first_fix.time_s;
    let mut levelled = None;
    let (t0, first_fix, roll_pitch, vel, method) = if rest_s >= MIN_REST_S {
        // Level over the rest, leaving the last half second before the motion out.
        let lo = imu_index(imu, first_fix.time_s);
        let hi = imu_index(imu, t_move - 0.5).max(lo + 1);
        let f = mean_rates(imu, Sensor::Accel, lo, hi);
        levelled = Some(f);
        let [roll, pitch] = level_roll_pitch(&f);
        (
            first_fix.time_s,
            first_fix,
            [roll, pitch],
            Vector3::zeros(),
            "levelled at rest",
        )
    } else {
        let f = &fixes[i_move];
        let vel = f.vel_ned_m_s.map_or_else(
            || Vector3::new(heading.cos(), heading.sin(), 0.0) * v[i_move],
            Vector3::from,
        );
        (f.time_s, f, [0.0, 0.0], vel, "moving (roll and pitch 0)")
    };
    let first = at_or_after(t0);
    if first >= increments.len() {
        return Err(drive("the IMU log ends before the first GNSS fix".into()));
    }
    let att = crate::nav::attitude::quat_from_euler(roll_pitch[0], roll_pitch[1], heading);
    // The fix is the antenna's: move it to the IMU.
    let antenna = fix_pos(first_fix);
    let pos = offset_to_geodetic(&antenna, &-(att * Vector3::from(nav.lever_arm_b_m)));
    let vel_sd = if rest_s >= MIN_REST_S { 0.05 } else { 0.2 };
    let mut init = Initialisation {
        state: NavState {
            pos,
            vel_ned_m_s: vel,
            att,
        },
        pos_sd_ned_m: sd(Some(first_fix)),
        vel_sd_ned_m_s: [vel_sd; 3],
        att_sd_rpy_rad: nav.attitude_sd_rad,
        sensor_estimates: None,
        coupling: None,
    };
    let mut method = method.to_owned();
    if spec.attitude == StartAttitude::Truth {
        let truth = truth_at(reference, increments[first].time_s)?;
        let stated = StartSd {
            pos_ned_m: init.pos_sd_ned_m,
            vel_ned_m_s: init.vel_sd_ned_m_s,
            att_rpy_rad: nav.attitude_sd_rad,
        };
        init = perturbed_truth(&truth, &stated, &mut rng::stream(seed, START_STREAM));
        method = "the truth perturbed by the stated σ".into();
        levelled = None;
    }
    let mut gyro_bias = None;
    if spec.remove_rest_gyro_bias && rest_s >= MIN_REST_S {
        let lo = imu_index(imu, first_fix.time_s);
        let hi = imu_index(imu, t_move - 0.5).max(lo + 1);
        let w = mean_rates(imu, Sensor::Gyro, lo, hi);
        let att = init.state.att;
        let earth_b = att.inverse() * earth_rate_ned(init.state.pos.lat_rad);
        gyro_bias = Some((w - earth_b).into());
    }
    let rpy_deg = init.state.euler_rad().map(f64::to_degrees);
    Ok(Start {
        init,
        first,
        report: StartReport {
            time_s: increments[first].time_s,
            method,
            rest_s: rest_s.max(0.0),
            rpy_deg,
            gyro_bias_rad_s: gyro_bias,
            levelled_specific_force: levelled.map(Into::into),
        },
    })
}

/// The reference's state at `t_s` [s]: its epoch nearest in time, the velocity [m/s, NED]
/// from the central difference of its neighbours; the reference must be of the IMU (not an
/// antenna) and carry attitude.
fn truth_at(reference: &Reference, t_s: f64) -> Result<NavState, DriveError> {
    let e = &reference.epochs;
    if reference.point_b_m != [0.0; 3] || e.len() < 3 || e.iter().any(|x| x.att.is_none()) {
        return Err(DriveError(
            "`start.attitude = \"truth\"` needs a reference of the IMU with attitude (a simulated drive, or a reference file with roll, pitch and yaw)".into(),
        ));
    }
    let after = e.partition_point(|x| x.time_s < t_s).min(e.len() - 1);
    let nearest = if after > 0 && t_s - e[after - 1].time_s < e[after].time_s - t_s {
        after - 1
    } else {
        after
    };
    let k = nearest.clamp(1, e.len() - 2);
    let (a, b) = (&e[k - 1], &e[k + 1]);
    let vel = crate::nav::earth::ned_offset(&a.pos, &b.pos) / (b.time_s - a.time_s);
    Ok(NavState {
        pos: e[nearest].pos,
        vel_ned_m_s: vel,
        att: e[nearest].att.expect("checked"),
    })
}

/// Index of the first IMU sample at or after `t_s`.
fn imu_index(imu: &ImuLog, t_s: f64) -> usize {
    match &imu.time {
        Timebase::Uniform { t0_s, dt_s } => {
            (((t_s - t0_s) / dt_s).ceil().max(0.0) as usize).min(imu.len())
        }
        Timebase::Stamped(t) => t.partition_point(|&x| x < t_s),
    }
}

/// Mean body rate of a sensor over samples lo..hi.
fn mean_rates(imu: &ImuLog, sensor: Sensor, lo: usize, hi: usize) -> Vector3<f64> {
    let mut m = Vector3::zeros();
    for c in imu.channels.iter().filter(|c| c.id.sensor == sensor) {
        let s = &c.values[lo.min(c.values.len())..hi.min(c.values.len())];
        m[c.id.axis.index()] = s.iter().sum::<f64>() / s.len().max(1) as f64;
    }
    m
}
