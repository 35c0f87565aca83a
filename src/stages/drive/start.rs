//! The start of a drive: the pipeline's initial state, or the automatic one
//! ([`crate::nav::alignment`]) — position from the first GNSS fix (moved from the antenna
//! to the IMU), roll and pitch from accelerometer levelling over the rest at the start, the
//! rest-mean gyro bias less the Earth rate, and the heading from the GNSS velocity once the
//! vehicle moves, carried back to the start through the gyros; no fix inside an outage is
//! used. A `truth` start replaces the state by the reference's, perturbed.

use serde::{Deserialize, Serialize};

use super::DriveError;
use crate::config::pipeline::{StartAttitude, StartSpec, UnitNavSpec};
use crate::nav::alignment::{AlignmentOptions, align};
use crate::nav::ekf::Initialisation;
use crate::nav::mechanization::{ImuIncrement, NavState};
use crate::nav::outage::{OutageWindow, Reference};
use crate::nav::start::{StartSd, perturbed_truth};
use crate::position_log::PositionLog;
use crate::sim::rng;

/// The random stream of a truth start's perturbations ("STRT"), apart from the simulators'
/// channel and GNSS streams of the same seed.
const START_STREAM: u64 = 0x5354_5254;

/// How a drive was started.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StartReport {
    /// Time of the first filter epoch [s].
    pub time_s: f64,
    /// Index of the first increment of the drive's log (the previous increment of the
    /// filter's first step).
    pub first: usize,
    /// `pipeline`, `levelled at rest, …` or `moving …`.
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

/// A drive's start: the initial state and how it was found.
pub(crate) struct Start {
    pub init: Initialisation,
    pub report: StartReport,
}

/// The automatic (or pipeline) start of a drive by the procedure `spec`, from the
/// increments (a known `bias_correction` already removed) and the fixes outside the outage
/// `windows` ([`align`]: levelled at rest with the heading carried back from the first
/// metres, or a moving start); `reference` gives the truth of a `truth` start, whose
/// perturbations are drawn with `seed`.
#[allow(clippy::too_many_arguments)]
pub(super) fn start(
    increments: &[ImuIncrement],
    gnss: &PositionLog,
    reference: &Reference,
    nav: &UnitNavSpec,
    windows: &[OutageWindow],
    spec: StartSpec,
    seed: u64,
) -> Result<Start, DriveError> {
    let drive = DriveError;
    if let Some(i) = &nav.initial {
        let first = increments.partition_point(|x| x.time_s < i.time_s - 1e-9);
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
            report: StartReport {
                time_s: increments[first].time_s,
                first,
                method: "pipeline".into(),
                rest_s: 0.0,
                rpy_deg: i.state.euler_rad().map(f64::to_degrees),
                gyro_bias_rad_s: None,
                levelled_specific_force: None,
            },
        });
    }
    let opts = AlignmentOptions {
        moving_speed_m_s: nav.moving_speed_m_s,
        rest_speed_m_s: nav.rest_speed_m_s,
        ..AlignmentOptions::default()
    };
    let withheld = |t: f64| windows.iter().any(|w| w.contains(t));
    let a = align(increments, &gnss.fixes, &nav.lever_arm_b_m, &opts, withheld)
        .map_err(|e| drive(e.to_string()))?;
    let at_rest = a.gyro_bias_rad_s.is_some();
    let mut init = Initialisation {
        state: a.state,
        pos_sd_ned_m: a.fix_sd_ned_m.unwrap_or(nav.gnss_sd_ned_m),
        vel_sd_ned_m_s: [if at_rest { 0.05 } else { 0.2 }; 3],
        att_sd_rpy_rad: nav.attitude_sd_rad,
        sensor_estimates: None,
        coupling: None,
    };
    let mut method = if at_rest {
        "levelled at rest, heading carried back from the first metres"
    } else {
        "moving (roll and pitch 0)"
    }
    .to_owned();
    let mut levelled = a.levelled_specific_force;
    if spec.attitude == StartAttitude::Truth {
        let truth = truth_at(reference, increments[a.first].time_s)?;
        let stated = StartSd {
            pos_ned_m: init.pos_sd_ned_m,
            vel_ned_m_s: init.vel_sd_ned_m_s,
            att_rpy_rad: nav.attitude_sd_rad,
        };
        init = perturbed_truth(&truth, &stated, &mut rng::stream(seed, START_STREAM));
        method = "the truth perturbed by the stated σ".into();
        levelled = None;
    }
    let gyro_bias = a.gyro_bias_rad_s.filter(|_| spec.remove_rest_gyro_bias);
    let rpy_deg = init.state.euler_rad().map(f64::to_degrees);
    Ok(Start {
        init,
        report: StartReport {
            time_s: increments[a.first].time_s,
            first: a.first,
            method,
            rest_s: a.rest_s,
            rpy_deg,
            gyro_bias_rad_s: gyro_bias,
            levelled_specific_force: levelled,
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
