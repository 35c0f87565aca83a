//! Raw TOML → validated [`Pipeline`]. Every mistake found is collected with its span, so one
//! `driftlab check` lists them all (serde stops at the first structural error; the semantic
//! checks below then do not run).

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Matrix3, Rotation3};
use toml::Spanned;

use crate::config::analysis::analysis_spec;
use crate::config::calibration::calibration_spec;
use crate::config::defaults::expand_units;
use crate::config::error::{ConfigError, Diagnostics};
use crate::config::models::models_spec;
use crate::config::navigation::{Context, RawNavigation, navigation_spec, unit_nav};
use crate::config::pipeline::{
    DYNAMIC_MIN_SAMPLES, DeclaredUnit, ImuSource, Pipeline, STATIC_MIN_SAMPLES, UnitSpec,
};
use crate::config::report::report_spec;
use crate::config::schema::{
    RawDuplicates, RawGaps, RawImuSource, RawNedColumns, RawNonFinite, RawOutOfRange, RawPipeline,
    RawPositionSource, RawRotation, RawSensorColumns, RawTime, RawUnit,
};
use crate::config::simulate::static_spec;
use crate::config::units::{Dimension, parse_quantity_as, parse_unit};
use crate::config::wv_input::wv_input;
use crate::imu_log::{Axis, Sensor};
use crate::io::imu::{
    DEFAULT_ACCEL_RANGE_SI, DEFAULT_GYRO_RANGE_SI, DuplicatePolicy, GapPolicy, ImuFileSpec,
    IngestPolicy, NonFinitePolicy, RangePolicy, SensorColumns, TimeSpec,
};
use crate::io::position::{NedColumns, PositionCsvSpec, PositionFileSpec, PositionFormat};
use crate::suggest::suggest;

/// Parse and validate pipeline text. `source_name` names it in messages; relative paths are
/// resolved against `base_dir`.
pub fn parse_pipeline(
    text: &str,
    source_name: &str,
    base_dir: &Path,
    data_root: Option<&Path>,
) -> Result<Pipeline, ConfigError> {
    let source = Arc::new(text.to_owned());
    let mut diags = Diagnostics::new(source_name, source.clone());
    let invalid = |diags: Diagnostics| ConfigError::Invalid {
        path: PathBuf::from(source_name),
        diagnostics: diags.items,
    };
    let raw: RawPipeline = match toml::from_str(text) {
        Ok(raw) => raw,
        Err(e) => {
            let (message, help) = explain_toml_error(e.message());
            diags.error(e.span(), message, "here", help);
            return Err(invalid(diags));
        }
    };
    let mut v = Validator {
        diags,
        base_dir: base_dir.to_path_buf(),
        data_dir: base_dir.to_path_buf(),
        data_root_override: data_root.map(Path::to_path_buf),
    };
    let pipeline = v.pipeline(raw);
    if v.diags.is_empty() {
        let mut p = pipeline.expect("a pipeline without diagnostics");
        p.source_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string();
        Ok(p)
    } else {
        Err(invalid(v.diags))
    }
}

/// Turn serde's messages into a sentence and a suggestion ("did you mean `rate_hz`?").
fn explain_toml_error(message: &str) -> (String, Option<String>) {
    let quoted: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let first_line = message.lines().next().unwrap_or(message).trim().to_owned();
    if (message.starts_with("unknown field") || message.starts_with("unknown variant"))
        && let Some((&unknown, allowed)) = quoted.split_first()
    {
        let what = if message.starts_with("unknown field") {
            "key"
        } else {
            "value"
        };
        let list = allowed
            .iter()
            .map(|a| format!("`{a}`"))
            .collect::<Vec<_>>()
            .join(", ");
        let help = match suggest(unknown, allowed) {
            Some(s) => format!("did you mean `{s}`? Allowed here: {list}"),
            None => format!("allowed here: {list}"),
        };
        return (format!("unknown {what} `{unknown}`"), Some(help));
    }
    if message.starts_with("invalid type") {
        let help = if message.contains("expected a string") {
            Some(
                "write text in quotes; physical quantities carry their unit, e.g. \"0.2 deg/s\""
                    .to_owned(),
            )
        } else {
            None
        };
        return (first_line, help);
    }
    if message.starts_with("missing field") {
        let field = quoted.first().copied().unwrap_or("?");
        return (
            format!("missing required key `{field}`"),
            Some(format!("add `{field} = …` to this table")),
        );
    }
    (first_line, None)
}

pub(crate) struct Validator {
    diags: Diagnostics,
    /// The pipeline file's folder (outputs, templates).
    base_dir: PathBuf,
    /// The folder data paths resolve against (`data_root`; default `base_dir`).
    data_dir: PathBuf,
    /// `--data-root` / `DRIFTLAB_DATA_ROOT`, winning over the file's `data_root`.
    data_root_override: Option<PathBuf>,
}

impl Validator {
    fn err(&mut self, span: Range<usize>, message: impl Into<String>, help: Option<String>) {
        self.diags.error(Some(span), message, "here", help);
    }

    fn pipeline(&mut self, raw: RawPipeline) -> Option<Pipeline> {
        let meta_span = raw.pipeline.span();
        let meta = raw.pipeline.into_inner();
        let name = meta.name.get_ref().clone();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            self.err(
                meta.name.span(),
                format!("pipeline name `{name}` is not a plain identifier"),
                Some("use letters, digits, `-` and `_` only (it names output files)".into()),
            );
        }
        let output = match &meta.output {
            Some(o) if o.get_ref().trim().is_empty() => {
                self.err(o.span(), "the output folder is empty", None);
                PathBuf::new()
            }
            Some(o) => self.base_dir.join(o.get_ref()),
            None => self.base_dir.join("out").join(&name),
        };
        if raw.unit.is_empty() {
            self.err(
                meta_span,
                "the pipeline declares no `[[unit]]`",
                Some("add at least one `[[unit]]` table with an `id` and a source".into()),
            );
        }
        self.data_dir = match (&self.data_root_override, &meta.data_root) {
            (Some(root), _) => root.clone(),
            (None, Some(root)) => self.base_dir.join(root.get_ref()),
            (None, None) => self.base_dir.clone(),
        };
        if !self.data_dir.is_dir() {
            let help = Some(
                "set `data_root` in `[pipeline]` (relative to the pipeline file), `--data-root` or DRIFTLAB_DATA_ROOT"
                    .to_owned(),
            );
            match (&self.data_root_override, &meta.data_root) {
                (None, Some(root)) => self.err(
                    root.span(),
                    format!("data root `{}` is not a folder", self.data_dir.display()),
                    help,
                ),
                _ => self.diags.error(
                    None,
                    format!("data root `{}` is not a folder", self.data_dir.display()),
                    "here",
                    help,
                ),
            }
        }
        let mut seen = BTreeSet::new();
        let mut units = Vec::new();
        let mut unit_spans = BTreeMap::new();
        let data_dir = self.data_dir.clone();
        for (id, u, span) in expand_units(self, raw.unit, raw.defaults.as_ref(), &data_dir) {
            unit_spans.insert(id.get_ref().clone(), span.clone());
            if !seen.insert(id.get_ref().clone()) {
                self.err(
                    id.span(),
                    format!("unit id `{}` is used twice", id.get_ref()),
                    Some("every `[[unit]]` needs its own id".into()),
                );
            }
            if let Some(unit) = self.unit(id.into_inner(), u, span) {
                units.push(unit);
            }
        }
        let analysis = analysis_spec(self, raw.analysis, raw.contamination);
        let models = raw
            .models
            .and_then(|m| models_spec(self, m, analysis.compat, &units));
        let navigation = navigation_spec(
            self,
            RawNavigation {
                trajectory: raw.trajectory,
                filters: raw.filter,
                outages: raw.outages,
            },
            &Context {
                units: &units,
                unit_spans: &unit_spans,
                has_models: models.is_some(),
                has_acf: analysis.acf.is_some(),
            },
        );
        let report = raw.report.and_then(|r| report_spec(self, r));
        let slurm = raw
            .executor
            .and_then(|e| e.into_inner().slurm)
            .map(|s| crate::config::executor::slurm_spec(self, s))
            .unwrap_or_default();
        let study = raw
            .study
            .and_then(|s| crate::config::study::study_spec(self, s, navigation.as_ref()));
        Some(Pipeline {
            source_name: String::new(),
            source_blake3: String::new(),
            base_dir: self.base_dir.clone(),
            data_dir: self.data_dir.clone(),
            overrides: Vec::new(),
            name,
            title: meta.title.unwrap_or_else(|| meta.name.get_ref().clone()),
            output,
            units,
            analysis,
            models,
            navigation,
            report,
            slurm,
            study,
        })
    }

    fn unit(&mut self, id: String, u: RawUnit, span: Range<usize>) -> Option<UnitSpec> {
        if u.static_log.is_none() && u.dynamic.is_none() && u.wv.is_none() {
            self.err(
                span,
                format!("unit `{id}` has no IMU source"),
                Some(
                    "add a `[unit.static]` (or `[unit.dynamic]`) table with `path` or `simulate`, or a `[unit.wv]` table"
                        .into(),
                ),
            );
        }
        if let (Some(_), Some(w)) = (&u.static_log, &u.wv) {
            self.err(
                w.span(),
                format!("unit `{id}` has both a static log and a `[unit.wv]` table"),
                Some("the wavelet variance comes from one of them: remove one".into()),
            );
        }
        let wv = u.wv.and_then(|w| wv_input(self, w));
        let static_log = u
            .static_log
            .and_then(|s| self.imu_source(s, STATIC_MIN_SAMPLES, true));
        let dynamic = u
            .dynamic
            .and_then(|s| self.imu_source(s, DYNAMIC_MIN_SAMPLES, false));
        let gnss = u.gnss.and_then(|s| self.position_source(s));
        let reference = u.reference.and_then(|s| self.position_source(s));
        let calibration = u.calibration.and_then(|c| calibration_spec(self, c));
        let nav = unit_nav(self, u.nav);
        Some(UnitSpec {
            id,
            label: u.label,
            static_log,
            dynamic,
            gnss,
            reference,
            calibration,
            wv,
            nav,
        })
    }

    /// Resolve a path relative to the pipeline and check that the file exists.
    pub(crate) fn existing_file(&mut self, path: &Spanned<String>) -> Option<PathBuf> {
        let full = self.data_dir.join(path.get_ref());
        if full.is_file() {
            return Some(full);
        }
        let help = near_file_names(&full)
            .map(|s| format!("did you mean `{s}`?"))
            .unwrap_or_else(|| {
                format!(
                    "data paths are relative to `{}` (the pipeline's folder, or its `data_root`)",
                    self.data_dir.display()
                )
            });
        self.err(
            path.span(),
            format!("file `{}` not found", full.display()),
            Some(help),
        );
        None
    }

    pub(crate) fn imu_source(
        &mut self,
        s: Spanned<RawImuSource>,
        min_samples: usize,
        is_static: bool,
    ) -> Option<ImuSource> {
        let span = s.span();
        let s = s.into_inner();
        match (&s.path, &s.simulate) {
            (Some(_), Some(sim)) => {
                self.err(
                    sim.span(),
                    "a source has either `path` or `simulate`, not both",
                    None,
                );
                return None;
            }
            (None, None) => {
                self.err(
                    span,
                    "this source has neither `path` nor `simulate`",
                    Some(
                        "give `path = \"log.csv\"` with its columns, or a `simulate` block".into(),
                    ),
                );
                return None;
            }
            _ => {}
        }
        if let Some(sim) = s.simulate {
            let file_keys = [
                s.rate_hz.as_ref().map(Spanned::span),
                s.time.as_ref().map(Spanned::span),
                s.gyro.as_ref().map(Spanned::span),
                s.accel.as_ref().map(Spanned::span),
                s.rotation.as_ref().map(Spanned::span),
                s.time_offset_s.as_ref().map(Spanned::span),
            ];
            if let Some(span) = file_keys.into_iter().flatten().next() {
                self.err(
                    span,
                    "this key describes a file, but the source is simulated",
                    Some("move `rate_hz` into the `simulate` block, or remove the key".into()),
                );
            }
            if !is_static {
                self.err(
                    sim.span(),
                    "only static logs can be simulated",
                    Some("give the dynamic source a `path`".into()),
                );
                return None;
            }
            return static_spec(self, sim).map(ImuSource::Simulated);
        }
        let path = self.existing_file(s.path.as_ref().expect("checked above"));
        let time = self.time_spec(s.time.as_ref(), s.rate_hz.as_ref(), span.clone());
        if let Some(r) = &s.rate_hz
            && !(r.get_ref().is_finite() && *r.get_ref() > 0.0)
        {
            self.err(
                r.span(),
                "`rate_hz` must be a positive number of hertz",
                None,
            );
        }
        let gyro = s
            .gyro
            .as_ref()
            .and_then(|g| self.sensor_columns(Sensor::Gyro, g));
        let accel = s
            .accel
            .as_ref()
            .and_then(|a| self.sensor_columns(Sensor::Accel, a));
        if s.gyro.is_none() && s.accel.is_none() {
            self.err(
                span,
                "no sensor columns declared",
                Some(
                    "add `gyro = { columns = [...], unit = \"deg/s\" }` and/or `accel = { ... }`"
                        .into(),
                ),
            );
        }
        let rotation = s.rotation.as_ref().and_then(|r| self.rotation(r));
        let policy = IngestPolicy {
            duplicates: match s.duplicates.unwrap_or(RawDuplicates::Keep) {
                RawDuplicates::Keep => DuplicatePolicy::Keep,
                RawDuplicates::Drop => DuplicatePolicy::Drop,
                RawDuplicates::Error => DuplicatePolicy::Error,
            },
            nonfinite: match s.nonfinite.unwrap_or(RawNonFinite::Error) {
                RawNonFinite::Drop => NonFinitePolicy::Drop,
                RawNonFinite::Error => NonFinitePolicy::Error,
            },
            out_of_range: match s.out_of_range.unwrap_or(RawOutOfRange::Error) {
                RawOutOfRange::Error => RangePolicy::Error,
                RawOutOfRange::Drop => RangePolicy::Drop,
                RawOutOfRange::Flag => RangePolicy::Flag,
            },
            gaps: match s.gaps.unwrap_or(RawGaps::Error) {
                RawGaps::Keep => GapPolicy::Keep,
                RawGaps::Error => GapPolicy::Error,
            },
            min_samples,
        };
        let (gyro, gyro_unit) = gyro.unzip();
        let (accel, accel_unit) = accel.unzip();
        Some(ImuSource::File {
            spec: Box::new(ImuFileSpec {
                path: path?,
                time: time?,
                time_offset_s: s.time_offset_s.map_or(0.0, Spanned::into_inner),
                rate_hz: s.rate_hz.map(Spanned::into_inner),
                gyro,
                accel,
                rotation,
                policy,
            }),
            gyro_unit,
            accel_unit,
        })
    }

    /// The time base: a time column, GPS week + seconds, or a declared rate.
    fn time_spec(
        &mut self,
        time: Option<&Spanned<RawTime>>,
        rate: Option<&Spanned<f64>>,
        source_span: Range<usize>,
    ) -> Option<TimeSpec> {
        let Some(t) = time else {
            return match rate {
                Some(r) => Some(TimeSpec::Rate {
                    rate_hz: *r.get_ref(),
                }),
                None => {
                    self.err(
                        source_span,
                        "the log has neither a time column nor a declared rate",
                        Some("add `rate_hz = 100` or `time = { column = \"t_s\" }`".into()),
                    );
                    None
                }
            };
        };
        let span = t.span();
        let t = t.get_ref();
        match (&t.column, &t.week, &t.seconds) {
            (Some(c), None, None) => Some(TimeSpec::Seconds {
                column: c.get_ref().clone(),
            }),
            (None, Some(w), Some(s)) => Some(TimeSpec::GpsWeek {
                week: w.get_ref().clone(),
                seconds: s.get_ref().clone(),
            }),
            _ => {
                self.err(
                    span,
                    "`time` takes either `column` (seconds) or both `week` and `seconds` (GPS week and seconds of week)",
                    Some("e.g. `time = { week = \"gps_week\", seconds = \"gps_sow_s\" }`".into()),
                );
                None
            }
        }
    }

    /// Columns and unit of one sensor; the unit decides rates vs increments.
    fn sensor_columns(
        &mut self,
        sensor: Sensor,
        c: &Spanned<RawSensorColumns>,
    ) -> Option<(SensorColumns, DeclaredUnit)> {
        let c = c.get_ref();
        let (rate_dim, incr_dim, examples) = match sensor {
            Sensor::Gyro => (
                Dimension::ANGULAR_RATE,
                Dimension::ANGLE,
                "`rad/s`, `deg/s`, `deg/h`, or increments `rad`, `deg`",
            ),
            Sensor::Accel => (
                Dimension::ACCELERATION,
                Dimension::VELOCITY,
                "`m/s^2`, `g`, `mg`, or increments `m/s`",
            ),
        };
        let unit = match parse_unit(c.unit.get_ref()) {
            Ok(u) if u.dimension == rate_dim || u.dimension == incr_dim => Some(u),
            Ok(u) => {
                self.err(
                    c.unit.span(),
                    format!(
                        "`{}` is not a unit for {} samples (it is {})",
                        c.unit.get_ref(),
                        sensor.name(),
                        u.dimension
                    ),
                    Some(format!("use {examples}")),
                );
                None
            }
            Err(e) => {
                self.err(
                    c.unit.span(),
                    e.to_string(),
                    Some(format!("use {examples}")),
                );
                None
            }
        };
        let names = c.columns.get_ref();
        if names.is_empty() || names.len() > 3 {
            self.err(
                c.columns.span(),
                format!(
                    "{} needs one to three columns, found {}",
                    sensor.name(),
                    names.len()
                ),
                None,
            );
            return None;
        }
        let axes: Vec<Axis> = match &c.axes {
            None => Axis::ALL[..names.len()].to_vec(),
            Some(a) => {
                let mut axes = Vec::new();
                for s in a.get_ref() {
                    match s.get_ref().as_str() {
                        "x" => axes.push(Axis::X),
                        "y" => axes.push(Axis::Y),
                        "z" => axes.push(Axis::Z),
                        other => self.err(
                            s.span(),
                            format!("unknown axis `{other}`"),
                            Some("axes are `x`, `y` and `z` (body FRD after rotation)".into()),
                        ),
                    }
                }
                if axes.len() != names.len() {
                    self.err(
                        a.span(),
                        format!("{} axes for {} columns", a.get_ref().len(), names.len()),
                        Some("give one axis per column, in the same order".into()),
                    );
                    return None;
                }
                let distinct: BTreeSet<Axis> = axes.iter().copied().collect();
                if distinct.len() != axes.len() {
                    self.err(a.span(), "an axis is listed twice", None);
                    return None;
                }
                axes
            }
        };
        let range_si = match &c.range {
            None => match sensor {
                Sensor::Gyro => DEFAULT_GYRO_RANGE_SI,
                Sensor::Accel => DEFAULT_ACCEL_RANGE_SI,
            },
            Some(r) => self.sensor_range(sensor, rate_dim, r)?,
        };
        let unit = unit?;
        let increments = unit.dimension == incr_dim;
        let text = if increments {
            format!("{}/s", c.unit.get_ref())
        } else {
            c.unit.get_ref().clone()
        };
        Some((
            SensorColumns {
                columns: axes
                    .into_iter()
                    .zip(names.iter().map(|n| n.get_ref().clone()))
                    .collect(),
                scale: unit.factor,
                increments,
                range_si,
            },
            DeclaredUnit {
                text,
                si_per_unit: unit.factor,
            },
        ))
    }

    /// A sensor's plausible range `"±35 rad/s"` (or `"35 rad/s"`) → its magnitude in SI.
    fn sensor_range(
        &mut self,
        sensor: Sensor,
        dimension: Dimension,
        r: &Spanned<String>,
    ) -> Option<f64> {
        let text = r.get_ref().trim();
        let magnitude = text
            .strip_prefix('±')
            .or_else(|| text.strip_prefix("+-"))
            .unwrap_or(text);
        let example = match sensor {
            Sensor::Gyro => "`range = \"±2000 deg/s\"`",
            Sensor::Accel => "`range = \"±16 g\"`",
        };
        match parse_quantity_as(magnitude, dimension) {
            Ok(v) if v > 0.0 && v.is_finite() => Some(v),
            Ok(_) => {
                self.err(
                    r.span(),
                    format!("the {} range must be positive", sensor.name()),
                    Some(format!("e.g. {example}")),
                );
                None
            }
            Err(e) => {
                self.err(
                    r.span(),
                    format!("`{text}` is not a {} range: {e}", sensor.name()),
                    Some(format!(
                        "give the full-scale magnitude with a unit, e.g. {example} (a rate \
                         even when the file holds increments)"
                    )),
                );
                None
            }
        }
    }

    fn rotation(&mut self, r: &Spanned<RawRotation>) -> Option<Matrix3<f64>> {
        match (&r.get_ref().euler_deg, &r.get_ref().matrix) {
            (Some(e), None) => {
                let [roll, pitch, yaw] = e.get_ref().map(f64::to_radians);
                Some(imu_to_body_from_euler(roll, pitch, yaw))
            }
            (None, Some(m)) => {
                let rows = m.get_ref();
                let c = Matrix3::from_fn(|i, j| rows[i][j]);
                let err = (c.transpose() * c - Matrix3::identity()).abs().max();
                if err > 1e-6 || (c.determinant() - 1.0).abs() > 1e-6 {
                    self.err(
                        m.span(),
                        format!(
                            "the rotation matrix is not orthonormal with determinant +1 (|CᵀC − I| = {err:.2e}, det = {:.6})",
                            c.determinant()
                        ),
                        Some("give at least 7 significant digits, or use `euler_deg`".into()),
                    );
                    return None;
                }
                Some(c)
            }
            _ => {
                self.err(
                    r.span(),
                    "`rotation` takes exactly one of `euler_deg` and `matrix`",
                    None,
                );
                None
            }
        }
    }

    fn position_source(&mut self, s: Spanned<RawPositionSource>) -> Option<PositionFileSpec> {
        let span = s.span();
        let s = s.into_inner();
        let path = self.existing_file(&s.path);
        let is_pos = match &s.format {
            Some(f) => match f.get_ref().as_str() {
                "rtklib-pos" => true,
                "csv" => false,
                other => {
                    let help = suggest(other, &["rtklib-pos", "csv"])
                        .map(|x| format!("did you mean `{x}`?"))
                        .unwrap_or_else(|| "use `rtklib-pos` or `csv`".into());
                    self.err(
                        f.span(),
                        format!("unknown position format `{other}`"),
                        Some(help),
                    );
                    return None;
                }
            },
            None => Path::new(s.path.get_ref())
                .extension()
                .is_some_and(|e| e == "pos"),
        };
        let worst_quality = s.min_quality.as_ref().and_then(|q| {
            const NAMES: [&str; 6] = ["fix", "float", "sbas", "dgps", "single", "ppp"];
            match NAMES.iter().position(|n| n == q.get_ref()) {
                Some(i) => Some(i as u8 + 1),
                None => {
                    let help = suggest(q.get_ref(), &NAMES)
                        .map(|x| format!("did you mean `{x}`? "))
                        .unwrap_or_default();
                    self.err(
                        q.span(),
                        format!("unknown solution quality `{}`", q.get_ref()),
                        Some(format!(
                            "{help}qualities from best to worst: {}",
                            NAMES.join(", ")
                        )),
                    );
                    None
                }
            }
        });
        let format = if is_pos {
            let csv_keys = [
                s.time.as_ref().map(Spanned::span),
                s.lat_deg.as_ref().map(Spanned::span),
                s.lon_deg.as_ref().map(Spanned::span),
                s.height_m.as_ref().map(Spanned::span),
                s.quality.as_ref().map(Spanned::span),
                s.velocity.as_ref().map(Spanned::span),
                s.sigma.as_ref().map(Spanned::span),
                s.attitude_deg.as_ref().map(Spanned::span),
            ];
            if let Some(span) = csv_keys.into_iter().flatten().next() {
                self.err(
                    span,
                    "column declarations apply to CSV position logs, not RTKLIB `.pos` files",
                    Some("remove the key, or set `format = \"csv\"`".into()),
                );
            }
            PositionFormat::RtklibPos
        } else {
            let time = match &s.time {
                Some(t) => self.time_spec(Some(t), None, span.clone()),
                None => {
                    self.err(
                        span.clone(),
                        "a CSV position log needs `time`",
                        Some("e.g. `time = { column = \"t_s\" }`".into()),
                    );
                    None
                }
            };
            let mut required = |key: &str, v: &Option<Spanned<String>>| match v {
                Some(v) => Some(v.get_ref().clone()),
                None => {
                    self.err(
                        span.clone(),
                        format!("a CSV position log needs `{key}` (a column name)"),
                        None,
                    );
                    None
                }
            };
            let lat = required("lat_deg", &s.lat_deg);
            let lon = required("lon_deg", &s.lon_deg);
            let h = required("height_m", &s.height_m);
            let velocity = s.velocity.as_ref().and_then(|v| self.ned_columns(v));
            let sigma = s.sigma.as_ref().and_then(|v| self.ned_columns(v));
            PositionFormat::Csv(Box::new(PositionCsvSpec {
                time: time?,
                lat_deg: lat?,
                lon_deg: lon?,
                height_m: h?,
                quality: s.quality.as_ref().map(|q| q.get_ref().clone()),
                velocity,
                sigma,
                attitude_deg: s
                    .attitude_deg
                    .as_ref()
                    .map(|a| a.get_ref().clone().map(Spanned::into_inner)),
            }))
        };
        Some(PositionFileSpec {
            path: path?,
            format,
            worst_quality,
            time_offset_s: s.time_offset_s.map_or(0.0, Spanned::into_inner),
        })
    }

    fn ned_columns(&mut self, v: &Spanned<RawNedColumns>) -> Option<NedColumns> {
        let c = v.get_ref();
        let (vertical, up) = match (&c.down, &c.up) {
            (Some(d), None) => (d.get_ref().clone(), false),
            (None, Some(u)) => (u.get_ref().clone(), true),
            _ => {
                self.err(
                    v.span(),
                    "give exactly one of `down` and `up` for the vertical column",
                    None,
                );
                return None;
            }
        };
        Some(NedColumns {
            north: c.north.get_ref().clone(),
            east: c.east.get_ref().clone(),
            vertical,
            up_is_positive: up,
        })
    }
}

/// Access for the `simulate` sub-validator.
impl Validator {
    /// The folder relative paths of the pipeline resolve against.
    pub(crate) fn base_dir(&self) -> &Path {
        &self.base_dir
    }

    pub(crate) fn report(
        &mut self,
        span: Range<usize>,
        message: impl Into<String>,
        help: Option<String>,
    ) {
        self.err(span, message, help);
    }
}

/// C with x_body = C · x_imu for mounting angles (roll, pitch, yaw) [rad]: the ZYX
/// direction-cosine matrix in its reference→body form, first row [cθcψ, cθsψ, −sθ] — the
/// convention of KF-GINS and of the drive0708 publisher.
pub(crate) fn imu_to_body_from_euler(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    Rotation3::from_euler_angles(roll, pitch, yaw)
        .matrix()
        .transpose()
}

/// A file in the same folder whose name is close to the missing one's.
fn near_file_names(missing: &Path) -> Option<String> {
    let dir = missing.parent()?;
    let name = missing.file_name()?.to_str()?;
    let names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    suggest(name, &refs).map(|s| dir.join(s).display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive0708_mounting_matrix_from_its_euler_angles() {
        // The publisher's matrix for (180°, −6.79°, 185.35°), ../shared/data/README.md.
        let c = imu_to_body_from_euler(
            180f64.to_radians(),
            (-6.79f64).to_radians(),
            185.35f64.to_radians(),
        );
        let expected = Matrix3::new(
            -0.988660423,
            -0.092585519,
            0.118230661,
            -0.093239486,
            0.995643711,
            0.0,
            -0.117715614,
            -0.011023766,
            -0.992986158,
        );
        assert!((c - expected).abs().max() < 1e-8, "{c}");
    }

    #[test]
    fn serde_messages_become_suggestions() {
        let (m, h) = explain_toml_error(
            "unknown field `rat_hz`, expected one of `path`, `simulate`, `rate_hz`",
        );
        assert_eq!(m, "unknown key `rat_hz`");
        assert!(h.unwrap().starts_with("did you mean `rate_hz`?"));
        let (m, h) = explain_toml_error("unknown variant `dorp`, expected one of `keep`, `drop`");
        assert_eq!(m, "unknown value `dorp`");
        assert!(h.unwrap().starts_with("did you mean `drop`?"));
    }
}
