//! The drive stage `drive/<unit>`: a drive's data (the unit's recorded dynamic log with its
//! GNSS and reference, or the simulated `[trajectory]`), the IMU increments (a known
//! `bias_correction` removed), the standstills the detector finds in them (for the ZUPT;
//! written to `<unit>/standstill.csv`), and per outage set its absolute windows and its
//! start (initial state, levelling, heading, rest gyro bias; the start sees no fix of the
//! set's outages) — computed once and shared by every filter variant of the drive
//! (`navigate/<unit>/<filter>`), so changing a filter re-runs no simulation.

mod simulate;
mod start;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use crate::config::pipeline::{
    DriveSource, DriveSpec, ImuSource, NavigationSpec, OutagePlan, StartSpec, UnitNavSpec, UnitSpec,
};
use crate::engine::{Outputs, Resources};
use crate::imu_log::{ImuLog, Timebase};
use crate::io::artefact::{CsvTable, num};
use crate::nav::constraints::{StandstillInterval, detect_standstill};
use crate::nav::earth::Geodetic;
use crate::nav::ekf::Initialisation;
use crate::nav::mechanization::{ImuIncrement, increments_from_log};
use crate::nav::outage::{Alignment, OutageWindow, RefEpoch, Reference, absolute_windows};
use crate::position_log::{Fix, PositionLog};
pub use simulate::simulated_drive;
pub use start::StartReport;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "drive";

/// Version of this stage's algorithm; bump when its outputs would change (2: outage sets,
/// the alignment that carries the heading back, standstills, raw increments).
pub(super) const VERSION: u32 = 2;

/// What a cluster job of this kind asks for by default (a simulated drive of 360k epochs in about a second).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 4096,
    time_min: 30,
};

/// Names of the stage's data.
const INCREMENTS: &str = "increments";
const GNSS: &str = "gnss";
const REFERENCE: &str = "reference";

/// Why a drive cannot be simulated, initialised or its windows placed.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DriveError(pub String);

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

/// A drive ready for its filters: the start and the increments from it.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub init: Initialisation,
    pub report: StartReport,
    /// The IMU increments from the first filter epoch on, the rest-mean gyro bias removed
    /// (for every variant alike) when the drive starts at rest.
    pub increments: Vec<ImuIncrement>,
    /// The standstills of the drive ([`standstills`]), for the ZUPT of the variants that
    /// apply it.
    pub standstill: Vec<StandstillInterval>,
}

/// The IMU increments of a drive's log with the unit's known `bias_correction` removed
/// from every axis.
///
/// # Errors
/// [`DriveError`] when the log has no increments.
pub fn raw_increments(data: &DriveData, nav: &UnitNavSpec) -> Result<Vec<ImuIncrement>, DriveError> {
    let mut increments =
        increments_from_log(&data.imu).map_err(|e| DriveError(format!("IMU log: {e}")))?;
    if let Some([g, a]) = nav.bias_correction {
        for inc in &mut increments {
            inc.dtheta_rad -= nalgebra::Vector3::repeat(g * inc.dt_s);
            inc.dvel_m_s -= nalgebra::Vector3::repeat(a * inc.dt_s);
        }
    }
    Ok(increments)
}

/// The standstills the unit's detector (`[unit.nav] standstill`) finds in `increments`.
///
/// # Errors
/// [`DriveError`] for detector settings out of range.
pub fn standstills(
    increments: &[ImuIncrement],
    nav: &UnitNavSpec,
) -> Result<Vec<StandstillInterval>, DriveError> {
    detect_standstill(increments, &nav.standstill).map_err(|e| DriveError(e.to_string()))
}

/// Start a drive by the procedure `start` (the perturbations of a truth start drawn with
/// `seed`) from its raw increments, using no fix inside `windows`; an outage starting
/// before the filter does is an error.
///
/// # Errors
/// [`DriveError`] when the start cannot be found or a window starts too early.
pub fn start_drive(
    data: &DriveData,
    increments: &[ImuIncrement],
    nav: &UnitNavSpec,
    windows: &[OutageWindow],
    start: StartSpec,
    seed: u64,
) -> Result<(Initialisation, StartReport), DriveError> {
    let s = start::start(
        increments,
        &data.gnss,
        &data.reference,
        nav,
        windows,
        start,
        seed,
    )?;
    if let Some(w) = windows.iter().find(|w| w.start_s < s.report.time_s) {
        return Err(DriveError(format!(
            "the outage ({} s, {} s] starts before the filter does ({} s)",
            w.start_s, w.end_s, s.report.time_s
        )));
    }
    Ok((s.init, s.report))
}

/// The increments a start's filters run on: from its first one, its gyro bias (if it
/// removes one) taken out.
pub fn from_start(increments: &[ImuIncrement], start: &StartReport) -> Vec<ImuIncrement> {
    let mut out = increments[start.first..].to_vec();
    if let Some(b) = start.gyro_bias_rad_s {
        let b = nalgebra::Vector3::from(b);
        for inc in &mut out {
            inc.dtheta_rad -= b * inc.dt_s;
        }
    }
    out
}

/// Start a drive for the outage `windows` ([`raw_increments`], [`standstills`],
/// [`start_drive`], [`from_start`]).
///
/// # Errors
/// As those.
pub fn prepare(
    data: &DriveData,
    nav: &UnitNavSpec,
    windows: &[OutageWindow],
    start: StartSpec,
    seed: u64,
) -> Result<Prepared, DriveError> {
    let increments = raw_increments(data, nav)?;
    let standstill = standstills(&increments, nav)?;
    let (init, report) = start_drive(data, &increments, nav, windows, start, seed)?;
    Ok(Prepared {
        increments: from_start(&increments, &report),
        init,
        report,
        standstill,
    })
}

/// One outage set of a drive, started for it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveSet {
    /// The set's id (`outages` for the single set of `[outages]`).
    pub id: String,
    pub title: Option<String>,
    /// Absolute outage windows [s].
    pub windows: Vec<OutageWindow>,
    pub init: Initialisation,
    pub start: StartReport,
}

/// The stage's result: everything of the drive but its long series (which are its data).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Drive {
    /// `recorded`, `simulated with the recorded noise of <unit>` or `simulated from models`.
    pub source: String,
    /// Every outage set, the primary one first, each with its start.
    pub sets: Vec<DriveSet>,
    pub alignment: Alignment,
    /// The standstills the detector found in the whole log.
    pub standstill: Vec<StandstillInterval>,
}

/// A drive as the filters read it.
pub(super) struct Loaded {
    pub drive: Drive,
    /// The raw increments of the whole log ([`raw_increments`]; see [`from_start`]).
    pub increments: Vec<ImuIncrement>,
    pub gnss: PositionLog,
    pub reference: Reference,
}

/// The drive of unit `unit`, from the cache.
pub(super) fn load(ctx: &Ctx<'_>, unit: &str) -> Result<Loaded, StageError> {
    let id = StageId::Drive {
        drive: unit.to_owned(),
    };
    let increments: IncrementColumns = ctx.data(&id, INCREMENTS)?;
    let reference: ReferenceColumns = ctx.data(&id, REFERENCE)?;
    Ok(Loaded {
        drive: ctx.result(&id)?,
        increments: increments.into(),
        gnss: ctx.data(&id, GNSS)?,
        reference: reference.into(),
    })
}

/// What drive `d` reads and the parameters its data depend on: a recorded drive its unit's
/// dynamic, GNSS and reference ingests; a simulation with recorded noise the noise unit's
/// static ingest; a simulation from models the models.
pub(super) fn inputs(
    p: &crate::config::Pipeline,
    nav: &NavigationSpec,
    d: &DriveSpec,
) -> (Vec<StageId>, serde_json::Value) {
    let unit = p.units.iter().find(|u| u.id == d.unit);
    let mut params = json!({
        "drive": d.unit,
        "nav": unit.map(|u| &u.nav),
        "outages": nav.outage_sets,
        "convergence_s": nav.convergence_s,
    });
    let reads: Vec<StageId> = match &d.source {
        DriveSource::Recorded => [Role::Dynamic, Role::Gnss, Role::Reference]
            .into_iter()
            .map(|role| super::ingest_id(&d.unit, role))
            .collect(),
        DriveSource::SimulatedRecordedNoise { noise_unit } => {
            params["trajectory"] = json!(nav.simulated);
            params["noise_from"] = json!(noise_unit);
            vec![super::ingest_id(noise_unit, Role::Static)]
        }
        DriveSource::SimulatedModelNoise => {
            params["trajectory"] = json!(nav.simulated);
            params["noise_models"] = simulated_models(unit);
            Vec::new()
        }
    };
    (reads, params)
}

/// Plan `drive/<unit>` for every drive (see [`inputs`]).
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Pipeline, Some(nav)) = (scope, &b.p.navigation) else {
        return;
    };
    for d in &nav.drives {
        let (reads, params) = inputs(b.p, nav, d);
        b.push(
            StageId::Drive {
                drive: d.unit.clone(),
            },
            (NAME, VERSION),
            &reads,
            params,
            Vec::new(),
        );
    }
}

/// What of a unit's simulated static log a drive or filter built from its models depends
/// on: the rate and the channels' models and biases (not its seed or length), for keys.
pub(super) fn simulated_models(
    unit: Option<&UnitSpec>,
) -> serde_json::Value {
    match unit.and_then(|u| u.static_log.as_ref()) {
        Some(ImuSource::Simulated(s)) => json!({ "rate_hz": s.rate_hz, "axes": s.axes }),
        other => json!(other),
    }
}

/// `drive/<unit>`: the drive's data, start, increments and outage windows.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str) -> Result<Outputs, StageError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let d = nav
        .drives
        .iter()
        .find(|d| d.unit == unit)
        .expect("a planned drive");
    let fail = |e: DriveError| StageError::analysis(format_args!("drive `{unit}`"), e);
    let (data, source) = drive_data(ctx, nav, d)?;
    let u = ctx.p.unit(unit);
    let (start, seed) = start_of(u, d, nav);
    let increments = raw_increments(&data, &u.nav).map_err(fail)?;
    let standstill = standstills(&increments, &u.nav).map_err(fail)?;
    let mut sets = Vec::new();
    for set in &nav.outage_sets {
        let windows = plan_windows(&data, &set.plan, nav.convergence_s)
            .map_err(|e| fail(DriveError(format!("outages `{}`: {e}", set.id))))?;
        let (init, report) =
            start_drive(&data, &increments, &u.nav, &windows, start, seed).map_err(fail)?;
        sets.push(DriveSet {
            id: set.id.clone(),
            title: set.title.clone(),
            windows,
            init,
            start: report,
        });
    }
    let table = standstill_table(&standstill);
    let mut out = Outputs::new(&Drive {
        source,
        sets,
        alignment: data.alignment,
        standstill,
    });
    out.data(INCREMENTS, &IncrementColumns::from(&increments[..]));
    out.data(GNSS, &data.gnss);
    out.data(REFERENCE, &ReferenceColumns::from(&data.reference));
    out.file(
        format!("{unit}/standstill.csv"),
        table.to_text().into_bytes(),
    );
    Ok(out)
}

/// The detected standstills: start, end and duration [s].
fn standstill_table(intervals: &[StandstillInterval]) -> CsvTable {
    let mut t = CsvTable::new(&["start_s", "end_s", "duration_s"]);
    for i in intervals {
        t.push(vec![num(i.start_s), num(i.end_s), num(i.duration_s())]);
    }
    t
}

/// The start procedure of drive `d` (the unit's, else the default of its kind) and the seed
/// of its perturbations (the trajectory's for a simulated drive).
pub(super) fn start_of(u: &UnitSpec, d: &DriveSpec, nav: &NavigationSpec) -> (StartSpec, u64) {
    let simulated = d.source != DriveSource::Recorded;
    let seed = match (simulated, &nav.simulated) {
        (true, Some(cfg)) => cfg.seed,
        _ => 0,
    };
    (
        u.nav.start.unwrap_or(StartSpec::default_for(simulated)),
        seed,
    )
}

/// The data of drive `d` and how it was obtained: recorded (its ingested logs) or
/// simulated (from a unit's recorded static noise or its static models).
fn drive_data(
    ctx: &Ctx<'_>,
    nav: &NavigationSpec,
    d: &DriveSpec,
) -> Result<(DriveData, String), StageError> {
    let spec = ctx.p.unit(&d.unit);
    let missing = |what: &str| {
        StageError::analysis(
            format_args!("drive `{}`", d.unit),
            format_args!("no {what} log"),
        )
    };
    let fail = |e: DriveError| StageError::analysis(format_args!("drive `{}`", d.unit), e);
    match &d.source {
        DriveSource::Recorded => {
            let mut gnss = super::ingest::positions(ctx, &d.unit, Role::Gnss)?
                .ok_or_else(|| missing("GNSS"))?;
            if spec.nav.gnss_sd_from_config {
                // `gnss_sigma_source = "config"`: every fix takes `gnss_sigma_m`.
                gnss.fixes = gnss
                    .fixes
                    .into_iter()
                    .map(|f| Fix { sd_ned_m: None, ..f })
                    .collect();
            }
            // A reference with attitude is a truth trajectory of the IMU; one without is an
            // antenna track (the reference point is the lever arm); none: the GNSS itself.
            let reference = match super::ingest::positions(ctx, &d.unit, Role::Reference)? {
                Some(r) if r.fixes.iter().all(|f| f.attitude_rad.is_some()) => {
                    Reference::from_fixes(&r, [0.0; 3])
                }
                Some(r) => Reference::from_fixes(&r, spec.nav.lever_arm_b_m),
                None => Reference::from_fixes(&gnss, spec.nav.lever_arm_b_m),
            };
            if spec.dynamic.is_none() {
                return Err(missing("dynamic IMU"));
            }
            let imu = super::ingest::imu_log(ctx, &d.unit, Role::Dynamic)?;
            let data = DriveData {
                imu,
                gnss,
                reference,
                alignment: Alignment::SolutionToReference,
            };
            Ok((data, "recorded".to_owned()))
        }
        DriveSource::SimulatedRecordedNoise { noise_unit } => {
            if ctx.p.unit(noise_unit).static_log.is_none() {
                return Err(missing("static"));
            }
            let log = super::ingest::imu_log(ctx, noise_unit, Role::Static)?;
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) =
                simulated_drive(cfg, spec.nav.lever_arm_b_m, Some(&log), None).map_err(fail)?;
            Ok((
                data,
                format!("simulated with the recorded static noise of `{noise_unit}`"),
            ))
        }
        DriveSource::SimulatedModelNoise => {
            let Some(ImuSource::Simulated(models)) = &spec.static_log else {
                return Err(missing("simulated static"));
            };
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) =
                simulated_drive(cfg, spec.nav.lever_arm_b_m, None, Some(models)).map_err(fail)?;
            Ok((data, "simulated from the static models".to_owned()))
        }
    }
}

/// The absolute outage windows of the primary outage set of a drive (see
/// [`plan_windows`]).
///
/// # Errors
/// As [`plan_windows`].
pub(super) fn windows(
    data: &DriveData,
    nav: &NavigationSpec,
) -> Result<Vec<OutageWindow>, DriveError> {
    plan_windows(data, &nav.outages, nav.convergence_s)
}

/// The absolute outage windows of `plan` for a drive spanning the overlap of its IMU and
/// GNSS logs: windows after the start of that overlap, or in GPS seconds of week, must lie
/// inside it; scheduled windows starting before `convergence_s` after the overlap's start
/// are dropped.
///
/// # Errors
/// [`DriveError`] for an empty GNSS log or a window outside the drive.
pub(super) fn plan_windows(
    data: &DriveData,
    plan: &OutagePlan,
    convergence_s: f64,
) -> Result<Vec<OutageWindow>, DriveError> {
    let (Some(f0), Some(f1)) = (data.gnss.fixes.first(), data.gnss.fixes.last()) else {
        return Err(DriveError("the GNSS log is empty".into()));
    };
    let (first_imu, last_imu) = match &data.imu.time {
        Timebase::Uniform { t0_s, dt_s } => (
            *t0_s,
            t0_s + dt_s * (data.imu.len().saturating_sub(1)) as f64,
        ),
        Timebase::Stamped(t) => (t[0], t[t.len() - 1]),
    };
    let t0 = f0.time_s.max(first_imu);
    let t1 = f1.time_s.min(last_imu);
    let out = match plan {
        OutagePlan::None => Vec::new(),
        OutagePlan::Windows { windows, origin } => absolute_windows(windows, *origin, t0, t1)
            .map_err(|e| DriveError(format!("{e} (IMU and GNSS overlap: {} s)", t1 - t0)))?,
        OutagePlan::Schedule(s) => s
            .windows(t0, t1)
            .map_err(|e| DriveError(e.to_string()))?
            .into_iter()
            .flat_map(|set| set.windows)
            .filter(|w| w.start_s >= t0 + convergence_s - 1e-9)
            .collect(),
    };
    Ok(out)
}

/// Increments as columns of floats (see [`crate::float_bytes`]): 64 bytes per epoch.
#[derive(Serialize, Deserialize)]
struct IncrementColumns {
    #[serde(with = "crate::float_bytes")]
    time_s: Vec<f64>,
    #[serde(with = "crate::float_bytes")]
    dt_s: Vec<f64>,
    /// Δθ x, y, z then Δv x, y, z, epoch by epoch.
    #[serde(with = "crate::float_bytes")]
    delta: Vec<f64>,
}

impl From<&[ImuIncrement]> for IncrementColumns {
    fn from(v: &[ImuIncrement]) -> Self {
        IncrementColumns {
            time_s: v.iter().map(|i| i.time_s).collect(),
            dt_s: v.iter().map(|i| i.dt_s).collect(),
            delta: v
                .iter()
                .flat_map(|i| i.dtheta_rad.iter().chain(i.dvel_m_s.iter()).copied())
                .collect(),
        }
    }
}

impl From<IncrementColumns> for Vec<ImuIncrement> {
    fn from(c: IncrementColumns) -> Self {
        c.time_s
            .iter()
            .zip(&c.dt_s)
            .zip(c.delta.chunks_exact(6))
            .map(|((&time_s, &dt_s), d)| ImuIncrement {
                time_s,
                dt_s,
                dtheta_rad: nalgebra::Vector3::new(d[0], d[1], d[2]),
                dvel_m_s: nalgebra::Vector3::new(d[3], d[4], d[5]),
            })
            .collect()
    }
}

/// A reference as columns of floats: time, latitude, longitude, height and, for epochs with
/// an attitude, its quaternion (i, j, k, w).
#[derive(Serialize, Deserialize)]
struct ReferenceColumns {
    #[serde(with = "crate::float_bytes")]
    time_s: Vec<f64>,
    /// Latitude, longitude [rad], height [m], epoch by epoch.
    #[serde(with = "crate::float_bytes")]
    pos: Vec<f64>,
    /// Which epochs have an attitude.
    has_att: Vec<bool>,
    /// The quaternions of those epochs.
    #[serde(with = "crate::float_bytes")]
    att: Vec<f64>,
    point_b_m: [f64; 3],
}

impl From<&Reference> for ReferenceColumns {
    fn from(r: &Reference) -> Self {
        let e = &r.epochs;
        ReferenceColumns {
            time_s: e.iter().map(|x| x.time_s).collect(),
            pos: e
                .iter()
                .flat_map(|x| [x.pos.lat_rad, x.pos.lon_rad, x.pos.height_m])
                .collect(),
            has_att: e.iter().map(|x| x.att.is_some()).collect(),
            att: e
                .iter()
                .filter_map(|x| x.att)
                .flat_map(|q| q.coords.iter().copied().collect::<Vec<_>>())
                .collect(),
            point_b_m: r.point_b_m,
        }
    }
}

impl From<ReferenceColumns> for Reference {
    fn from(c: ReferenceColumns) -> Self {
        let mut att = c.att.chunks_exact(4).map(|q| {
            nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                q[3], q[0], q[1], q[2],
            ))
        });
        let epochs = c
            .time_s
            .iter()
            .zip(c.pos.chunks_exact(3))
            .zip(&c.has_att)
            .map(|((&time_s, p), &has)| RefEpoch {
                time_s,
                pos: Geodetic {
                    lat_rad: p[0],
                    lon_rad: p[1],
                    height_m: p[2],
                },
                att: if has { att.next() } else { None },
            })
            .collect();
        Reference {
            epochs,
            point_b_m: c.point_b_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_round_trip_increments_and_references_exactly() {
        let inc: Vec<ImuIncrement> = (0..5)
            .map(|k| ImuIncrement {
                time_s: 0.1 * k as f64,
                dt_s: 0.01 + 1e-17 * k as f64,
                dtheta_rad: nalgebra::Vector3::new(1e-5, -2e-7, k as f64 / 3.0),
                dvel_m_s: nalgebra::Vector3::new(0.0, -0.0, -9.81 * 0.01),
            })
            .collect();
        let mut bytes = Vec::new();
        ciborium::into_writer(&IncrementColumns::from(&inc[..]), &mut bytes).unwrap();
        let back: IncrementColumns = ciborium::from_reader(bytes.as_slice()).unwrap();
        let back: Vec<ImuIncrement> = back.into();
        assert_eq!(back, inc);
        assert!(back[2].dvel_m_s.y.is_sign_negative());
        let q = crate::nav::attitude::quat_from_euler(0.1, -0.2, 2.9);
        let reference = Reference {
            epochs: (0..4)
                .map(|k| RefEpoch {
                    time_s: k as f64,
                    pos: Geodetic::new(0.7 + 1e-9 * k as f64, -1.8, 1600.0),
                    att: (k % 2 == 0).then_some(q),
                })
                .collect(),
            point_b_m: [0.0, -0.05, -0.65],
        };
        let mut bytes = Vec::new();
        ciborium::into_writer(&ReferenceColumns::from(&reference), &mut bytes).unwrap();
        let back: ReferenceColumns = ciborium::from_reader(bytes.as_slice()).unwrap();
        let back: Reference = back.into();
        assert_eq!(back, reference);
        let bits = |q: &nalgebra::UnitQuaternion<f64>| q.coords.map(f64::to_bits);
        assert_eq!(bits(&back.epochs[0].att.unwrap()), bits(&q));
    }
}
