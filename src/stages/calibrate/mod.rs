//! The calibration stage `calibrate/<unit>`: a recorded or simulated calibration run →
//! accelerometer and gyroscope corrections (bias, scale factor, misalignment with standard
//! errors), applied by the ingest stage to the unit's static and dynamic logs before any
//! other analysis. Writes `<unit>/calibration.json` and `calibration.csv` (the paper's
//! Table 7).

mod fit;
mod tables;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Ctx, Planner, Scope, StageError, StageId};
use crate::calibration::CalibrationError;
use crate::calibration::accelerometer::AccelCalibration;
use crate::calibration::gyroscope::{GyroCalibration, GyroStaticBias};
use crate::engine::{Outputs, Resources};
use crate::imu_log::ImuLog;
use crate::io::error::IoError;
pub(crate) use tables::rows;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "calibrate";

/// Version of this stage's algorithm; bump when its outputs would change.
pub(super) const VERSION: u32 = 1;

/// What a cluster job of this kind asks for by default (a calibration run: seconds).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 1024,
    time_min: 10,
};

/// Why a calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Input(#[from] IoError),
    /// A declared window does not lie inside the log.
    #[error(
        "calibration window {window:?} s of `{what}` lies outside the log (0 to {duration_s:.3} s)"
    )]
    Window {
        what: String,
        window: [f64; 2],
        duration_s: f64,
    },
    /// The fit refused the data (missing or duplicated orientations, wrong rate signs, …).
    #[error("calibration: {0}")]
    Fit(#[from] CalibrationError),
}

/// The estimated corrections of one unit.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CalibrationResult {
    pub gravity_m_s2: f64,
    pub accel: Option<AccelCalibration>,
    /// The rate-table test.
    pub gyro: Option<GyroCalibration>,
    /// The static gyro bias (the gyro correction when there is no rate test).
    pub gyro_static: Option<GyroStaticBias>,
}

/// Plan `calibrate/<unit>` for a unit with a `[unit.calibration]`.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let Scope::Unit(u) = scope else { return };
    let Some(c) = &u.calibration else { return };
    let files = b.p.unit_files(&u.id, "calibration");
    b.push(
        StageId::Calibrate { unit: u.id.clone() },
        (NAME, VERSION),
        &[],
        json!({ "calibration": c }),
        files,
    );
}

/// `calibrate/<unit>`: the calibration, as JSON and CSV.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str) -> Result<Outputs, StageError> {
    let spec = ctx
        .p
        .unit(unit)
        .calibration
        .as_ref()
        .expect("planned for units with a calibration");
    let result = fit::estimate(spec).map_err(|e| match e {
        CalibrateError::Input(e) => StageError::Input(e),
        e => StageError::analysis(format_args!("unit `{unit}`"), e),
    })?;
    let mut out = Outputs::new(&result).with_text(tables::text(&result));
    out.json_file(format!("{unit}/calibration.json"), &result);
    out.file(
        format!("{unit}/calibration.csv"),
        tables::table(&result).to_text().into_bytes(),
    );
    Ok(out)
}

/// Apply the corrections to a log (channels the calibration did not cover stay as they are).
pub(super) fn apply(result: &CalibrationResult, log: &ImuLog) -> Result<ImuLog, CalibrationError> {
    let mut out = log.clone();
    if let Some(a) = &result.accel {
        a.fit.correction.apply_to_channels(&mut out.channels)?;
    }
    match (&result.gyro, &result.gyro_static) {
        (Some(g), _) => g.fit.correction.apply_to_channels(&mut out.channels)?,
        (None, Some(s)) => s.correction().apply_to_channels(&mut out.channels)?,
        (None, None) => {}
    }
    Ok(out)
}
