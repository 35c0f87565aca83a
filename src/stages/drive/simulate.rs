//! Simulated drives: the `[trajectory]` with the unit's lever arm and either the recorded
//! static noise of a unit or the models of a simulated static log.

use super::{DriveData, DriveError};
use crate::config::pipeline::SimulatedDrive as DriveConfig;
use crate::imu_log::ImuLog;
use crate::nav::mechanization::NavEpoch;
use crate::nav::outage::{Alignment, Reference};
use crate::sim::static_log::StaticSpec;
use crate::sim::trajectory::{
    AxisError, GnssSpec, ImuErrors, ImuSampling, RecordedNoise, simulate_drive,
};
use crate::stochastic::process::Process;

/// GNSS velocity noise σ of simulated drives [m/s] (the fixes carry velocities for the
/// heading initialisation; velocity updates stay optional).
const SIM_GNSS_VEL_SD_M_S: f64 = 0.05;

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
) -> Result<(DriveData, Vec<NavEpoch>), DriveError> {
    let axes: Vec<AxisError> = match models {
        Some(s) => s
            .axes
            .iter()
            .map(|a| {
                Ok(AxisError {
                    id: a.id,
                    bias: a.bias,
                    model: at_rate(&a.model, s.rate_hz, cfg.imu_rate_hz)
                        .map_err(|e| DriveError(format!("{} model: {e}", a.id)))?,
                })
            })
            .collect::<Result<_, DriveError>>()?,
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
    .map_err(|e| DriveError(format!("simulated drive: {e}")))?;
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
