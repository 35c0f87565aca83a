//! `allan`, `wavelet_variance`, `contamination_test` and `acf_gauss_markov`: one dict of
//! numpy arrays per axis (the Python layer wraps them in result objects).

use driftlab_core::stochastic::acf::{GmEstimate, GmFit, GmFitOptions, acf_and_gauss_markov_fit};
use driftlab_core::stochastic::allan::{
    AllanOptions, AllanVariance, CiMethod, ClusterSizes, NoiseId, NoiseReading, Normalisation,
    PowerLawNoise, ReadingOptions, SlopeReading, allan_variance, read_noise_terms,
};
use driftlab_core::stochastic::contamination::{ContaminationVerdict, Spike, verdict};
use driftlab_core::stochastic::wavelet::{
    LevelConvention, Tuning, WaveletVariance, WvKind, classical_and_robust_wv, classical_wv,
    max_levels,
};
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::input::{check_alpha, check_finite, error, interval, per_axis, rows};

/// Overlapping Allan variance of each axis with EDF intervals and the noise-term reading.
/// `grid` is "octave" or "log" (10 points per decade) unless `taus_s` is given.
#[pyfunction]
#[pyo3(signature = (x, two_d, rate_hz, grid, taus_s, alpha, compat))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn allan<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    two_d: bool,
    rate_hz: f64,
    grid: &str,
    taus_s: Option<Vec<f64>>,
    alpha: f64,
    compat: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let dt = interval(rate_hz)?;
    check_alpha(alpha)?;
    let rows = rows(&x)?;
    check_finite(&rows, two_d)?;
    let clusters = match (taus_s, grid) {
        (Some(taus), _) => ClusterSizes::Explicit(cluster_sizes(&taus, rate_hz)?),
        (None, "octave") => ClusterSizes::Octave,
        (None, "log") => ClusterSizes::LogSpaced { per_decade: 10 },
        (None, other) => {
            return Err(error(format!(
                "taus must be \"octave\", \"log\" or a sequence of averaging times [s], got \"{other}\""
            )));
        }
    };
    let options = if compat {
        AllanOptions {
            clusters,
            alpha,
            ..AllanOptions::avar_compat()
        }
    } else {
        AllanOptions {
            clusters,
            normalisation: Normalisation::Correct,
            ci: CiMethod::Edf(NoiseId::Auto),
            alpha,
        }
    };
    let results = per_axis(py, &rows, two_d, |x| {
        let av = allan_variance(x, dt, &options).map_err(|e| e.to_string())?;
        let reading = read_noise_terms(&av, &ReadingOptions::default());
        Ok((av, reading))
    })?;
    results
        .into_iter()
        .map(|(av, reading)| allan_dict(py, av, &reading))
        .collect()
}

/// Cluster sizes round(τ·f) of averaging times `taus` [s].
fn cluster_sizes(taus: &[f64], rate_hz: f64) -> PyResult<Vec<usize>> {
    taus.iter()
        .map(|&tau| {
            let n = (tau * rate_hz).round();
            if n.is_finite() && n >= 1.0 {
                Ok(n as usize)
            } else {
                Err(error(format!(
                    "averaging time {tau} s is shorter than one sample at {rate_hz} Hz"
                )))
            }
        })
        .collect()
}

fn allan_dict<'py>(
    py: Python<'py>,
    av: AllanVariance,
    reading: &NoiseReading,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let column = |f: fn(&driftlab_core::stochastic::allan::AllanPoint) -> f64| {
        av.points
            .iter()
            .map(f)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    d.set_item("taus_s", column(|p| p.tau_s))?;
    d.set_item("avar", column(|p| p.avar))?;
    d.set_item("adev", column(|p| p.adev))?;
    d.set_item("adev_low", column(|p| p.adev_lo))?;
    d.set_item("adev_high", column(|p| p.adev_hi))?;
    d.set_item("edf", column(|p| p.edf.unwrap_or(f64::NAN)))?;
    let clusters: Vec<usize> = av.points.iter().map(|p| p.cluster_samples).collect();
    d.set_item("cluster_samples", clusters.into_pyarray(py))?;
    let terms: Vec<usize> = av.points.iter().map(|p| p.n_terms).collect();
    d.set_item("n_terms", terms.into_pyarray(py))?;
    let noise: Vec<Option<&str>> = av.points.iter().map(|p| p.noise.map(noise_name)).collect();
    d.set_item("noise", noise)?;
    d.set_item("n_samples", av.n_samples)?;
    d.set_item("rate_hz", 1.0 / av.dt_s)?;
    d.set_item("alpha", av.alpha)?;
    let terms = PyDict::new(py);
    let slope = |r: Option<SlopeReading>| -> PyResult<Option<Bound<'py, PyDict>>> {
        r.map(|r| {
            let t = PyDict::new(py);
            t.set_item("value", r.value)?;
            t.set_item("tau_min_s", r.tau_min_s)?;
            t.set_item("tau_max_s", r.tau_max_s)?;
            t.set_item("n_points", r.n_points)?;
            Ok(t)
        })
        .transpose()
    };
    terms.set_item("Q", slope(reading.quantization)?)?;
    terms.set_item("N", slope(reading.white_noise)?)?;
    terms.set_item("K", slope(reading.random_walk)?)?;
    terms.set_item("R", slope(reading.rate_ramp)?)?;
    let b = reading
        .bias_instability
        .map(|b| -> PyResult<Bound<'py, PyDict>> {
            let t = PyDict::new(py);
            t.set_item("value", b.value)?;
            t.set_item("tau_s", b.tau_s)?;
            t.set_item("adev_min", b.adev_min)?;
            Ok(t)
        })
        .transpose()?;
    terms.set_item("B", b)?;
    d.set_item("terms", terms)?;
    Ok(d)
}

/// The power-law noise names of the EDF identification.
fn noise_name(noise: PowerLawNoise) -> &'static str {
    match noise {
        PowerLawNoise::WhiteAngle => "white_angle",
        PowerLawNoise::FlickerAngle => "flicker_angle",
        PowerLawNoise::WhiteRate => "white_rate",
        PowerLawNoise::FlickerRate => "flicker_rate",
        PowerLawNoise::RandomWalkRate => "random_walk_rate",
    }
}

/// The level count J for `n` samples: `levels` if given (checked), else by `convention`
/// ("estimation": ⌊log₂ N⌋, "wv-tables": ⌊log₂ N⌋ − 1).
fn level_count(n: usize, levels: Option<u32>, convention: &str) -> Result<u32, String> {
    let available = max_levels(n, LevelConvention::Estimation);
    let j = match (levels, convention) {
        (Some(j), _) if j == 0 => return Err("levels must be at least 1".to_owned()),
        (Some(j), _) if j > available => {
            return Err(format!(
                "{j} wavelet levels asked for, but {n} samples allow at most {available}"
            ));
        }
        (Some(j), _) => j,
        (None, "estimation") => available,
        (None, "wv-tables") => max_levels(n, LevelConvention::WvTables),
        (None, other) => {
            return Err(format!(
                "levels must be a number, \"estimation\" or \"wv-tables\", got \"{other}\""
            ));
        }
    };
    if j == 0 {
        return Err(format!(
            "the wavelet variance needs at least {} samples for one level, got {n}",
            if convention == "wv-tables" { 4 } else { 2 }
        ));
    }
    Ok(j)
}

/// Checks the robust estimator's efficiency (0, 0.99].
fn check_efficiency(efficiency: f64) -> PyResult<()> {
    if efficiency > 0.0 && efficiency <= 0.99 {
        Ok(())
    } else {
        Err(error(format!(
            "efficiency must lie in (0, 0.99], got {efficiency}"
        )))
    }
}

/// The checked inputs of the wavelet-variance functions: the sampling interval [s], the
/// axes (finite) and the robust tuning mode.
fn wv_inputs<'a>(
    x: &'a PyReadonlyArray2<'_, f64>,
    two_d: bool,
    rate_hz: f64,
    efficiency: f64,
    alpha: f64,
    compat: bool,
) -> PyResult<(f64, Vec<&'a [f64]>, Tuning)> {
    let dt = interval(rate_hz)?;
    check_alpha(alpha)?;
    check_efficiency(efficiency)?;
    let rows = rows(x)?;
    check_finite(&rows, two_d)?;
    let tuning = if compat {
        Tuning::Simts
    } else {
        Tuning::Correct
    };
    Ok((dt, rows, tuning))
}

/// Classical (or robust) Haar wavelet variance of each axis.
#[pyfunction]
#[pyo3(signature = (x, two_d, rate_hz, robust, efficiency, levels, convention, alpha, compat))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn wavelet_variance<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    two_d: bool,
    rate_hz: f64,
    robust: bool,
    efficiency: f64,
    levels: Option<u32>,
    convention: &str,
    alpha: f64,
    compat: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let (dt, rows, tuning) = wv_inputs(&x, two_d, rate_hz, efficiency, alpha, compat)?;
    let wvs = per_axis(py, &rows, two_d, |x| {
        let j = level_count(x.len(), levels, convention)?;
        Ok(if robust {
            classical_and_robust_wv(x, j, alpha, efficiency, tuning).1
        } else {
            classical_wv(x, j, alpha)
        })
    })?;
    wvs.into_iter().map(|wv| wv_dict(py, &wv, dt)).collect()
}

/// The dict form of a wavelet variance (read back by `crate::models::wv_from_dict`).
pub(crate) fn wv_dict<'py>(
    py: Python<'py>,
    wv: &WaveletVariance,
    dt: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match wv.kind {
        WvKind::Classical => {
            d.set_item("kind", "classical")?;
            d.set_item("efficiency", py.None())?;
            d.set_item("tuning", py.None())?;
            d.set_item("tuning_constant", py.None())?;
        }
        WvKind::Robust { eff, tuning, c } => {
            d.set_item("kind", "robust")?;
            d.set_item("efficiency", eff)?;
            d.set_item(
                "tuning",
                match tuning {
                    Tuning::Correct => "correct",
                    Tuning::Simts => "simts",
                },
            )?;
            d.set_item("tuning_constant", c)?;
        }
    }
    d.set_item("n", wv.n)?;
    d.set_item("rate_hz", 1.0 / dt)?;
    d.set_item("levels", wv.levels.clone().into_pyarray(py))?;
    d.set_item("scales", wv.scales.clone().into_pyarray(py))?;
    d.set_item("scales_s", wv.scales_seconds(dt).into_pyarray(py))?;
    d.set_item("variance", wv.variance.clone().into_pyarray(py))?;
    d.set_item("ci_low", wv.ci_low.clone().into_pyarray(py))?;
    d.set_item("ci_high", wv.ci_high.clone().into_pyarray(py))?;
    d.set_item("coefficients", wv.coefficients.clone().into_pyarray(py))?;
    d.set_item("dof", wv.dof.clone().into_pyarray(py))?;
    d.set_item("alpha", wv.alpha)?;
    Ok(d)
}

/// The robust-versus-classical contamination test of each axis.
#[pyfunction]
#[pyo3(signature = (x, two_d, rate_hz, efficiency, tolerance, levels, convention, alpha, compat))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn contamination_test<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    two_d: bool,
    rate_hz: f64,
    efficiency: f64,
    tolerance: f64,
    levels: Option<u32>,
    convention: &str,
    alpha: f64,
    compat: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    if !(tolerance.is_finite() && (0.0..1.0).contains(&tolerance)) {
        return Err(error(format!(
            "tolerance must lie in [0, 1), got {tolerance}"
        )));
    }
    let (dt, rows, tuning) = wv_inputs(&x, two_d, rate_hz, efficiency, alpha, compat)?;
    let verdicts = per_axis(py, &rows, two_d, |x| {
        let j = level_count(x.len(), levels, convention)?;
        let (classical, robust) = classical_and_robust_wv(x, j, alpha, efficiency, tuning);
        Ok(verdict(x, dt, &classical, &robust, tolerance))
    })?;
    verdicts
        .into_iter()
        .map(|v| verdict_dict(py, &v, dt))
        .collect()
}

fn verdict_dict<'py>(
    py: Python<'py>,
    v: &ContaminationVerdict,
    dt: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("contaminated", v.contaminated)?;
    d.set_item("contaminated_levels", v.contaminated_levels.clone())?;
    d.set_item("light_tailed_levels", v.light_tailed_levels.clone())?;
    d.set_item("efficiency", v.eff)?;
    d.set_item("tuning_constant", v.tuning_constant)?;
    d.set_item("alpha", v.alpha)?;
    d.set_item("tolerance", v.tolerance)?;
    // The spike scan: the bound, the count beyond it and the largest residuals (0-based
    // sample, time [s], z [-]).
    let scan = v.spikes.as_ref();
    d.set_item("spike_threshold", scan.map_or(f64::NAN, |s| s.threshold))?;
    d.set_item("spikes", scan.map_or(0, |s| s.exceedances))?;
    let largest = scan.map_or(&[][..], |s| &s.largest[..]);
    let spike_col =
        |g: fn(&Spike) -> f64| largest.iter().map(g).collect::<Vec<f64>>().into_pyarray(py);
    let samples: Vec<u64> = largest.iter().map(|s| s.sample as u64).collect();
    d.set_item("largest_spike_samples", samples.into_pyarray(py))?;
    d.set_item("largest_spike_times_s", spike_col(|s| s.time_s))?;
    d.set_item("largest_spike_z", spike_col(|s| s.z))?;
    let rows = &v.rows;
    let f = |g: fn(&driftlab_core::stochastic::contamination::ContaminationRow) -> f64| {
        rows.iter().map(g).collect::<Vec<f64>>().into_pyarray(py)
    };
    let b = |g: fn(&driftlab_core::stochastic::contamination::ContaminationRow) -> bool| {
        rows.iter().map(g).collect::<Vec<bool>>().into_pyarray(py)
    };
    let levels: Vec<u32> = rows.iter().map(|r| r.level).collect();
    d.set_item("levels", levels.into_pyarray(py))?;
    d.set_item("scales_s", f(|r| r.scale))?;
    d.set_item("rate_hz", 1.0 / dt)?;
    d.set_item("classical", f(|r| r.classical))?;
    d.set_item("classical_low", f(|r| r.classical_low))?;
    d.set_item("classical_high", f(|r| r.classical_high))?;
    d.set_item("robust", f(|r| r.robust))?;
    d.set_item("robust_low", f(|r| r.robust_low))?;
    d.set_item("robust_high", f(|r| r.robust_high))?;
    d.set_item("ratio", f(|r| r.ratio))?;
    d.set_item("overlap", b(|r| r.overlap))?;
    d.set_item("robust_below", b(|r| r.robust_below))?;
    d.set_item("tested", b(|r| r.tested))?;
    Ok(d)
}

/// The ACF and the first-order Gauss–Markov fit of each axis.
#[pyfunction]
#[pyo3(signature = (x, two_d, rate_hz, confidence))]
pub(crate) fn acf_gauss_markov<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    two_d: bool,
    rate_hz: f64,
    confidence: f64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let dt = interval(rate_hz)?;
    let rows = rows(&x)?;
    check_finite(&rows, two_d)?;
    let options = GmFitOptions {
        confidence,
        ..GmFitOptions::default()
    };
    let fits = per_axis(py, &rows, two_d, |x| {
        acf_and_gauss_markov_fit(x, dt, &options).map_err(|e| e.to_string())
    })?;
    fits.into_iter()
        .map(|(acf, fit)| {
            let d = PyDict::new(py);
            let lags: Vec<f64> = (0..acf.autocorrelation.len())
                .map(|h| h as f64 * dt)
                .collect();
            d.set_item("lags_s", lags.into_pyarray(py))?;
            d.set_item("autocorrelation", acf.autocorrelation.into_pyarray(py))?;
            d.set_item("autocovariance", acf.autocovariance.into_pyarray(py))?;
            d.set_item("band", acf.band)?;
            d.set_item("confidence", acf.confidence)?;
            d.set_item("mean", acf.mean)?;
            let (status, estimate, reason) = match &fit {
                GmFit::Fitted(e) => ("fitted", Some(e), None),
                GmFit::NoCorrelation { reason, tentative } => (
                    "no_correlation",
                    tentative.as_deref(),
                    Some(reason.to_string()),
                ),
            };
            d.set_item("status", status)?;
            d.set_item("reason", reason)?;
            d.set_item("estimate", estimate.map(|e| gm_dict(py, e)).transpose()?)?;
            Ok(d)
        })
        .collect()
}

fn gm_dict<'py>(py: Python<'py>, e: &GmEstimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("beta_per_s", e.beta)?;
    d.set_item("beta_se_per_s", e.beta_se)?;
    d.set_item("correlation_time_s", e.correlation_time_s)?;
    d.set_item("sigma_gm", e.sigma_gm)?;
    d.set_item("sigma2_gm", e.sigma2_gm)?;
    d.set_item("sigma2_gm_se", e.sigma2_gm_se)?;
    d.set_item("first_lag_s", e.first_lag_s)?;
    d.set_item("last_lag_s", e.last_lag_s)?;
    d.set_item("residual_rms", e.residual_rms)?;
    Ok(d)
}
