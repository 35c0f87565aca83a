//! `[trajectory]`, `[unit.nav]`, `[filter.<name>]` and `[outages]` → the typed
//! [`NavigationSpec`] and [`UnitNavSpec`]: which drives exist (a unit's recorded dynamic log,
//! or the simulated drive with recorded or simulated noise), where each filter variant takes
//! its models from, and the outage windows — with every reference to another unit, table or
//! time span checked here, so `driftlab check` finds them.

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::Vector3;
use toml::Spanned;

use crate::config::pipeline::{
    DriveSource, DriveSpec, EXPLICIT_DT_S, FilterErrors, FilterSpec, ImuSource, InitialState,
    NavigationSpec, NoCorrelationPolicy, OutagePlan, OutageSetSpec, SimulatedDrive, StartAttitude,
    StartSpec, TuneSpec, UnitNavSpec, UnitSpec,
};
use crate::config::schema::{
    RawFilter, RawNhc, RawOutageSet, RawOutages, RawScaleFactor, RawSchedule, RawStandstill,
    RawTrajectory, RawTune, RawTurnOnBias, RawUnitNav, RawZupt,
};
use crate::config::simulate::{axis_model, per_axis_models};
use crate::config::units::{Dimension, parse_quantity_as};
use crate::config::validate::Validator;
use crate::nav::constraints::{NhcOptions, StandstillOptions, ZuptOptions};
use crate::nav::earth::Geodetic;
use crate::nav::error_model::ScaleFactorOptions;
use crate::nav::mechanization::NavState;
use crate::nav::outage::{OutageSchedule, OutageWindow, Spacing, TimeOrigin};
use crate::sim::trajectory::TrajectorySpec;
use crate::stochastic::physical_model::processes;
use crate::stochastic::process::Process;
use crate::suggest::suggest;

/// The trajectory presets `profile` accepts.
const PROFILES: [&str; 1] = ["straight-with-turns"];

/// The values `constraints` accepts.
const CONSTRAINTS: [&str; 2] = ["nhc", "zupt"];

/// The values `errors` accepts.
const ERRORS: [&str; 4] = ["acf", "selected", "explicit", "simulated"];

/// Default start of a simulated drive: latitude [deg], longitude [deg], height [m] (Wuhan, the
/// KF-GINS data sets' area).
const DEFAULT_START: [f64; 3] = [30.528, 114.356, 22.0];

/// What the navigation checks need to know about the rest of the pipeline.
pub(crate) struct Context<'a> {
    pub units: &'a [UnitSpec],
    /// Span of each unit's table, by id.
    pub unit_spans: &'a BTreeMap<String, Range<usize>>,
    pub has_models: bool,
    pub has_acf: bool,
}

/// The raw navigation tables of a pipeline.
pub(crate) struct RawNavigation {
    pub trajectory: Option<Spanned<RawTrajectory>>,
    pub filters: BTreeMap<String, Spanned<RawFilter>>,
    pub outages: Option<Spanned<RawOutages>>,
}

/// Validate `start = { attitude, gyro_bias }` (a key not given keeps the default of a
/// recorded drive for `attitude = "level"`, of a simulated one for `"truth"`).
fn start_spec(v: &mut Validator, raw: crate::config::schema::RawStart) -> Option<StartSpec> {
    let attitude = match raw
        .attitude
        .as_ref()
        .map(|a| (a.get_ref().as_str(), a.span()))
    {
        None | Some(("level", _)) => StartAttitude::Level,
        Some(("truth", _)) => StartAttitude::Truth,
        Some((other, span)) => {
            v.report(
                span,
                format!("unknown start attitude `{other}`"),
                Some(choices_help(other, &["level", "truth"])),
            );
            return None;
        }
    };
    let remove_rest_gyro_bias = match raw
        .gyro_bias
        .as_ref()
        .map(|g| (g.get_ref().as_str(), g.span()))
    {
        None => attitude == StartAttitude::Level,
        Some(("rest", _)) => true,
        Some(("none", _)) => false,
        Some((other, span)) => {
            v.report(
                span,
                format!("unknown gyro bias treatment `{other}`"),
                Some(choices_help(other, &["rest", "none"])),
            );
            return None;
        }
    };
    Some(StartSpec {
        attitude,
        remove_rest_gyro_bias,
    })
}

/// Validate `[unit.nav]` (defaults when absent).
pub(crate) fn unit_nav(v: &mut Validator, raw: Option<Spanned<RawUnitNav>>) -> UnitNavSpec {
    let mut spec = UnitNavSpec::default();
    let Some(raw) = raw else { return spec };
    let n = raw.into_inner();
    if let Some(l) = &n.lever_arm_m
        && let Some(x) = lever_arm(
            v,
            l,
            "`lever_arm_m`",
            "e.g. `lever_arm_m = [0.0, -0.05, 0.0]`",
        )
    {
        spec.lever_arm_b_m = x;
    }
    if let Some(s) = &n.gnss_sigma_m {
        if positive3(s.get_ref()) {
            spec.gnss_sd_ned_m = *s.get_ref();
        } else {
            v.report(s.span(), "GNSS σ must be positive metres", None);
        }
    }
    if let Some(src) = &n.gnss_sigma_source {
        match src.get_ref().as_str() {
            "file" => spec.gnss_sd_from_config = false,
            "config" => spec.gnss_sd_from_config = true,
            other => v.report(
                src.span(),
                format!("unknown GNSS σ source `{other}`"),
                Some(choices_help(other, &["file", "config"])),
            ),
        }
    }
    if let Some(t) = &n.time_tolerance_s {
        if t.get_ref().is_finite() && *t.get_ref() >= 0.0 {
            spec.time_tolerance_s = *t.get_ref();
        } else {
            v.report(
                t.span(),
                "`time_tolerance_s` must be non-negative seconds",
                None,
            );
        }
    }
    spec.velocity_update = n.velocity_update.unwrap_or(false);
    if let Some(a) = &n.attitude_sd_deg {
        if positive3(a.get_ref()) {
            spec.attitude_sd_rad = a.get_ref().map(f64::to_radians);
        } else {
            v.report(a.span(), "attitude σ must be positive degrees", None);
        }
    }
    if let Some(m) = &n.moving_speed_m_s {
        if m.get_ref().is_finite() && *m.get_ref() > 0.0 {
            spec.moving_speed_m_s = *m.get_ref();
        } else {
            v.report(
                m.span(),
                "`moving_speed_m_s` must be a positive speed",
                None,
            );
        }
    }
    if let Some(s) = n.start {
        spec.start = start_spec(v, s.into_inner());
    }
    if let Some(r) = n
        .rest_speed_m_s
        .as_ref()
        .and_then(|r| positive_at(v, r, "`rest_speed_m_s`"))
    {
        if r < spec.moving_speed_m_s {
            spec.rest_speed_m_s = r;
        } else {
            let span = n.rest_speed_m_s.as_ref().map(Spanned::span).expect("given");
            v.report(
                span,
                format!(
                    "`rest_speed_m_s` must be below the moving speed ({} m/s)",
                    spec.moving_speed_m_s
                ),
                None,
            );
        }
    }
    if let Some(b) = &n.bias_correction {
        spec.bias_correction = gyro_accel_pair(v, b, false);
    }
    if let Some(c) = &n.nhc {
        nhc(v, c.get_ref(), &mut spec.nhc);
    }
    if let Some(z) = &n.zupt {
        zupt(v, z.get_ref(), &mut spec.zupt);
    }
    if let Some(d) = &n.standstill {
        standstill(v, d.get_ref(), &mut spec.standstill);
    }
    if let Some(i) = n.initial {
        let i = i.into_inner();
        let [lat, lon, h] = i.position;
        let all_finite = [lat, lon, h]
            .iter()
            .chain(&i.velocity_ned_m_s)
            .chain(&i.rpy_deg)
            .chain([i.time_s.get_ref()])
            .all(|x| x.is_finite());
        if all_finite && lat.abs() < 90.0 {
            spec.initial = Some(InitialState {
                time_s: *i.time_s.get_ref(),
                state: NavState::from_euler(
                    Geodetic::from_degrees(lat, lon, h),
                    Vector3::from(i.velocity_ned_m_s),
                    i.rpy_deg.map(f64::to_radians),
                ),
            });
        } else {
            v.report(
                i.time_s.span(),
                "the initial state needs finite values and a latitude inside (−90°, 90°)",
                None,
            );
        }
    }
    spec
}

/// A lever arm of 3 finite components (forward, right, down in m), or a report at its span
/// naming `what`, with `help`.
fn lever_arm(v: &mut Validator, l: &Spanned<Vec<f64>>, what: &str, help: &str) -> Option<[f64; 3]> {
    match l.get_ref().as_slice() {
        [x, y, z] if [x, y, z].iter().all(|c| c.is_finite()) => Some([*x, *y, *z]),
        other => {
            v.report(
                l.span(),
                format!(
                    "{what} needs 3 finite components (forward, right, down in m), got {}",
                    other.len()
                ),
                Some(help.into()),
            );
            None
        }
    }
}

fn positive3(x: &[f64; 3]) -> bool {
    x.iter().all(|c| c.is_finite() && *c > 0.0)
}

/// A positive finite number, or a report at its span.
fn positive_at(v: &mut Validator, x: &Spanned<f64>, what: &str) -> Option<f64> {
    let ok = x.get_ref().is_finite() && *x.get_ref() > 0.0;
    if !ok {
        v.report(x.span(), format!("{what} must be positive"), None);
    }
    ok.then_some(*x.get_ref())
}

/// An update rate [Hz] → the interval between updates [s] (0 Hz: every IMU epoch).
fn rate_interval(v: &mut Validator, r: &Spanned<f64>) -> Option<f64> {
    let hz = *r.get_ref();
    if hz == 0.0 {
        return Some(0.0);
    }
    positive_at(
        v,
        r,
        "`rate_hz` (updates per second, 0 for every IMU epoch)",
    )
    .map(|hz| 1.0 / hz)
}

/// A quantity of dimension `dim` that must be positive, or a report at its span.
fn positive_quantity(v: &mut Validator, q: &Spanned<String>, dim: Dimension) -> Option<f64> {
    match parse_quantity_as(q.get_ref(), dim) {
        Ok(x) if x.is_finite() && x > 0.0 => Some(x),
        Ok(_) => {
            v.report(q.span(), "this must be positive", None);
            None
        }
        Err(e) => {
            v.report(q.span(), e.to_string(), None);
            None
        }
    }
}

/// `[unit.nav] nhc = { … }` over the defaults in `out`.
fn nhc(v: &mut Validator, r: &RawNhc, out: &mut NhcOptions) {
    if let Some(a) = &r.vehicle_rotation_deg {
        if a.get_ref().iter().all(|x| x.is_finite()) {
            out.vehicle_rpy_rad = a.get_ref().map(f64::to_radians);
        } else {
            v.report(
                a.span(),
                "the vehicle rotation needs finite angles [deg]",
                None,
            );
        }
    }
    if let Some(l) = &r.lever_arm_m
        && let Some(x) = lever_arm(
            v,
            l,
            "the NHC `lever_arm_m`",
            "the rear axle from the IMU, e.g. `lever_arm_m = [-1.2, 0.0, 0.65]`",
        )
    {
        out.lever_b_m = x;
    }
    if let Some(s) = &r.sigma_m_s {
        if s.get_ref().iter().all(|x| x.is_finite() && *x > 0.0) {
            out.sd_m_s = *s.get_ref();
        } else {
            v.report(
                s.span(),
                "NHC σ (lateral, vertical) must be positive m/s",
                None,
            );
        }
    }
    if let Some(i) = r.rate_hz.as_ref().and_then(|h| rate_interval(v, h)) {
        out.interval_s = i;
    }
}

/// `[unit.nav] zupt = { … }` over the defaults in `out`.
fn zupt(v: &mut Validator, r: &RawZupt, out: &mut ZuptOptions) {
    if let Some(x) = r
        .velocity_sigma_m_s
        .as_ref()
        .and_then(|x| positive_at(v, x, "`velocity_sigma_m_s`"))
    {
        out.vel_sd_m_s = x;
    }
    if let Some(q) = &r.rate_sigma {
        out.rate_sd_rad_s = if q.get_ref() == "none" {
            None
        } else {
            positive_quantity(v, q, Dimension::ANGULAR_RATE).or(out.rate_sd_rad_s)
        };
    }
    if let Some(i) = r.rate_hz.as_ref().and_then(|h| rate_interval(v, h)) {
        out.interval_s = i;
    }
}

/// `[unit.nav] standstill = { … }` over the defaults in `out`.
fn standstill(v: &mut Validator, r: &RawStandstill, out: &mut StandstillOptions) {
    for (slot, x, what) in [
        (&mut out.smoothing_s, &r.smoothing_s, "`smoothing_s`"),
        (&mut out.window_s, &r.window_s, "`window_s`"),
    ] {
        if let Some(x) = x.as_ref().and_then(|x| positive_at(v, x, what)) {
            *slot = x;
        }
    }
    if let Some(m) = &r.min_duration_s {
        if m.get_ref().is_finite() && *m.get_ref() >= 0.0 {
            out.min_duration_s = *m.get_ref();
        } else {
            v.report(
                m.span(),
                "`min_duration_s` must be non-negative seconds",
                None,
            );
        }
    }
    for (slot, q, dim) in [
        (&mut out.accel_sd_m_s2, &r.accel_sd, Dimension::ACCELERATION),
        (&mut out.gyro_sd_rad_s, &r.gyro_sd, Dimension::ANGULAR_RATE),
    ] {
        if let Some(x) = q.as_ref().and_then(|q| positive_quantity(v, q, dim)) {
            *slot = x;
        }
    }
}

/// Validate the navigation tables; `None` without filters (after reporting tables that need
/// them).
pub(crate) fn navigation_spec(
    v: &mut Validator,
    raw: RawNavigation,
    cx: &Context<'_>,
) -> Option<NavigationSpec> {
    if raw.filters.is_empty() {
        for span in [
            raw.trajectory.as_ref().map(Spanned::span),
            raw.outages.as_ref().map(Spanned::span),
        ]
        .into_iter()
        .flatten()
        {
            v.report(
                span,
                "this table needs at least one `[filter.<name>]` to navigate with",
                Some("add e.g. `[filter.standard]` with `errors = \"acf\"`".into()),
            );
        }
        return None;
    }
    let first_filter_span = raw
        .filters
        .values()
        .next()
        .map(Spanned::span)
        .expect("not empty");
    let simulated = raw.trajectory.as_ref().and_then(|t| trajectory(v, t));
    let drives = drives(v, raw.trajectory.as_ref(), cx);
    let duration = simulated.as_ref().map(|s| s.trajectory.duration_s());
    let parsed_outages = match raw.outages {
        Some(o) => outages(v, o, duration),
        None => Some((
            vec![OutageSetSpec {
                id: SINGLE_SET_ID.to_owned(),
                title: None,
                plan: OutagePlan::None,
            }],
            0.0,
        )),
    };
    let set_ids: Vec<String> = parsed_outages
        .iter()
        .flat_map(|(sets, _)| sets.iter().map(|s| s.id.clone()))
        .collect();
    let filters: Vec<FilterSpec> = raw
        .filters
        .into_iter()
        .filter_map(|(name, f)| filter(v, name, f, &drives, &set_ids, cx))
        .collect();
    let (outage_sets, convergence_s) = parsed_outages?;
    if drives.is_empty() {
        v.report(
            first_filter_span,
            "no drive to run the filters on",
            Some(
                "give a unit `[unit.dynamic]` and `[unit.gnss]`, or add `[trajectory]` for a simulated drive"
                    .into(),
            ),
        );
        return None;
    }
    Some(NavigationSpec {
        drives,
        simulated,
        filters,
        outages: outage_sets[0].plan.clone(),
        outage_sets,
        convergence_s,
    })
}

/// `[trajectory]` → the simulated drive.
fn trajectory(v: &mut Validator, t: &Spanned<RawTrajectory>) -> Option<SimulatedDrive> {
    let t = t.get_ref();
    let profile = t.profile.get_ref();
    if !one_of(v, &t.profile, &PROFILES, "trajectory profile") {
        return None;
    }
    let [lat, lon, h] = t.start.as_ref().map_or(DEFAULT_START, |s| *s.get_ref());
    if !(lat.abs() < 89.0 && lon.is_finite() && h.is_finite()) {
        let span = t.start.as_ref().map_or(t.profile.span(), Spanned::span);
        v.report(
            span,
            "the start must be [latitude deg, longitude deg, height m] away from the poles",
            None,
        );
    }
    let mut spec = TrajectorySpec::straight_with_turns(0.0, Geodetic::from_degrees(lat, lon, h));
    if let Some(heading) = t.heading_deg {
        spec.initial_heading_rad = heading.to_radians();
    }
    if let Some(k) = &t.pitch_per_accel_deg {
        if k.get_ref().is_finite() {
            spec.pitch_per_accel_rad = k.get_ref().to_radians();
        } else {
            v.report(
                k.span(),
                "`pitch_per_accel_deg` must be a finite angle per m/s²",
                None,
            );
        }
    }
    if let Some(d) = &t.duration_s {
        let full = spec.duration_s();
        if d.get_ref().is_finite() && *d.get_ref() > 0.0 && *d.get_ref() <= full {
            spec = spec.cut_to(*d.get_ref());
        } else {
            v.report(
                d.span(),
                format!("`duration_s` must lie in (0, {full}] s for profile `{profile}`"),
                None,
            );
        }
    }
    let mut rate = |r: &Spanned<f64>, key: &str| {
        let ok = r.get_ref().is_finite() && *r.get_ref() > 0.0;
        if !ok {
            v.report(
                r.span(),
                format!("`{key}` must be a positive rate in Hz"),
                None,
            );
        }
        ok
    };
    let rates_ok = rate(&t.imu_rate_hz, "imu_rate_hz") & rate(&t.gnss_rate_hz, "gnss_rate_hz");
    let sd = t
        .gnss_sigma_m
        .as_ref()
        .map_or([0.5, 0.5, 1.0], |s| *s.get_ref());
    if !sd.iter().all(|x| x.is_finite() && *x >= 0.0) {
        let span = t.gnss_sigma_m.as_ref().map(Spanned::span).expect("given");
        v.report(span, "GNSS σ must be non-negative metres", None);
    }
    rates_ok.then(|| SimulatedDrive {
        trajectory: spec,
        imu_rate_hz: *t.imu_rate_hz.get_ref(),
        gnss_rate_hz: *t.gnss_rate_hz.get_ref(),
        gnss_sd_ned_m: sd,
        seed: t.seed.unwrap_or(0),
    })
}

/// The static sampling rate [Hz] of a unit's static log, when known before reading it.
fn static_rate(u: &UnitSpec) -> Option<f64> {
    match u.static_log.as_ref()? {
        ImuSource::Simulated(s) => Some(s.rate_hz),
        ImuSource::File { spec, .. } => spec.rate_hz,
    }
}

/// The drives: every unit's recorded dynamic log, and the simulated drive.
fn drives(
    v: &mut Validator,
    t: Option<&Spanned<RawTrajectory>>,
    cx: &Context<'_>,
) -> Vec<DriveSpec> {
    let mut drives = Vec::new();
    for u in cx.units {
        if u.dynamic.is_none() {
            continue;
        }
        if u.gnss.is_none() {
            v.report(
                cx.unit_spans[&u.id].clone(),
                format!(
                    "unit `{}` has a dynamic log but no `[unit.gnss]` to navigate with",
                    u.id
                ),
                Some("add `[unit.gnss]` with the GNSS solution of the drive".into()),
            );
            continue;
        }
        drives.push(DriveSpec {
            unit: u.id.clone(),
            source: DriveSource::Recorded,
        });
    }
    let Some(t) = t else { return drives };
    let imu_rate = *t.get_ref().imu_rate_hz.get_ref();
    match &t.get_ref().noise_from {
        Some(n) => match cx.units.iter().find(|u| &u.id == n.get_ref()) {
            Some(u) if u.static_log.is_some() => {
                // Recorded noise is added sample by sample: a log at another rate would need
                // resampling, which cannot create (or honestly remove) the noise above its
                // Nyquist frequency. Models are carried to the drive's rate instead.
                if let Some(r) = static_rate(u)
                    && (r - imu_rate).abs() > 1e-9 * imu_rate
                {
                    v.report(
                        n.span(),
                        format!(
                            "unit `{}`'s static log is sampled at {r} Hz but the drive's IMU at {imu_rate} Hz; the recorded noise is never resampled",
                            u.id
                        ),
                        Some(format!("set `imu_rate_hz = {r}`")),
                    );
                }
                drives.push(DriveSpec {
                    unit: u.id.clone(),
                    source: DriveSource::SimulatedRecordedNoise {
                        noise_unit: u.id.clone(),
                    },
                });
            }
            Some(u) => v.report(
                n.span(),
                format!("unit `{}` has no static log to take noise from", u.id),
                None,
            ),
            None => unknown_unit(v, n, cx),
        },
        None => {
            let mut any = false;
            for u in cx.units.iter().filter(|u| u.dynamic.is_none()) {
                if let Some(ImuSource::Simulated(_)) = &u.static_log {
                    // Models are carried to the drive's rate (physical coefficients kept).
                    any = true;
                    drives.push(DriveSpec {
                        unit: u.id.clone(),
                        source: DriveSource::SimulatedModelNoise,
                    });
                }
            }
            if !any {
                v.report(
                    t.span(),
                    "the simulated drive has no noise source",
                    Some(
                        "set `noise_from = \"<unit>\"` (a unit with a static log), or give a unit a `[unit.static.simulate]` model"
                            .into(),
                    ),
                );
            }
        }
    }
    drives
}

fn unknown_unit(v: &mut Validator, name: &Spanned<String>, cx: &Context<'_>) {
    let ids: Vec<&str> = cx.units.iter().map(|u| u.id.as_str()).collect();
    v.report(
        name.span(),
        format!("no unit `{}`", name.get_ref()),
        Some(choices_help(name.get_ref(), &ids)),
    );
}

/// "did you mean `x`? allowed: a, b, c" for a value not among `allowed`.
fn choices_help(value: &str, allowed: &[&str]) -> String {
    let near = suggest(value, allowed)
        .map(|s| format!("did you mean `{s}`? "))
        .unwrap_or_default();
    format!("{near}allowed: {}", allowed.join(", "))
}

/// Whether `value` is one of `allowed`; reports an unknown `what` otherwise.
fn one_of(v: &mut Validator, value: &Spanned<String>, allowed: &[&str], what: &str) -> bool {
    let ok = allowed.contains(&value.get_ref().as_str());
    if !ok {
        v.report(
            value.span(),
            format!("unknown {what} `{}`", value.get_ref()),
            Some(choices_help(value.get_ref(), allowed)),
        );
    }
    ok
}

/// One `[filter.<name>]`.
fn filter(
    v: &mut Validator,
    name: String,
    raw: Spanned<RawFilter>,
    drives: &[DriveSpec],
    set_ids: &[String],
    cx: &Context<'_>,
) -> Option<FilterSpec> {
    let span = raw.span();
    let f = raw.into_inner();
    let kind = f.errors.get_ref().as_str();
    if !one_of(v, &f.errors, &ERRORS, "filter errors") {
        return None;
    }
    // The units whose results this variant reads.
    let sources: Vec<&UnitSpec> = match &f.models_from {
        Some(m) => match cx.units.iter().find(|u| &u.id == m.get_ref()) {
            Some(u) => vec![u],
            None => {
                unknown_unit(v, m, cx);
                return None;
            }
        },
        None => drives
            .iter()
            .filter_map(|d| cx.units.iter().find(|u| u.id == d.unit))
            .collect(),
    };
    let at = f
        .models_from
        .as_ref()
        .map_or(f.errors.span(), Spanned::span);
    let explicit = kind == "explicit";
    let covered = per_axis_models([&f.gyro, &f.accel], f.axis_models()).len() == 6;
    let given = [&f.gyro, &f.accel]
        .into_iter()
        .chain(f.axis_models())
        .find_map(Option::as_ref);
    match (explicit, covered, given) {
        (true, true, _) | (false, _, None) => {}
        (true, false, _) => v.report(
            span.clone(),
            "`errors = \"explicit\"` needs both a `gyro` and an `accel` model (or one per axis: `gyro_x`, …, `accel_z`)",
            Some("e.g. `gyro = { wn = \"0.3 deg/√h\", gm = [{ sigma = \"10 deg/h\", tau = \"300 s\" }] }`".into()),
        ),
        (false, _, Some(m)) => {
            v.report(
                m.span(),
                format!("`gyro`/`accel` models are read only with `errors = \"explicit\"`, not `{kind}`"),
                None,
            );
        }
    }
    if !explicit {
        for u in &sources {
            let bad = match kind {
                "simulated" => !matches!(u.static_log, Some(ImuSource::Simulated(_))),
                _ => u.static_log.is_none(),
            };
            if bad {
                let needs = if kind == "simulated" {
                    "a simulated static log (`[unit.static.simulate]`)"
                } else {
                    "a static log"
                };
                v.report(
                    at.clone(),
                    format!(
                        "`errors = \"{kind}\"` reads unit `{}`'s models, but it has no {needs}",
                        u.id
                    ),
                    Some(
                        "set `models_from` to a unit with one, or use `errors = \"explicit\"`"
                            .into(),
                    ),
                );
            }
        }
    }
    if kind == "selected" && !cx.has_models {
        v.report(
            f.errors.span(),
            "`errors = \"selected\"` needs the model selection of `[models]`",
            Some("add `[models]` with `set = \"paper-44\"` (or a list of models)".into()),
        );
    }
    if kind == "acf" && !cx.has_acf {
        v.report(
            f.errors.span(),
            "`errors = \"acf\"` needs the ACF analysis, which `[analysis.acf]` disables",
            None,
        );
    }
    let no_correlation = match &f.no_correlation {
        None => NoCorrelationPolicy::Allan,
        Some(p) if kind != "acf" => {
            v.report(
                p.span(),
                "`no_correlation` applies to `errors = \"acf\"` only",
                None,
            );
            NoCorrelationPolicy::Allan
        }
        Some(p) => match p.get_ref().as_str() {
            "allan" => NoCorrelationPolicy::Allan,
            "tentative" => NoCorrelationPolicy::Tentative,
            other => {
                v.report(
                    p.span(),
                    format!("unknown `no_correlation` policy `{other}`"),
                    Some("use `allan` (a first-order GM from the Allan variance) or `tentative` (the refused ACF fit)".into()),
                );
                NoCorrelationPolicy::Allan
            }
        },
    };
    let turn_on_bias_sd = f.turn_on_bias.as_ref().and_then(|t| turn_on_bias(v, t));
    let scale_factor = f
        .scale_factor
        .as_ref()
        .map_or([None, None], |s| scale_factor(v, s));
    let runs_on: Option<Vec<String>> = f.drives.as_ref().map(|list| {
        list.iter()
            .filter(|d| {
                let known = drives.iter().any(|x| x.unit == *d.get_ref());
                if !known {
                    let ids: Vec<&str> = drives.iter().map(|x| x.unit.as_str()).collect();
                    v.report(
                        d.span(),
                        format!("no drive `{}`", d.get_ref()),
                        Some(choices_help(d.get_ref(), &ids)),
                    );
                }
                known
            })
            .map(|d| d.get_ref().clone())
            .collect()
    });
    let (mut nhc, mut zupt) = (false, false);
    for c in f.constraints.iter().flatten() {
        match c.get_ref().as_str() {
            "nhc" => nhc = true,
            "zupt" => zupt = true,
            other => v.report(
                c.span(),
                format!("unknown constraint `{other}`"),
                Some(choices_help(other, &CONSTRAINTS)),
            ),
        }
    }
    let noise_scale = f
        .noise_scale
        .as_ref()
        .map_or(Some(1.0), |k| positive_at(v, k, "`noise_scale`"))
        .unwrap_or(1.0);
    let tune = f.tune.as_ref().and_then(|t| tune(v, t, set_ids));
    if let (Some(_), Some(k)) = (&tune, &f.noise_scale) {
        v.report(
            k.span(),
            "`noise_scale` and `tune` exclude each other: the tuning chooses the factor",
            None,
        );
    }
    let errors = match kind {
        "acf" => FilterErrors::Acf(no_correlation),
        "selected" => FilterErrors::Selected,
        "simulated" => FilterErrors::Simulated,
        _ => FilterErrors::Explicit(Box::new(explicit_models(v, &f)?)),
    };
    Some(FilterSpec {
        name,
        errors,
        models_from: f.models_from.map(Spanned::into_inner),
        drives: runs_on,
        turn_on_bias_sd,
        scale_factor,
        noise_scale,
        tune,
        nhc,
        zupt,
    })
}

/// `tune = { noise_scale = [..], sets, share }` → the tuning of a variant: positive factors
/// (sorted), known outage sets of `set_ids`, a share in (0, 1].
fn tune(v: &mut Validator, t: &Spanned<RawTune>, set_ids: &[String]) -> Option<TuneSpec> {
    let t = t.get_ref();
    let grid = t.noise_scale.get_ref();
    if grid.is_empty() || grid.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        v.report(
            t.noise_scale.span(),
            "`tune.noise_scale` must list positive factors",
            Some("e.g. `noise_scale = [1, 2, 5, 10, 20, 50]`".into()),
        );
        return None;
    }
    let mut noise_scales = grid.clone();
    noise_scales.sort_by(f64::total_cmp);
    noise_scales.dedup();
    let share = match &t.share {
        Some(s) if !(*s.get_ref() > 0.0 && *s.get_ref() <= 1.0) => {
            v.report(s.span(), "`share` must lie in (0, 1]", None);
            return None;
        }
        Some(s) => *s.get_ref(),
        None => 0.9,
    };
    let mut ok = true;
    let sets = t.sets.as_ref().map(|list| {
        list.iter()
            .map(|s| {
                if !set_ids.contains(s.get_ref()) {
                    ok = false;
                    let ids: Vec<&str> = set_ids.iter().map(String::as_str).collect();
                    v.report(
                        s.span(),
                        format!("no outage set `{}`", s.get_ref()),
                        Some(choices_help(s.get_ref(), &ids)),
                    );
                }
                s.get_ref().clone()
            })
            .collect()
    });
    ok.then_some(TuneSpec {
        noise_scales,
        sets,
        share,
    })
}

/// `scale_factor = { gyro_ppm, accel_ppm, tau_s }` → the options per sensor (gyro, accel).
fn scale_factor(v: &mut Validator, s: &Spanned<RawScaleFactor>) -> [Option<ScaleFactorOptions>; 2] {
    let r = s.get_ref();
    let positive = |v: &mut Validator, x: &Spanned<f64>, what: &str| {
        let ok = x.get_ref().is_finite() && *x.get_ref() > 0.0;
        if !ok {
            v.report(x.span(), format!("{what} must be a positive number"), None);
        }
        ok.then_some(*x.get_ref())
    };
    let corr_time_s = r.tau_s.as_ref().and_then(|t| positive(v, t, "`tau_s` [s]"));
    if r.gyro_ppm.is_none() && r.accel_ppm.is_none() {
        v.report(
            s.span(),
            "`scale_factor` names no sensor",
            Some("e.g. `scale_factor = { gyro_ppm = 1000, accel_ppm = 1000 }`".into()),
        );
    }
    [&r.gyro_ppm, &r.accel_ppm].map(|ppm| {
        let ppm = positive(v, ppm.as_ref()?, "a scale-factor σ [ppm]")?;
        Some(ScaleFactorOptions {
            sd: ppm * 1e-6,
            corr_time_s,
        })
    })
}

/// The explicit models of the six channels (gyro x … accel z), per-sample at
/// [`EXPLICIT_DT_S`]: each axis' own (`gyro_x`, …) or else its sensor's.
fn explicit_models(v: &mut Validator, f: &RawFilter) -> Option<[Vec<Process>; 6]> {
    let mut per_axis = Vec::new();
    for (id, m) in per_axis_models([&f.gyro, &f.accel], f.axis_models()) {
        if let Some(b) = &m.get_ref().bias {
            v.report(
                b.span(),
                "a filter model has no constant `bias`",
                Some("a bias the filter should estimate is a `turn_on_bias` of the variant".into()),
            );
            return None;
        }
        let (_, terms) = axis_model(v, id.sensor, m.get_ref())?;
        let model = processes(&terms, EXPLICIT_DT_S);
        if model.is_empty() {
            v.report(m.span(), "this model has no process", None);
            return None;
        }
        per_axis.push(model);
    }
    per_axis.try_into().ok()
}

/// `turn_on_bias = { gyro, accel }` → [gyro rad/s, accel m/s²].
fn turn_on_bias(v: &mut Validator, t: &Spanned<RawTurnOnBias>) -> Option<[f64; 2]> {
    gyro_accel_pair(v, t, true)
}

/// `{ gyro, accel }` → [gyro rad/s, accel m/s²], positive σ (`sigma`) or any finite value.
fn gyro_accel_pair(v: &mut Validator, t: &Spanned<RawTurnOnBias>, sigma: bool) -> Option<[f64; 2]> {
    let t = t.get_ref();
    let mut out = [0.0; 2];
    let mut ok = true;
    for (slot, (q, dim)) in out.iter_mut().zip([
        (&t.gyro, Dimension::ANGULAR_RATE),
        (&t.accel, Dimension::ACCELERATION),
    ]) {
        match parse_quantity_as(q.get_ref(), dim) {
            Ok(x) if x.is_finite() && (x > 0.0 || !sigma) => *slot = x,
            Ok(_) => {
                let what = if sigma {
                    "a turn-on bias σ must be positive"
                } else {
                    "a bias correction must be finite"
                };
                v.report(q.span(), what, None);
                ok = false;
            }
            Err(e) => {
                v.report(q.span(), e.to_string(), None);
                ok = false;
            }
        }
    }
    ok.then_some(out)
}

/// The id of the single set of an `[outages]` table without `[[outages.set]]`.
pub(crate) const SINGLE_SET_ID: &str = "outages";

/// `[outages]` → the outage sets (the primary one first) and the convergence time; windows
/// are checked against the drive's `duration_s` when it is known now (simulated drives).
fn outages(
    v: &mut Validator,
    raw: Spanned<RawOutages>,
    duration: Option<f64>,
) -> Option<(Vec<OutageSetSpec>, f64)> {
    let o = raw.into_inner();
    let convergence = match &o.convergence_s {
        Some(c) if !(c.get_ref().is_finite() && *c.get_ref() >= 0.0) => {
            v.report(
                c.span(),
                "`convergence_s` must be non-negative seconds",
                None,
            );
            0.0
        }
        Some(c) => *c.get_ref(),
        None => 0.0,
    };
    let cx = (convergence, duration);
    let mut sets = match o.set {
        None => vec![OutageSetSpec {
            id: SINGLE_SET_ID.to_owned(),
            title: None,
            plan: plan(v, o.windows_s, o.windows_gps_sow, o.schedule, cx, None)?,
        }],
        Some(list) => {
            if let Some(x) = [
                o.windows_s.as_ref().map(Spanned::span),
                o.windows_gps_sow.as_ref().map(Spanned::span),
                o.schedule.as_ref().map(Spanned::span),
            ]
            .into_iter()
            .flatten()
            .next()
            {
                v.report(
                    x,
                    "with `[[outages.set]]` every set holds its own windows or schedule",
                    Some("move this key into a `[[outages.set]]`".into()),
                );
                return None;
            }
            let mut sets: Vec<OutageSetSpec> = Vec::new();
            for item in list {
                let item_span = item.span();
                let RawOutageSet {
                    id,
                    title,
                    windows_s,
                    windows_gps_sow,
                    schedule,
                } = item.into_inner();
                if sets.iter().any(|s| s.id == *id.get_ref()) {
                    v.report(
                        id.span(),
                        format!("a second outage set `{}`", id.get_ref()),
                        None,
                    );
                    continue;
                }
                if let Some(plan) = plan(
                    v,
                    windows_s,
                    windows_gps_sow,
                    schedule,
                    cx,
                    Some(&item_span),
                ) {
                    sets.push(OutageSetSpec {
                        id: id.into_inner(),
                        title,
                        plan,
                    });
                }
            }
            sets
        }
    };
    if let Some(p) = &o.primary {
        match sets.iter().position(|s| s.id == *p.get_ref()) {
            Some(i) => {
                let primary = sets.remove(i);
                sets.insert(0, primary);
            }
            None => {
                let ids: Vec<&str> = sets.iter().map(|s| s.id.as_str()).collect();
                v.report(
                    p.span(),
                    format!("no outage set `{}`", p.get_ref()),
                    Some(choices_help(p.get_ref(), &ids)),
                );
            }
        }
    }
    if sets.is_empty() {
        return None;
    }
    Some((sets, convergence))
}

/// One set's windows (in s from the start, or in GPS seconds of week) or schedule;
/// `set_span` is that of a `[[outages.set]]` (which must define one), `None` for the single
/// set of `[outages]` (which may define none).
fn plan(
    v: &mut Validator,
    windows_s: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    windows_gps_sow: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    schedule: Option<Spanned<RawSchedule>>,
    (convergence, duration): (f64, Option<f64>),
    set_span: Option<&Range<usize>>,
) -> Option<OutagePlan> {
    let given = [
        windows_s.as_ref().map(Spanned::span),
        windows_gps_sow.as_ref().map(Spanned::span),
        schedule.as_ref().map(Spanned::span),
    ];
    if let Some(second) = given.iter().flatten().nth(1) {
        v.report(
            second.clone(),
            "an outage set takes one of `windows_s`, `windows_gps_sow` and `schedule`",
            None,
        );
        return None;
    }
    let plan = match (windows_s, windows_gps_sow, schedule) {
        (Some(w), None, None) => windows(v, &w, TimeOrigin::DataStart, convergence, duration),
        (None, Some(w), None) => windows(v, &w, TimeOrigin::GpsSecondsOfWeek, 0.0, None),
        (None, None, Some(s)) => OutagePlan::Schedule(self::schedule(v, s, convergence, duration)?),
        (None, None, None) => match set_span {
            Some(span) => {
                v.report(
                    span.clone(),
                    "this outage set has no `windows_s`, `windows_gps_sow` or `schedule`",
                    None,
                );
                return None;
            }
            None => OutagePlan::None,
        },
        _ => unreachable!("two definitions were reported above"),
    };
    Some(plan)
}

/// Explicit windows `[[start, end], …]` in `origin`; checked for order, and (from the start
/// of the drive) against the convergence time and a known duration.
fn windows(
    v: &mut Validator,
    w: &Spanned<Vec<Spanned<[f64; 2]>>>,
    origin: TimeOrigin,
    convergence: f64,
    duration: Option<f64>,
) -> OutagePlan {
    let mut windows: Vec<OutageWindow> = Vec::new();
    for item in w.get_ref() {
        let [a, b] = *item.get_ref();
        let previous_end = windows.last().map_or(f64::NEG_INFINITY, |w| w.end_s);
        let problem = if !(a.is_finite() && b.is_finite() && a < b) {
            Some("an outage is [start, end] with start < end".to_owned())
        } else if a < previous_end {
            Some(format!(
                "this outage starts before the previous one ends ({previous_end} s)"
            ))
        } else if origin == TimeOrigin::GpsSecondsOfWeek && !(0.0..604_800.0).contains(&a) {
            Some(format!("{a} s is not a GPS second of week (0 to 604800 s)"))
        } else if origin == TimeOrigin::DataStart && a < convergence {
            Some(format!(
                "this outage starts at {a} s, before the end of the {convergence} s convergence period"
            ))
        } else {
            duration.filter(|d| b > *d).map(|d| {
                format!("this outage ends at {b} s, after the end of the {d} s simulated drive")
            })
        };
        match problem {
            Some(message) => v.report(item.span(), message, None),
            None => windows.push(OutageWindow {
                start_s: a,
                end_s: b,
            }),
        }
    }
    OutagePlan::Windows { windows, origin }
}

fn schedule(
    v: &mut Validator,
    s: Spanned<RawSchedule>,
    convergence: f64,
    duration: Option<f64>,
) -> Option<OutageSchedule> {
    let span = s.span();
    let s = s.into_inner();
    let nonneg = |x: &Spanned<f64>| x.get_ref().is_finite() && *x.get_ref() >= 0.0;
    let length = *s.length_s.get_ref();
    if !(length.is_finite() && length > 0.0) {
        v.report(
            s.length_s.span(),
            "`length_s` must be positive seconds",
            None,
        );
        return None;
    }
    let (first, origin) = match (&s.start_s, &s.first_gps_sow) {
        (Some(x), None) => (x, TimeOrigin::DataStart),
        (None, Some(x)) => (x, TimeOrigin::GpsSecondsOfWeek),
        _ => {
            v.report(
                span,
                "a schedule takes exactly one of `start_s` (after the start of the drive) and `first_gps_sow` (GPS seconds of week)",
                Some("e.g. `schedule = { first_gps_sow = 243298.499, length_s = 15, every_s = 45, end_margin_s = 30 }`".into()),
            );
            return None;
        }
    };
    for x in [Some(first), s.end_margin_s.as_ref(), s.gap_s.as_ref()]
        .into_iter()
        .flatten()
    {
        if !nonneg(x) {
            v.report(x.span(), "this must be non-negative seconds", None);
            return None;
        }
    }
    let start = *first.get_ref();
    if origin == TimeOrigin::GpsSecondsOfWeek && start >= 604_800.0 {
        v.report(
            first.span(),
            format!("{start} s is not a GPS second of week (0 to 604800 s)"),
            None,
        );
        return None;
    }
    if origin == TimeOrigin::DataStart && start < convergence {
        v.report(
            first.span(),
            format!("the first outage starts at {start} s, before the end of the {convergence} s convergence period"),
            None,
        );
    }
    let spacing = match (&s.every_s, &s.gap_s) {
        (Some(p), None) if p.get_ref().is_finite() && *p.get_ref() >= length => {
            Spacing::Period(*p.get_ref())
        }
        (Some(p), None) => {
            v.report(
                p.span(),
                format!("`every_s` (start to start) must be at least the {length} s length"),
                None,
            );
            return None;
        }
        (None, Some(g)) => Spacing::Gap(*g.get_ref()),
        _ => {
            v.report(
                span,
                "a schedule takes exactly one of `every_s` (start to start) and `gap_s` (GNSS between outages)",
                Some("e.g. `schedule = { start_s = 40, length_s = 15, gap_s = 30, end_margin_s = 30 }`".into()),
            );
            return None;
        }
    };
    let margin = s.end_margin_s.as_ref().map_or(0.0, |m| *m.get_ref());
    if let Some(d) = duration
        && origin == TimeOrigin::DataStart
        && start + length > d - margin
    {
        v.report(
            first.span(),
            format!("no outage fits: the first would end at {} s, after {} s (the {d} s drive less the end margin)", start + length, d - margin),
            None,
        );
    }
    Some(OutageSchedule {
        first_start_s: start,
        origin,
        lengths_s: vec![length],
        spacing,
        end_margin_s: margin,
        max_count: s.count.map(|c| c.into_inner() as usize),
    })
}

#[cfg(test)]
mod tests {
    use crate::config::pipeline::OutagePlan;
    use crate::config::{ConfigError, parse};
    use crate::nav::outage::{Spacing, TimeOrigin};

    /// A unit with a simulated static log and a simulated 600 s drive, plus `extra`.
    fn pipeline(extra: &str) -> String {
        format!(
            r#"
[pipeline]
name = "t"

[[unit]]
id = "a"
[unit.static.simulate]
rate_hz = 100
duration_s = 60
[unit.static.simulate.gyro]
wn = "0.3 deg/√h"
[unit.static.simulate.accel]
wn = "0.05 m/s/√h"

[trajectory]
profile = "straight-with-turns"
duration_s = 600
imu_rate_hz = 100
gnss_rate_hz = 1
{extra}
"#
        )
    }

    /// The messages of the diagnostics, with their 1-based line.
    fn errors(text: &str) -> Vec<(String, usize)> {
        match parse(
            text,
            "t.toml",
            std::path::Path::new("."),
            &Default::default(),
        ) {
            Ok(_) => Vec::new(),
            Err(ConfigError::Invalid { diagnostics, .. }) => diagnostics
                .into_iter()
                .map(|d| (d.message, d.line_col.map_or(0, |l| l.0)))
                .collect(),
            Err(e) => panic!("{e}"),
        }
    }

    /// The pipeline of a valid text.
    fn parsed(text: &str) -> crate::config::Pipeline {
        parse(
            text,
            "t.toml",
            std::path::Path::new("."),
            &Default::default(),
        )
        .unwrap()
    }

    fn line_of(text: &str, needle: &str) -> usize {
        text.lines().position(|l| l.contains(needle)).unwrap() + 1
    }

    #[test]
    fn a_valid_navigation_pipeline_resolves_drives_filters_and_windows() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\n[filter.true]\nerrors = \"simulated\"\nturn_on_bias = { gyro = \"36 deg/h\", accel = \"1 mg\" }\n[outages]\nwindows_s = [[200, 260]]\nconvergence_s = 100",
        );
        let nav = parsed(&text).navigation.unwrap();
        assert_eq!(nav.drives.len(), 1);
        assert_eq!(nav.drives[0].unit, "a");
        // Filters in name order; 36 deg/h = 1e-2 deg/s = 1.745329e-4 rad/s, 1 mg = 9.80665e-3 m/s².
        assert_eq!(nav.filters[0].name, "std");
        let [g, a] = nav.filters[1].turn_on_bias_sd.unwrap();
        assert!((g - 36f64.to_radians() / 3600.0).abs() < 1e-15);
        assert!((a - 9.80665e-3).abs() < 1e-15);
        assert_eq!(nav.simulated.unwrap().trajectory.duration_s(), 600.0);
    }

    #[test]
    fn models_go_to_another_rate_but_recorded_noise_does_not() {
        // A simulated model at 100 Hz drives a 200 Hz IMU (its coefficients are carried over).
        let models = pipeline("[filter.std]\nerrors = \"acf\"")
            .replace("imu_rate_hz = 100", "imu_rate_hz = 200");
        assert_eq!(errors(&models), Vec::new());
        // The recorded 100 Hz noise of a unit cannot be added to 200 Hz samples.
        let recorded = models.replace("gnss_rate_hz = 1", "gnss_rate_hz = 1\nnoise_from = \"a\"");
        let e = errors(&recorded);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].0
                .contains("sampled at 100 Hz but the drive's IMU at 200 Hz; the recorded noise"),
            "{e:?}"
        );
        assert_eq!(e[0].1, line_of(&recorded, "noise_from"));
    }

    #[test]
    fn an_outage_outside_the_simulated_drive_is_located() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\n[outages]\nwindows_s = [[200, 260], [580, 640]]",
        );
        let e = errors(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].0.contains("ends at 640 s, after the end of the 600 s"),
            "{e:?}"
        );
        assert_eq!(e[0].1, line_of(&text, "windows_s"));
        // Before the convergence period, and overlapping.
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\n[outages]\nwindows_s = [[50, 100], [300, 360], [350, 400]]\nconvergence_s = 120",
        );
        let e = errors(&text);
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(
            e[0].0.contains("before the end of the 120 s convergence"),
            "{e:?}"
        );
        assert!(
            e[1].0.contains("before the previous one ends (360 s)"),
            "{e:?}"
        );
    }

    #[test]
    fn an_unknown_models_from_unit_is_located_with_a_suggestion() {
        let text = pipeline("[filter.std]\nerrors = \"acf\"\nmodels_from = \"b\"");
        let e = errors(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].0, "no unit `b`");
        assert_eq!(e[0].1, line_of(&text, "models_from"));
    }

    #[test]
    fn selected_needs_models_and_explicit_needs_both_sensors() {
        let text = pipeline("[filter.ext]\nerrors = \"selected\"");
        let e = errors(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].0.contains("needs the model selection of `[models]`"),
            "{e:?}"
        );
        assert_eq!(e[0].1, line_of(&text, "selected"));
        let text = pipeline("[filter.ds]\nerrors = \"explicit\"\ngyro = { wn = \"0.3 deg/√h\" }");
        let e = errors(&text);
        assert!(
            e[0].0.contains("needs both a `gyro` and an `accel`"),
            "{e:?}"
        );
    }

    /// The snippet of docs/navigation-study.md (the paper's Table 2 standard filter) parses to
    /// the printed β per axis and σ_GM = 1 deg/h (gyros) and 1 m/s² (accelerometers), with the
    /// simulated IMU's white noise; converted by hand: 1 deg/h = π/180/3600 rad/s,
    /// 0.15 deg/√h = 0.15·π/180/60 rad/√s, 0.03 m/s/√h = 0.03/60 m/s/√s.
    #[test]
    fn table_2_standard_filter_parses_to_the_printed_values() {
        use crate::config::pipeline::{EXPLICIT_DT_S, FilterErrors};
        use crate::stochastic::physical_model::PhysicalTerm;
        let doc = include_str!("../../docs/navigation-study.md");
        let block = doc
            .split("<!-- table2-standard")
            .nth(1)
            .and_then(|rest| rest.split("```toml\n").nth(1))
            .and_then(|rest| rest.split("```").next())
            .expect("the Table 2 snippet");
        let nav = parsed(&pipeline(block)).navigation.unwrap();
        let filter = &nav.filters[0];
        assert_eq!(filter.name, "table2");
        let FilterErrors::Explicit(models) = &filter.errors else {
            panic!("{:?}", filter.errors)
        };
        let deg_h = std::f64::consts::PI / 180.0 / 3600.0;
        let printed_beta = [
            0.00021,
            0.0002,
            0.005197,
            0.000115275,
            0.0001579941,
            0.00090662653,
        ];
        let sigma = [deg_h, deg_h, deg_h, 1.0, 1.0, 1.0];
        let wn = [
            0.15f64.to_radians() / 60.0,
            0.15f64.to_radians() / 60.0,
            0.18f64.to_radians() / 60.0,
            0.03 / 60.0,
            0.03 / 60.0,
            0.04 / 60.0,
        ];
        for c in 0..6 {
            assert_eq!(models[c].len(), 2, "channel {c}: {:?}", models[c]);
            for p in &models[c] {
                match p.physical_term(EXPLICIT_DT_S).unwrap() {
                    PhysicalTerm::GaussMarkov {
                        beta_per_s,
                        sigma: s,
                    } => {
                        assert!((beta_per_s / printed_beta[c] - 1.0).abs() < 1e-7, "{c}");
                        assert!((s / sigma[c] - 1.0).abs() < 1e-12, "{c}: {s}");
                    }
                    PhysicalTerm::WhiteNoise { density } => {
                        assert!((density / wn[c] - 1.0).abs() < 1e-12, "{c}: {density}");
                    }
                    other => panic!("{other:?}"),
                }
            }
        }
    }

    #[test]
    fn a_lever_arm_needs_three_components() {
        let text = pipeline("[filter.std]\nerrors = \"acf\"").replace(
            "[trajectory]",
            "[unit.nav]\nlever_arm_m = [0.1, 0.2]\n[trajectory]",
        );
        let e = errors(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].0.contains("needs 3 finite components"), "{e:?}");
        assert_eq!(e[0].1, line_of(&text, "lever_arm_m"));
    }

    #[test]
    fn outage_sets_in_gps_seconds_of_week_and_the_primary_first() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\n[outages]\nprimary = \"b\"\n\
             [[outages.set]]\nid = \"a\"\nschedule = { first_gps_sow = 243298.499, length_s = 15, every_s = 45, end_margin_s = 30 }\n\
             [[outages.set]]\nid = \"b\"\ntitle = \"two windows\"\nwindows_gps_sow = [[243300, 243330], [243400, 243460]]",
        );
        let p = parse(
            &text,
            "t.toml",
            std::path::Path::new("."),
            &Default::default(),
        )
        .unwrap();
        let nav = p.navigation.unwrap();
        let ids: Vec<&str> = nav.outage_sets.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["b", "a"]);
        assert_eq!(nav.outages, nav.outage_sets[0].plan);
        match &nav.outage_sets[1].plan {
            OutagePlan::Schedule(s) => {
                assert_eq!(s.origin, TimeOrigin::GpsSecondsOfWeek);
                assert_eq!(s.first_start_s, 243298.499);
                assert_eq!(s.spacing, Spacing::Period(45.0));
            }
            other => panic!("{other:?}"),
        }
        match &nav.outage_sets[0].plan {
            OutagePlan::Windows { windows, origin } => {
                assert_eq!(*origin, TimeOrigin::GpsSecondsOfWeek);
                assert_eq!(windows.len(), 2);
                assert_eq!(windows[1].length_s(), 60.0);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn outage_set_mistakes_point_at_their_line() {
        // An unknown primary, a set with two definitions, a second of week out of range,
        // and a schedule with both starts.
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\n[outages]\nprimary = \"c\"\n\
             [[outages.set]]\nid = \"a\"\nwindows_s = [[100, 130]]\nwindows_gps_sow = [[243300, 243330]]\n\
             [[outages.set]]\nid = \"b\"\nwindows_gps_sow = [[700000, 700030]]\n\
             [[outages.set]]\nid = \"d\"\nschedule = { start_s = 10, first_gps_sow = 5, length_s = 15, every_s = 45 }",
        );
        let e = errors(&text);
        assert_eq!(e.len(), 4, "{e:?}");
        assert!(
            e[0].0
                .contains("takes one of `windows_s`, `windows_gps_sow` and `schedule`"),
            "{e:?}"
        );
        assert_eq!(e[0].1, line_of(&text, "windows_gps_sow = [[243300"));
        assert!(e[1].0.contains("is not a GPS second of week"), "{e:?}");
        assert_eq!(e[1].1, line_of(&text, "700000"));
        assert!(e[2].0.contains("exactly one of `start_s`"), "{e:?}");
        assert_eq!(e[2].1, line_of(&text, "first_gps_sow = 5"));
        assert_eq!(e[3].0, "no outage set `c`");
        assert_eq!(e[3].1, line_of(&text, "primary"));
    }

    #[test]
    fn constraint_and_tuning_mistakes_point_at_their_line() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\nconstraints = [\"nhc\", \"zupd\"]\nnoise_scale = -2\ndrives = [\"z\"]",
        )
        .replace(
            "[trajectory]",
            "[unit.nav]\nnhc = { lever_arm_m = [1.0, 0.0], rate_hz = -1 }\nzupt = { rate_sigma = \"0.1 m/s\" }\n[trajectory]",
        );
        let e = errors(&text);
        let at = |needle: &str| line_of(&text, needle);
        let find = |m: &str| {
            e.iter()
                .find(|(x, _)| x.contains(m))
                .unwrap_or_else(|| panic!("{m}: {e:?}"))
                .1
        };
        assert_eq!(e.len(), 6, "{e:?}");
        assert_eq!(
            find("the NHC `lever_arm_m` needs 3 finite components"),
            at("nhc =")
        );
        assert_eq!(find("`rate_hz` (updates per second"), at("nhc ="));
        assert_eq!(find("is a velocity"), at("zupt ="));
        assert_eq!(find("unknown constraint `zupd`"), at("constraints"));
        assert_eq!(find("`noise_scale` must be positive"), at("noise_scale"));
        assert_eq!(find("no drive `z`"), at("drives"));
    }

    #[test]
    fn tuning_settings_resolve_and_their_mistakes_are_located() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\ntune = { noise_scale = [20, 1, 5, 5], share = 0.95 }\n\
             [filter.b]\nerrors = \"acf\"\nnoise_scale = 2\ntune = { noise_scale = [1, 2] }\n\
             [filter.c]\nerrors = \"acf\"\ntune = { noise_scale = [0, 2], sets = [\"x\"] }\n\
             [filter.d]\nerrors = \"acf\"\ntune = { noise_scale = [1], sets = [\"x\"], share = 1.5 }\n\
             [filter.e]\nerrors = \"acf\"\ntune = { noise_scale = [1], sets = [\"outages\", \"y\"] }",
        );
        let e = errors(&text);
        let at = |needle: &str| line_of(&text, needle);
        let find = |m: &str| {
            e.iter()
                .find(|(x, _)| x.contains(m))
                .unwrap_or_else(|| panic!("{m}: {e:?}"))
                .1
        };
        assert_eq!(e.len(), 4, "{e:?}");
        assert_eq!(find("exclude each other"), at("noise_scale = 2"));
        assert_eq!(find("must list positive factors"), at("[0, 2]"));
        assert_eq!(find("must lie in (0, 1]"), at("share = 1.5"));
        assert_eq!(find("no outage set `y`"), at("\"y\""));
        // Valid: the factors sorted without repeats; every set when none is named.
        let ok = pipeline(
            "[filter.std]\nerrors = \"acf\"\ntune = { noise_scale = [20, 1, 5, 5], share = 0.95 }",
        );
        let f = &parsed(&ok).navigation.unwrap().filters[0];
        let t = f.tune.as_ref().unwrap();
        assert_eq!(
            (
                t.noise_scales.as_slice(),
                t.sets.as_ref(),
                t.share,
                f.noise_scale
            ),
            ([1.0, 5.0, 20.0].as_slice(), None, 0.95, 1.0)
        );
    }

    #[test]
    fn constraints_and_their_settings_resolve() {
        let text = pipeline(
            "[filter.std]\nerrors = \"acf\"\nconstraints = [\"nhc\", \"zupt\"]\nnoise_scale = 20",
        )
        .replace(
            "[trajectory]",
            "[unit.nav]\nnhc = { vehicle_rotation_deg = [0.0, 0.09, -0.6], lever_arm_m = [-0.36, 0.0, 0.65], sigma_m_s = [0.1, 0.2], rate_hz = 0 }\n\
             zupt = { rate_sigma = \"none\" }\nstandstill = { window_s = 1.5, gyro_sd = \"1 deg/s\" }\n[trajectory]",
        );
        let p = parse(
            &text,
            "t.toml",
            std::path::Path::new("."),
            &Default::default(),
        )
        .unwrap();
        let f = &p.navigation.as_ref().unwrap().filters[0];
        assert!(f.nhc && f.zupt);
        assert_eq!(f.noise_scale, 20.0);
        let n = &p.units[0].nav;
        assert_eq!(n.nhc.interval_s, 0.0);
        assert_eq!(n.nhc.sd_m_s, [0.1, 0.2]);
        assert!((n.nhc.vehicle_rpy_rad[2] + 0.6f64.to_radians()).abs() < 1e-15);
        assert_eq!(n.zupt.rate_sd_rad_s, None);
        assert_eq!(n.standstill.window_s, 1.5);
        assert!((n.standstill.gyro_sd_rad_s - 1f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn navigation_tables_without_a_filter_are_reported() {
        let e = errors(&pipeline(""));
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].0.contains("needs at least one `[filter.<name>]`"),
            "{e:?}"
        );
    }
}
