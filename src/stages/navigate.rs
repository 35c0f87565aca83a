//! The navigation stage: per filter variant, the error-state layout built from a unit's
//! stochastic results (the ACF Gauss–Markov fits, the WIC-selected GMWM fits, explicit
//! processes, or a simulated log's true models); the initialisation of the drive (from the
//! pipeline, or automatic: position from GNSS, roll and pitch from accelerometer levelling at
//! rest, heading from the GNSS velocity once moving); the EKF with the outages withholding
//! GNSS; and the evaluation against the reference. Variants run in parallel.

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::pipeline::{
    EXPLICIT_DT_S, FilterErrors, FilterSpec, NoCorrelationPolicy, SimulatedDrive as DriveConfig,
    UnitNavSpec,
};
use crate::imu_log::{ImuLog, Sensor, Timebase};
use crate::nav::earth::{Geodetic, earth_rate_ned, offset_to_geodetic};
use crate::nav::ekf::{EkfConfig, EkfError, EkfSolution, Initialisation, OutputOptions, run};
use crate::nav::error_model::{CHANNELS, ErrorModel, LayoutOptions};
use crate::nav::mechanization::{ImuIncrement, NavEpoch, NavState, increments_from_log};
use crate::nav::outage::{
    Alignment, EvalOptions, OutageReport, OutageWindow, Reference, SolutionPoint, evaluate,
};
use crate::position_log::{Fix, PositionLog};
use crate::sim::static_log::StaticSpec;
use crate::sim::trajectory::{
    AxisError, GnssSpec, ImuErrors, ImuSampling, RecordedNoise, simulate_drive,
};
use crate::stages::characterise::ChannelResult;
use crate::stages::ingest::mean_std;
use crate::stages::select::ModelSelection;
use crate::stochastic::acf::GmFit;
use crate::stochastic::process::Process;

/// Version of this stage's algorithm; bump when its outputs would change.
pub const VERSION: u32 = 1;

/// GNSS velocity noise σ of simulated drives [m/s] (the fixes carry velocities for the
/// heading initialisation; velocity updates stay optional).
const SIM_GNSS_VEL_SD_M_S: f64 = 0.05;

/// Shortest rest at the start that is levelled [s].
const MIN_REST_S: f64 = 2.0;

/// Heading from the mean GNSS velocity over this long after the vehicle starts moving [s].
const HEADING_WINDOW_S: f64 = 3.0;

/// Why navigation could not run.
#[derive(Debug, thiserror::Error)]
pub enum NavigateError {
    /// The models a variant needs are missing or unusable.
    #[error("filter `{variant}`: {message}")]
    Model { variant: String, message: String },
    /// The drive cannot be simulated, initialised or its windows placed.
    #[error("{0}")]
    Drive(String),
    /// The filter stopped (divergence names the IMU epoch and time).
    #[error("filter `{variant}`: {source}")]
    Filter {
        variant: String,
        #[source]
        source: EkfError,
    },
    /// The evaluation against the reference failed.
    #[error("filter `{variant}`: evaluation: {message}")]
    Evaluation { variant: String, message: String },
}

/// The results of one unit a variant's models come from.
#[derive(Clone, Copy, Debug)]
pub struct ModelSource<'a> {
    pub unit: &'a str,
    pub characterisation: Option<&'a [ChannelResult]>,
    pub selection: Option<&'a ModelSelection>,
    /// The (calibrated) static log.
    pub static_log: Option<&'a ImuLog>,
    /// The spec of a simulated static log (its true models).
    pub simulated: Option<&'a StaticSpec>,
}

/// A variant's layout and how it was obtained.
#[derive(Clone, Debug)]
pub struct VariantModel {
    pub name: String,
    pub model: ErrorModel,
    /// Where the models came from, e.g. `acf of imu2`.
    pub origin: String,
    /// Decisions the user should know of (fallbacks, tentative fits).
    pub notes: Vec<String>,
}

/// Build the layout of `filter` from `src`.
///
/// # Errors
/// A missing result (no ACF fit, no selection, a channel absent) or a layout the catalogue
/// refuses.
pub fn build_model(
    filter: &FilterSpec,
    src: &ModelSource<'_>,
) -> Result<VariantModel, NavigateError> {
    let fail = |message: String| NavigateError::Model {
        variant: filter.name.clone(),
        message,
    };
    let mut notes = Vec::new();
    let mut turn_on: [Option<f64>; 6] = match filter.turn_on_bias_sd {
        Some([g, a]) => std::array::from_fn(|c| Some(if c < 3 { g } else { a })),
        None => [None; 6],
    };
    let (models, dt, kind): ([Vec<Process>; 6], f64, &str) = match &filter.errors {
        FilterErrors::Explicit(m) => ((**m).clone(), EXPLICIT_DT_S, "explicit"),
        FilterErrors::Simulated => {
            let spec = src
                .simulated
                .ok_or_else(|| fail(format!("unit `{}` has no simulated static log", src.unit)))?;
            let models = channel_models(|id| {
                spec.axes
                    .iter()
                    .find(|a| a.id == id)
                    .map(|a| a.model.clone())
                    .ok_or_else(|| fail(format!("the simulation of `{}` has no {id}", src.unit)))
            })?;
            (models, 1.0 / spec.rate_hz, "simulated")
        }
        FilterErrors::Selected => {
            let s = src
                .selection
                .ok_or_else(|| fail(format!("unit `{}` has no model selection", src.unit)))?;
            let models = channel_models(|id| {
                let fit = s
                    .sensor_fit(id)
                    .ok_or_else(|| fail(format!("no selected fit for {id} of `{}`", src.unit)))?;
                // A component the GMWM drove to zero adds nothing the filter could estimate.
                let (kept, zero): (Vec<Process>, Vec<Process>) =
                    fit.processes.iter().partition(|p| !vanishes(p));
                if !zero.is_empty() {
                    notes.push(format!(
                        "{id}: {} component(s) of the selected {} fitted to zero left out",
                        zero.len(),
                        fit.model
                    ));
                }
                Ok(kept)
            })?;
            (models, s.dt_s, "selected")
        }
        FilterErrors::Acf(policy) => {
            let results = src
                .characterisation
                .ok_or_else(|| fail(format!("unit `{}` has no characterisation", src.unit)))?;
            let log = src
                .static_log
                .ok_or_else(|| fail(format!("unit `{}` has no static log", src.unit)))?;
            let mut dt = f64::NAN;
            let models = channel_models(|id| {
                let r = results
                    .iter()
                    .find(|r| r.channel == id)
                    .ok_or_else(|| fail(format!("`{}` has no {id} channel", src.unit)))?;
                let acf = r
                    .acf
                    .as_ref()
                    .ok_or_else(|| fail(format!("no ACF fit for {id} of `{}`", src.unit)))?;
                dt = r.dt_s;
                let c = crate::nav::error_model::channel_index(id);
                let (model, note) = acf_model(&acf.fit, *policy, log, id, &mut turn_on[c]);
                notes.extend(note);
                Ok(model)
            })?;
            (models, dt, "acf")
        }
    };
    let options = LayoutOptions {
        turn_on_bias_sd: turn_on,
        gyro_scale: filter.scale_factor[0],
        accel_scale: filter.scale_factor[1],
    };
    let model = ErrorModel::new(&models, dt, &options).map_err(|e| fail(e.to_string()))?;
    let origin = match &filter.errors {
        FilterErrors::Explicit(_) => "explicit models from the pipeline".to_owned(),
        _ => format!("{kind} models of unit `{}`", src.unit),
    };
    Ok(VariantModel {
        name: filter.name.clone(),
        model,
        origin,
        notes,
    })
}

/// Whether a fitted process is identically zero (its variance or slope estimated as 0).
fn vanishes(p: &Process) -> bool {
    match *p {
        Process::WhiteNoise { sigma2 } | Process::Ar1 { sigma2, .. } => sigma2 == 0.0,
        Process::Quantization { q2 } => q2 == 0.0,
        Process::RandomWalk { gamma2 } => gamma2 == 0.0,
        Process::Drift { omega } => omega == 0.0,
    }
}

/// The six channel models in [`CHANNELS`] order.
fn channel_models(
    mut get: impl FnMut(crate::imu_log::ChannelId) -> Result<Vec<Process>, NavigateError>,
) -> Result<[Vec<Process>; 6], NavigateError> {
    let mut out: [Vec<Process>; 6] = Default::default();
    for (slot, id) in out.iter_mut().zip(CHANNELS) {
        *slot = get(id)?;
    }
    Ok(out)
}

/// The standard model of one channel from its ACF fit: white noise of the lag-0 variance
/// the GM leaves (when positive) plus the GM. Without a usable fit (policy
/// [`NoCorrelationPolicy`]): white noise of the sample variance and a random constant of the
/// sample σ, combined in quadrature with a configured turn-on bias.
fn acf_model(
    fit: &GmFit,
    policy: NoCorrelationPolicy,
    log: &ImuLog,
    id: crate::imu_log::ChannelId,
    turn_on: &mut Option<f64>,
) -> (Vec<Process>, Option<String>) {
    let (estimate, note) = match fit {
        GmFit::Fitted(e) => (Some(e), None),
        GmFit::NoCorrelation {
            reason,
            tentative: Some(e),
        } if policy == NoCorrelationPolicy::Tentative => (
            Some(&**e),
            Some(format!(
                "{id}: ACF found no significant correlation ({reason}); the tentative GM (τ {:.4} s) is used",
                e.correlation_time_s
            )),
        ),
        GmFit::NoCorrelation { reason, .. } => {
            let values = log.channel(id).map_or(&[][..], |c| c.values.as_slice());
            let (_, sd) = mean_std(values);
            let var = sd * sd;
            *turn_on = Some(turn_on.map_or(var, |t| t * t + var).sqrt());
            return (
                vec![Process::WhiteNoise { sigma2: var }],
                Some(format!(
                    "{id}: ACF found no correlation ({reason}); a random-constant bias of the sample σ {:.4e} {} and white noise of the sample variance are used",
                    var.sqrt(),
                    id.sensor.si_unit()
                )),
            );
        }
    };
    let e = estimate.expect("set above");
    let mut model = Vec::new();
    if e.lag0_excess_variance > 0.0 {
        model.push(Process::WhiteNoise {
            sigma2: e.lag0_excess_variance,
        });
    }
    model.push(e.process);
    (model, note)
}

/// The data of one drive.
#[derive(Clone, Debug)]
pub struct DriveData {
    /// Body-frame rates (calibrated and rotated).
    pub imu: ImuLog,
    pub gnss: PositionLog,
    /// The reference the solutions are compared with.
    pub reference: Reference,
    /// How the evaluation aligns solution and reference.
    pub alignment: Alignment,
}

/// Simulate the `[trajectory]` drive with the unit's lever arm and either the recorded
/// static noise of `recorded` (de-meaned) or the models of `models`. The models are carried
/// from the static log's rate to the drive's IMU rate with their physical coefficients
/// preserved ([`Process::resampled`]); a recorded log is used sample by sample and must
/// have the drive's rate.
///
/// # Errors
/// A simulation the trajectory module refuses (rates, a recorded log too short), or a model
/// without a continuous-time form when the rates differ.
pub fn simulated_drive(
    cfg: &DriveConfig,
    lever_arm_b_m: [f64; 3],
    recorded: Option<&ImuLog>,
    models: Option<&StaticSpec>,
) -> Result<(DriveData, Vec<NavEpoch>), NavigateError> {
    let axes: Vec<AxisError> = match models {
        Some(s) => s
            .axes
            .iter()
            .map(|a| {
                Ok(AxisError {
                    id: a.id,
                    bias: a.bias,
                    model: at_rate(&a.model, s.rate_hz, cfg.imu_rate_hz)
                        .map_err(|e| NavigateError::Drive(format!("{} model: {e}", a.id)))?,
                })
            })
            .collect::<Result<_, NavigateError>>()?,
        None => Vec::new(),
    };
    let errors = match recorded {
        Some(log) => ImuErrors::Recorded {
            log,
            mode: RecordedNoise::Demeaned,
        },
        None => ImuErrors::Model {
            axes: &axes,
            seed: cfg.seed,
        },
    };
    let gnss = GnssSpec {
        rate_hz: cfg.gnss_rate_hz,
        sd_ned_m: cfg.gnss_sd_ned_m,
        vel_sd_ned_m_s: Some([SIM_GNSS_VEL_SD_M_S; 3]),
        lever_arm_b_m,
        seed: cfg.seed,
    };
    let d = simulate_drive(
        &cfg.trajectory,
        &ImuSampling::uniform(cfg.imu_rate_hz),
        errors,
        &gnss,
    )
    .map_err(|e| NavigateError::Drive(format!("simulated drive: {e}")))?;
    let reference = Reference::from_truth(&d.truth);
    Ok((
        DriveData {
            imu: d.imu,
            gnss: d.gnss,
            reference,
            alignment: Alignment::ReferenceToSolution,
        },
        d.truth,
    ))
}

/// `model`, per-sample at `from_hz`, per-sample at `to_hz` [Hz]; unchanged when the rates
/// agree (so a model without a continuous-time form still runs at its own rate).
fn at_rate(
    model: &[Process],
    from_hz: f64,
    to_hz: f64,
) -> Result<Vec<Process>, crate::stochastic::process::ContinuousTimeError> {
    if from_hz == to_hz {
        return Ok(model.to_vec());
    }
    model
        .iter()
        .map(|p| p.resampled(1.0 / from_hz, 1.0 / to_hz))
        .collect()
}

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
    /// increments of every variant (when the drive starts at rest).
    pub gyro_bias_rad_s: Option<[f64; 3]>,
}

/// A drive's start: the initial state and where the increments begin.
struct Start {
    init: Initialisation,
    /// Index of the first increment (the previous increment of the first step).
    first: usize,
    report: StartReport,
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

/// The automatic (or pipeline) start of a drive.
fn start(
    imu: &ImuLog,
    increments: &[ImuIncrement],
    gnss: &PositionLog,
    nav: &UnitNavSpec,
) -> Result<Start, NavigateError> {
    let drive = |m: String| NavigateError::Drive(m);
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
    let (t0, first_fix, roll_pitch, vel, method) = if rest_s >= MIN_REST_S {
        // Level over the rest, leaving the last half second before the motion out.
        let lo = imu_index(imu, first_fix.time_s);
        let hi = imu_index(imu, t_move - 0.5).max(lo + 1);
        let f = mean_rates(imu, Sensor::Accel, lo, hi);
        let roll = (-f.y).atan2(-f.z);
        let pitch = f.x.atan2(f.y.hypot(f.z));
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
    let mut gyro_bias = None;
    if rest_s >= MIN_REST_S {
        let lo = imu_index(imu, first_fix.time_s);
        let hi = imu_index(imu, t_move - 0.5).max(lo + 1);
        let w = mean_rates(imu, Sensor::Gyro, lo, hi);
        let earth_b = att.inverse() * earth_rate_ned(pos.lat_rad);
        gyro_bias = Some((w - earth_b).into());
    }
    let vel_sd = if rest_s >= MIN_REST_S { 0.05 } else { 0.2 };
    Ok(Start {
        init: Initialisation {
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
        },
        first,
        report: StartReport {
            time_s: increments[first].time_s,
            method: method.into(),
            rest_s: rest_s.max(0.0),
            rpy_deg: [roll_pitch[0], roll_pitch[1], heading].map(f64::to_degrees),
            gyro_bias_rad_s: gyro_bias,
        },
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

/// The result of one variant on one drive.
#[derive(Clone, Debug)]
pub struct VariantRun {
    pub model: VariantModel,
    pub solution: EkfSolution,
    pub report: OutageReport,
    /// CPU time of the filter run [s].
    pub filter_s: f64,
}

/// All variants on one drive.
#[derive(Clone, Debug)]
pub struct DriveRun {
    pub start: StartReport,
    /// Absolute outage windows [s].
    pub windows: Vec<OutageWindow>,
    pub variants: Vec<VariantRun>,
}

/// Run every variant on a drive, in parallel. `windows` are absolute times; a window
/// starting before the filter's start is an error.
///
/// # Errors
/// See [`NavigateError`]; a divergence names the variant, the IMU epoch and its time.
pub fn navigate(
    drive: &DriveData,
    nav: &UnitNavSpec,
    variants: Vec<VariantModel>,
    windows: &[OutageWindow],
) -> Result<DriveRun, NavigateError> {
    let mut increments = increments_from_log(&drive.imu)
        .map_err(|e| NavigateError::Drive(format!("IMU log: {e}")))?;
    let start = start(&drive.imu, &increments, &drive.gnss, nav)?;
    // The rest-mean gyro bias is removed from every increment, for every variant alike.
    if let Some(b) = start.report.gyro_bias_rad_s {
        let b = Vector3::from(b);
        for inc in &mut increments[start.first..] {
            inc.dtheta_rad -= b * inc.dt_s;
        }
    }
    if let Some(w) = windows.iter().find(|w| w.start_s < start.report.time_s) {
        return Err(NavigateError::Drive(format!(
            "the outage ({} s, {} s] starts before the filter does ({} s)",
            w.start_s, w.end_s, start.report.time_s
        )));
    }
    let config = EkfConfig {
        lever_arm_b_m: nav.lever_arm_b_m,
        default_pos_sd_ned_m: nav.gnss_sd_ned_m,
        velocity_update: nav.velocity_update,
        output: OutputOptions {
            interval_s: 1.0,
            every_epoch_in_outages: true,
            sensor_states: true,
        },
        ..EkfConfig::default()
    };
    let opts = EvalOptions {
        alignment: drive.alignment,
        ..EvalOptions::default()
    };
    let runs = variants
        .into_par_iter()
        .map(|v| {
            let clock = std::time::Instant::now();
            let solution = run(
                &v.model,
                &config,
                &start.init,
                &increments[start.first..],
                &drive.gnss,
                windows,
            )
            .map_err(|source| NavigateError::Filter {
                variant: v.name.clone(),
                source,
            })?;
            let filter_s = clock.elapsed().as_secs_f64();
            let points: Vec<SolutionPoint> =
                solution.epochs.iter().map(SolutionPoint::from).collect();
            let report = evaluate(&points, &drive.reference, windows, &opts).map_err(|e| {
                NavigateError::Evaluation {
                    variant: v.name.clone(),
                    message: e.to_string(),
                }
            })?;
            Ok(VariantRun {
                model: v,
                solution,
                report,
                filter_s,
            })
        })
        .collect::<Result<Vec<_>, NavigateError>>()?;
    Ok(DriveRun {
        start: start.report,
        windows: windows.to_vec(),
        variants: runs,
    })
}
