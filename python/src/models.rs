//! `gmwm`, `select` and `simulate`: GMWM fits and the WIC ranking on wavelet variances
//! (given back by the Python layer as the dicts of [`crate::characterise::wv_dict`]), and
//! sample paths of models in physical units.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use driftlab_core::sim::simulate_model;
use driftlab_core::stochastic::gmwm::{CiConvention, CiOptions, FitOptions, GmwmFit, fit};
use driftlab_core::stochastic::model::{Model, ModelSet};
use driftlab_core::stochastic::physical_model::{PhysicalTerm, processes};
use driftlab_core::stochastic::process::{Process, SiUnit};
use driftlab_core::stochastic::selection::{
    CovarianceSource, OptimismMethod, Ranking, SelectionError, SelectionOptions, SelectionRule,
    rank_models_until,
};
use driftlab_core::stochastic::wavelet::{Tuning, WaveletVariance, WvKind};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::input::{axis_prefix, error, interval};

/// Reads back a wavelet variance from its dict form.
fn wv_from_dict(d: &Bound<'_, PyDict>) -> PyResult<WaveletVariance> {
    let get = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(key)?
            .ok_or_else(|| error(format!("wavelet variance without `{key}`")))
    };
    let kind = match get("kind")?.extract::<String>()?.as_str() {
        "classical" => WvKind::Classical,
        "robust" => WvKind::Robust {
            eff: get("efficiency")?.extract()?,
            tuning: match get("tuning")?.extract::<String>()?.as_str() {
                "simts" => Tuning::Simts,
                _ => Tuning::Correct,
            },
            c: get("tuning_constant")?.extract()?,
        },
        other => return Err(error(format!("unknown wavelet variance kind `{other}`"))),
    };
    let wv = WaveletVariance {
        kind,
        n: get("n")?.extract()?,
        levels: get("levels")?.extract()?,
        scales: get("scales")?.extract()?,
        variance: get("variance")?.extract()?,
        ci_low: get("ci_low")?.extract()?,
        ci_high: get("ci_high")?.extract()?,
        coefficients: get("coefficients")?.extract()?,
        dof: get("dof")?.extract()?,
        alpha: get("alpha")?.extract()?,
    };
    let j = wv.levels.len();
    if [
        wv.scales.len(),
        wv.variance.len(),
        wv.ci_low.len(),
        wv.ci_high.len(),
        wv.coefficients.len(),
        wv.dof.len(),
    ]
    .iter()
    .any(|&len| len != j)
    {
        return Err(error(
            "wavelet variance arrays of different lengths (levels, scales, variance, ci_low, \
             ci_high, coefficients, dof must have one entry per level)",
        ));
    }
    Ok(wv)
}

fn fit_options(starts: usize, seed: u64, ci_level: f64) -> PyResult<FitOptions> {
    if !(ci_level > 0.0 && ci_level < 1.0) {
        return Err(error(format!(
            "ci_level must lie in (0, 1), got {ci_level}"
        )));
    }
    Ok(FitOptions {
        starts,
        seed,
        ci: CiOptions {
            level: ci_level,
            convention: CiConvention::Correct,
        },
        ..FitOptions::default()
    })
}

/// The GMWM fit of `model` to each wavelet variance.
#[pyfunction]
#[pyo3(signature = (wvs, model, rate_hz, starts, seed, ci_level))]
pub(crate) fn gmwm<'py>(
    py: Python<'py>,
    wvs: Vec<Bound<'py, PyDict>>,
    model: &str,
    rate_hz: f64,
    starts: usize,
    seed: u64,
    ci_level: f64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let dt = interval(rate_hz)?;
    let model = Model::parse(model).map_err(error)?;
    let options = fit_options(starts, seed, ci_level)?;
    let wvs: Vec<WaveletVariance> = wvs.iter().map(wv_from_dict).collect::<PyResult<_>>()?;
    let two_d = wvs.len() > 1;
    let fits: Vec<Result<GmwmFit, String>> = py.detach(|| {
        wvs.par_iter()
            .map(|wv| fit(&model, wv, &options).map_err(|e| e.to_string()))
            .collect()
    });
    fits.into_iter()
        .enumerate()
        .map(|(col, f)| {
            let f = f.map_err(|m| error(format!("{}{m}", axis_prefix(two_d, col))))?;
            fit_dict(py, &f, dt)
        })
        .collect()
}

/// The unit of a physical parameter relative to the sensor unit `u`, as a code the Python
/// layer renders ("u", "u*sqrt(s)", …).
fn unit_code(unit: SiUnit) -> &'static str {
    match unit {
        SiUnit::U => "u",
        SiUnit::UTimesSqrtS => "u*sqrt(s)",
        SiUnit::UPerSqrtS => "u/sqrt(s)",
        SiUnit::UPerS => "u/s",
        SiUnit::UTimesS => "u*s",
        SiUnit::PerS => "1/s",
        SiUnit::S => "s",
    }
}

/// A process as (code, physical values in SI): WN (N), QN (Q), RW (K), DR (R), GM (β, σ).
fn physical_term(p: &Process, dt: f64) -> (&'static str, Vec<f64>) {
    let values: Vec<f64> = p.physical(dt).iter().map(|q| q.value_si).collect();
    match p.kind().code() {
        // β, τ_c, σ_GM → β, σ_GM.
        "GM" => ("GM", vec![values[0], values[2]]),
        code => (code, values),
    }
}

fn fit_dict<'py>(py: Python<'py>, f: &GmwmFit, dt: f64) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("model", f.model.to_string())?;
    d.set_item("objective", f.objective)?;
    d.set_item("converged", f.optimiser.converged)?;
    d.set_item("iterations", f.optimiser.total_iterations)?;
    d.set_item("rate_hz", 1.0 / dt)?;
    let physical = f.physical(dt);
    d.set_item(
        "component",
        physical.iter().map(|p| p.component).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "process",
        physical.iter().map(|p| p.kind.code()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "parameter",
        physical
            .iter()
            .map(|p| p.param.name.as_ref())
            .collect::<Vec<&str>>(),
    )?;
    d.set_item(
        "symbol",
        physical
            .iter()
            .map(|p| p.param.symbol.as_ref())
            .collect::<Vec<&str>>(),
    )?;
    d.set_item(
        "unit_code",
        physical
            .iter()
            .map(|p| unit_code(p.param.si_unit))
            .collect::<Vec<_>>(),
    )?;
    let column = |g: fn(&driftlab_core::stochastic::gmwm::PhysicalEstimate) -> f64| {
        physical
            .iter()
            .map(g)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    d.set_item("value", column(|p| p.param.value_si))?;
    d.set_item("se", column(|p| p.se))?;
    d.set_item("ci_low", column(|p| p.ci_low))?;
    d.set_item("ci_high", column(|p| p.ci_high))?;
    d.set_item(
        "terms",
        f.processes
            .iter()
            .map(|p| physical_term(p, dt))
            .collect::<Vec<_>>(),
    )?;
    d.set_item("implied_scales", f.implied.scales.clone().into_pyarray(py))?;
    d.set_item("implied_total", f.implied.total.clone().into_pyarray(py))?;
    d.set_item("implied_components", f.implied.components.clone())?;
    Ok(d)
}

/// The model set of `models`: a preset name or a list of model strings.
fn model_set(preset: Option<&str>, list: Option<Vec<String>>) -> PyResult<ModelSet> {
    match (preset, list) {
        (Some(name), _) => ModelSet::preset(name).map_err(error),
        (None, Some(list)) => ModelSet::from_strings(&list).map_err(error),
        (None, None) => Err(error("no models given")),
    }
}

/// The WIC ranking of a model set on each wavelet variance. Runs in a worker thread; every
/// 50 ms the calling thread checks for Python signals (Ctrl-C), and on one the ranking stops
/// before its next model fit and the signal's exception is raised.
#[pyfunction]
#[pyo3(signature = (wvs, preset, models, rate_hz, covariance, rule_alpha, starts, seed, ci_level))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn select<'py>(
    py: Python<'py>,
    wvs: Vec<Bound<'py, PyDict>>,
    preset: Option<&str>,
    models: Option<Vec<String>>,
    rate_hz: f64,
    covariance: &str,
    rule_alpha: Option<f64>,
    starts: usize,
    seed: u64,
    ci_level: f64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let dt = interval(rate_hz)?;
    let set = model_set(preset, models)?;
    let covariance = match covariance {
        "analytic" => CovarianceSource::Analytic,
        "bootstrap" => CovarianceSource::Bootstrap {
            replicates: 50,
            seed,
        },
        "intervals" => CovarianceSource::Intervals,
        other => {
            return Err(error(format!(
                "covariance must be \"analytic\", \"bootstrap\" or \"intervals\", got \"{other}\""
            )));
        }
    };
    let rule = match rule_alpha {
        None => SelectionRule::SmallestWic,
        Some(alpha) if alpha > 0.0 && alpha < 1.0 => SelectionRule::SmallestAdequate { alpha },
        Some(alpha) => return Err(error(format!("alpha must lie in (0, 1), got {alpha}"))),
    };
    let options = SelectionOptions {
        fit: fit_options(starts, seed, ci_level)?,
        optimism: OptimismMethod::Asymptotic { covariance },
        rule,
        ..SelectionOptions::default()
    };
    let wvs: Vec<WaveletVariance> = wvs.iter().map(wv_from_dict).collect::<PyResult<_>>()?;
    let two_d = wvs.len() > 1;
    let cancelled = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let worker = {
        let cancelled = Arc::clone(&cancelled);
        std::thread::spawn(move || {
            let stop = || cancelled.load(Ordering::Relaxed);
            let rankings: Vec<Result<Ranking, SelectionError>> = wvs
                .par_iter()
                .map(|wv| rank_models_until(&set, wv, &options, &stop))
                .collect();
            // The receiver is gone only when the caller was interrupted.
            let _ = tx.send(rankings);
        })
    };
    let mut rx = rx;
    let rankings = loop {
        let (back, received) = py.detach(move || {
            let r = rx.recv_timeout(Duration::from_millis(50));
            (rx, r)
        });
        rx = back;
        match received {
            Ok(rankings) => break rankings,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(signal) = py.check_signals() {
                    cancelled.store(true, Ordering::Relaxed);
                    // The worker stops before its next model fit.
                    let _ = py.detach(move || worker.join());
                    return Err(signal);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(error("internal: the ranking thread ended without a result"));
            }
        }
    };
    let _ = worker.join();
    rankings
        .into_iter()
        .enumerate()
        .map(|(col, r)| {
            let r = r.map_err(|e| error(format!("{}{e}", axis_prefix(two_d, col))))?;
            ranking_dict(py, &r, dt)
        })
        .collect()
}

fn ranking_dict<'py>(py: Python<'py>, r: &Ranking, dt: f64) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rows = &r.rows;
    d.set_item("set", r.set.clone())?;
    d.set_item("index", rows.iter().map(|x| x.index).collect::<Vec<_>>())?;
    d.set_item(
        "model",
        rows.iter().map(|x| x.model.to_string()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "parameters",
        rows.iter().map(|x| x.parameters).collect::<Vec<_>>(),
    )?;
    let column = |g: fn(&driftlab_core::stochastic::selection::RankingRow) -> f64| {
        rows.iter().map(g).collect::<Vec<f64>>().into_pyarray(py)
    };
    d.set_item("objective", column(|x| x.objective))?;
    d.set_item("optimism", column(|x| x.optimism))?;
    d.set_item("wic", column(|x| x.wic))?;
    d.set_item("gof_statistic", column(|x| x.gof_statistic))?;
    d.set_item(
        "gof_dof",
        rows.iter().map(|x| x.gof_dof).collect::<Vec<_>>(),
    )?;
    d.set_item("p_value", column(|x| x.p_value.unwrap_or(f64::NAN)))?;
    d.set_item("rank", rows.iter().map(|x| x.rank).collect::<Vec<_>>())?;
    d.set_item(
        "converged",
        rows.iter().map(|x| x.converged).collect::<Vec<_>>(),
    )?;
    d.set_item("selected", r.selected)?;
    d.set_item("selected_model", r.selected_row().model.to_string())?;
    d.set_item("fallback", r.fallback)?;
    let fit = r.fit(r.selected).expect("the selected model was fitted");
    d.set_item("selected_fit", fit_dict(py, fit, dt)?)?;
    Ok(d)
}

/// A sample path of `n` samples at `rate_hz` of the sum of `terms` (code, SI values):
/// WN (N [u·√s]), QN (Q [u·s]), RW (K [u/√s]), DR (R [u/s]), GM (β [1/s], σ [u]).
#[pyfunction]
#[pyo3(signature = (terms, n, rate_hz, seed))]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    terms: Vec<(String, Vec<f64>)>,
    n: usize,
    rate_hz: f64,
    seed: u64,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let dt = interval(rate_hz)?;
    if terms.is_empty() {
        return Err(error("simulate needs at least one process term"));
    }
    let physical: Vec<PhysicalTerm> = terms
        .iter()
        .map(|(code, values)| physical_from(code, values))
        .collect::<PyResult<_>>()?;
    let model = processes(&physical, dt);
    let x = py.detach(|| simulate_model(&model, n, seed, 0));
    Ok(x.into_pyarray(py))
}

/// A physical term from its code and SI values, checked.
fn physical_from(code: &str, values: &[f64]) -> PyResult<PhysicalTerm> {
    let expect = |count: usize, names: &str| -> PyResult<()> {
        if values.len() != count {
            return Err(error(format!(
                "{code} takes {count} parameter(s) ({names}), got {}",
                values.len()
            )));
        }
        if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(error(format!(
                "{code}: parameter {v} must be finite and ≥ 0 ({names})"
            )));
        }
        Ok(())
    };
    Ok(match code {
        "WN" => {
            expect(1, "N")?;
            PhysicalTerm::WhiteNoise { density: values[0] }
        }
        "QN" => {
            expect(1, "Q")?;
            PhysicalTerm::Quantization {
                coefficient: values[0],
            }
        }
        "RW" => {
            expect(1, "K")?;
            PhysicalTerm::RandomWalk {
                coefficient: values[0],
            }
        }
        "DR" => {
            expect(1, "R")?;
            PhysicalTerm::Drift { slope: values[0] }
        }
        "GM" => {
            expect(2, "beta, sigma")?;
            if values[0] <= 0.0 {
                return Err(error(format!(
                    "GM: beta must be > 0 1/s, got {}",
                    values[0]
                )));
            }
            PhysicalTerm::GaussMarkov {
                beta_per_s: values[0],
                sigma: values[1],
            }
        }
        other => {
            return Err(error(format!(
                "unknown process `{other}`: expected GM, WN, QN, RW or DR"
            )));
        }
    })
}
