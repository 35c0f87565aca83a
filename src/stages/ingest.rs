//! The ingest stage `ingest/<unit>/<role>`: one source declaration → an SI log (read from a
//! file or simulated, with a simulated unit's deterministic errors, calibrated when the
//! pipeline asks) plus what the checks found, summarised per channel. The log itself is the
//! stage's cached data, so later stages read it from the cache instead of parsing the file
//! again (a warm run reads no log at all).

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use crate::config::pipeline::{DeclaredUnit, ImuSource, UnitSpec};
use crate::engine::{Outputs, Resources};
use crate::imu_log::{ImuLog, Sensor};
use crate::io::error::IoError;
use crate::io::imu::{IngestReport, read_imu};
use crate::io::position::read_positions;
use crate::position_log::PositionLog;
use crate::sim::static_log::simulate_static;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "ingest";

/// Version of this stage's algorithm; bump when its outputs would change (2: the log is
/// cached as the stage's data; 3: the plausible-range check and its counts).
pub(super) const VERSION: u32 = 3;

/// What a cluster job of this kind asks for by default (a long log held in memory).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 4096,
    time_min: 15,
};

/// The name of the cached log among the stage's data.
const LOG: &str = "log";

/// One IMU source after ingestion (the stage's result for a static or dynamic log).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImuSourceSummary {
    /// `static` or `dynamic`.
    pub role: String,
    /// The file, or `simulated (seed N)`.
    pub origin: String,
    pub samples: usize,
    /// Nominal rate [Hz].
    pub rate_hz: f64,
    pub duration_s: f64,
    /// What the file checks found and repaired (absent for simulated logs).
    pub checks: Option<IngestReport>,
    pub channels: Vec<ChannelStats>,
    /// Whether the unit's calibration corrected this log.
    pub calibrated: bool,
    /// Text table of the characterisation (static logs), also in the unit's artefacts.
    #[serde(skip)]
    pub characterisation_text: Option<String>,
}

/// The IMU source of `role` (static or dynamic) of unit `u`.
fn imu_source(u: &UnitSpec, role: Role) -> Option<&ImuSource> {
    match role {
        Role::Static => u.static_log.as_ref(),
        Role::Dynamic => u.dynamic.as_ref(),
        Role::Gnss | Role::Reference => None,
    }
}

/// The position source of `role` (GNSS or reference) of unit `u`.
fn position_source(u: &UnitSpec, role: Role) -> Option<&crate::io::position::PositionFileSpec> {
    match role {
        Role::Gnss => u.gnss.as_ref(),
        Role::Reference => u.reference.as_ref(),
        Role::Static | Role::Dynamic => None,
    }
}

/// Plan `ingest/<unit>/<role>` for every source the unit declares; an IMU log the unit's
/// calibration corrects (or whose simulation carries the simulated calibration errors) reads
/// `calibrate/<unit>`.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let Scope::Unit(u) = scope else { return };
    let calibrate = StageId::Calibrate { unit: u.id.clone() };
    for role in [Role::Static, Role::Dynamic] {
        let Some(source) = imu_source(u, role) else {
            continue;
        };
        let simulated_errors =
            matches!(source, ImuSource::Simulated(_)) && u.simulated_calibration().is_some();
        let applied = simulated_errors || u.calibrates(role == Role::Static);
        let reads = if applied {
            std::slice::from_ref(&calibrate)
        } else {
            &[]
        };
        let files = b.p.unit_files(&u.id, role.name());
        b.push(
            super::ingest_id(&u.id, role),
            (NAME, VERSION),
            reads,
            json!({ "source": source, "calibrated": applied }),
            files,
        );
    }
    for role in [Role::Gnss, Role::Reference] {
        if let Some(spec) = position_source(u, role) {
            let files = b.p.unit_files(&u.id, role.name());
            b.push(
                super::ingest_id(&u.id, role),
                (NAME, VERSION),
                &[],
                json!({ "source": spec }),
                files,
            );
        }
    }
}

/// `ingest/<unit>/<role>`: read (or simulate) and check one source; the result is its
/// summary, the log is the stage's data.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str, role: &Role) -> Result<Outputs, StageError> {
    let u = ctx.p.unit(unit);
    if let Some(spec) = position_source(u, *role) {
        let (log, report) = read_positions(spec)?;
        let mut out = Outputs::new(&report);
        out.data(LOG, &log);
        return Ok(out);
    }
    let source = imu_source(u, *role).expect("planned for declared sources");
    tracing::info!(unit, role = role.name(), "ingesting");
    let (mut log, checks) = load_imu(source)?;
    // A simulated log of a unit whose calibration run is simulated too has that unit's
    // deterministic errors (the calibration then removes them).
    if let (ImuSource::Simulated(_), Some(run)) = (source, u.simulated_calibration()) {
        run.accel.distort(Sensor::Accel, &mut log);
        run.gyro.distort(Sensor::Gyro, &mut log);
    }
    let calibrated = u.calibrates(*role == Role::Static);
    if calibrated {
        let result = ctx.result(&StageId::Calibrate {
            unit: unit.to_owned(),
        })?;
        log = super::calibrate::apply(&result, &log)
            .map_err(|e| StageError::analysis(format_args!("unit `{unit}`: calibration"), e))?;
    }
    let (origin, channels) = match source {
        ImuSource::File {
            spec,
            gyro_unit,
            accel_unit,
        } => (
            spec.path.display().to_string(),
            channel_stats(&log, gyro_unit.as_ref(), accel_unit.as_ref()),
        ),
        ImuSource::Simulated(spec) => (
            format!("simulated (seed {})", spec.seed),
            channel_stats(&log, None, None),
        ),
    };
    for (c, stats) in log.channels.iter().zip(&channels) {
        super::finite::check(
            &stats.channel,
            c.id.sensor,
            &c.values,
            log.dt_s,
            [
                ("mean".to_owned(), &stats.mean_si),
                ("standard deviation".to_owned(), &stats.std_si),
            ],
        )
        .map_err(|e| StageError::analysis(format_args!("unit `{unit}`, {} log", role.name()), e))?;
    }
    let mut out = Outputs::new(&ImuSourceSummary {
        role: role.name().to_owned(),
        origin,
        samples: log.len(),
        rate_hz: 1.0 / log.dt_s,
        duration_s: log.duration_s(),
        checks,
        channels,
        calibrated,
        characterisation_text: None,
    });
    out.data(LOG, &log);
    Ok(out)
}

/// The ingested (calibrated) IMU log of `role` of unit `unit`, from the cache.
pub(super) fn imu_log(ctx: &Ctx<'_>, unit: &str, role: Role) -> Result<ImuLog, StageError> {
    Ok(ctx.data(&super::ingest_id(unit, role), LOG)?)
}

/// The ingested position log of `role` (GNSS or reference) of unit `unit`, if it has one.
pub(super) fn positions(
    ctx: &Ctx<'_>,
    unit: &str,
    role: Role,
) -> Result<Option<PositionLog>, StageError> {
    let id = super::ingest_id(unit, role);
    if !ctx.planned(&id) {
        return Ok(None);
    }
    Ok(Some(ctx.data(&id, LOG)?))
}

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
