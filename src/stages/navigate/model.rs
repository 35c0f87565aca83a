//! The error-state layout of a filter variant, built from a unit's stochastic results: the
//! ACF Gauss–Markov fits (the standard filter), the WIC-selected GMWM fits (the extended
//! filter), explicit processes, or a simulated log's true models.

use serde::{Deserialize, Serialize};

use super::NavigateError;
use crate::config::pipeline::{EXPLICIT_DT_S, FilterErrors, FilterSpec, NoCorrelationPolicy};
use crate::nav::error_model::{CHANNELS, ErrorModel, LayoutOptions};
use crate::sim::static_log::StaticSpec;
use crate::stages::characterise::ChannelResult;
use crate::stages::ingest::ChannelStats;
use crate::stages::select::ModelSelection;
use crate::stochastic::acf::GmFit;
use crate::stochastic::allan::AllanVariance;
use crate::stochastic::low_frequency_gm::{LowFrequencyMethod, low_frequency_gm};
use crate::stochastic::process::Process;

/// The results of one unit a variant's models come from.
#[derive(Clone, Copy, Debug)]
pub struct ModelSource<'a> {
    pub unit: &'a str,
    pub characterisation: Option<&'a [ChannelResult]>,
    pub selection: Option<&'a ModelSelection>,
    /// The per-channel statistics of the (calibrated) static log.
    pub static_stats: Option<&'a [ChannelStats]>,
    /// The spec of a simulated static log (its true models).
    pub simulated: Option<&'a StaticSpec>,
}

/// A variant's layout and how it was obtained.
#[derive(Clone, Debug)]
pub struct VariantModel {
    pub name: String,
    pub model: ErrorModel,
    /// The land-vehicle constraints the variant applies (the unit's settings).
    pub constraints: Constraints,
    /// Where the models came from, e.g. `acf of imu2`.
    pub origin: String,
    /// Decisions the user should know of (fallbacks, tentative fits).
    pub notes: Vec<String>,
}

/// Which of the unit's land-vehicle constraints a variant applies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Constraints {
    /// The non-holonomic constraint outside standstills.
    pub nhc: bool,
    /// The zero-velocity (and zero-rate) update inside the detected standstills.
    pub zupt: bool,
}

impl Constraints {
    /// `NHC + ZUPT`, `NHC`, `ZUPT` or `none`.
    pub fn label(self) -> &'static str {
        match (self.nhc, self.zupt) {
            (true, true) => "NHC + ZUPT",
            (true, false) => "NHC",
            (false, true) => "ZUPT",
            (false, false) => "none",
        }
    }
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
    let turn_on: [Option<f64>; 6] = match filter.turn_on_bias_sd {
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
            let stats = src
                .static_stats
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
                let allan = r.allan.as_ref().map(|a| &a.av);
                let (model, note) = acf_model(&acf.fit, *policy, stats, allan, id);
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
    let mut model = ErrorModel::new(&models, dt, &options).map_err(|e| fail(e.to_string()))?;
    model
        .scale_sensor_noise(filter.noise_scale)
        .map_err(|e| fail(e.to_string()))?;
    let origin = match &filter.errors {
        FilterErrors::Explicit(_) => "explicit models from the pipeline".to_owned(),
        _ => format!("{kind} models of unit `{}`", src.unit),
    };
    Ok(VariantModel {
        name: filter.name.clone(),
        model,
        constraints: Constraints {
            nhc: filter.nhc,
            zupt: filter.zupt,
        },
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
/// [`NoCorrelationPolicy`]): the low-frequency GM of the channel's Allan variance `allan`
/// ([`low_frequency_gm`]) with white noise of the rest of the sample variance, or white noise
/// of the sample variance alone when the AV shows no low-frequency error either; the note
/// says which.
fn acf_model(
    fit: &GmFit,
    policy: NoCorrelationPolicy,
    stats: &[ChannelStats],
    allan: Option<&AllanVariance>,
    id: crate::imu_log::ChannelId,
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
            let name = id.to_string();
            let sd = stats
                .iter()
                .find(|s| s.channel == name)
                .map_or(f64::NAN, |s| s.std_si);
            let unit = id.sensor.si_unit();
            return match allan.and_then(low_frequency_gm) {
                Some(gm) => {
                    let wn = (sd * sd - gm.sigma_gm * gm.sigma_gm).max(0.0);
                    let how = match gm.method {
                        LowFrequencyMethod::AvarFit => "a fit of the Allan variance",
                        LowFrequencyMethod::BiasInstability => {
                            "the bias instability at the ADEV minimum"
                        }
                    };
                    (
                        vec![Process::WhiteNoise { sigma2: wn }, gm.process],
                        Some(format!(
                            "{id}: ACF found no correlation ({reason}); the first-order GM from {how} is used (τ_c {:.4} s, σ {:.4e} {unit}) with white noise of the remaining sample variance",
                            gm.correlation_time_s, gm.sigma_gm
                        )),
                    )
                }
                None => (
                    vec![Process::WhiteNoise { sigma2: sd * sd }],
                    Some(format!(
                        "{id}: ACF found no correlation ({reason}) and the Allan variance no low-frequency error; white noise of the sample σ {sd:.4e} {unit} only, no bias state"
                    )),
                ),
            };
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
