//! One unit's figures: the ACF with the fitted Gauss–Markov curve and the white-noise band;
//! the Allan deviation with its intervals and the slope lines of the identified terms; the
//! classical vs robust wavelet variance with intervals (the paper's Figs. 4–5); the empirical
//! vs implied wavelet variance of the selected model with each component (Figs. 12–13); the
//! WIC of every candidate model.

use crate::imu_log::{ChannelId, Sensor};
use crate::report::model::Figure;
use crate::report::plots::{Band, Plot, PlotAxis, PlotError, Series, Stroke};
use crate::report::tables::sensor_title;
use crate::stages::characterise::{ChannelResult, WvUsed};
use crate::stages::select::ModelSelection;
use crate::stochastic::allan::NoiseTerm;
use crate::stochastic::wavelet::WaveletVariance;

/// Most points drawn per curve (longer curves are thinned evenly; the data is in the CSVs).
const MAX_POINTS: usize = 800;

/// An unnumbered figure.
pub(crate) fn figure(slug: String, caption: String, plot: &Plot) -> Result<Figure, PlotError> {
    Ok(Figure {
        number: 0,
        slug,
        caption,
        svg: plot.to_svg()?,
    })
}

/// Every `k`-th sample so that at most [`MAX_POINTS`] remain, the last one kept.
fn thin(x: &[f64]) -> Vec<f64> {
    let step = x.len().div_ceil(MAX_POINTS).max(1);
    let mut out: Vec<f64> = x.iter().step_by(step).copied().collect();
    if step > 1
        && let Some(&last) = x.last()
    {
        out.push(last);
    }
    out
}

/// A log–log axis pair: τ [s] against `y`.
pub(crate) fn tau_axes(title: &str, y: String) -> Plot {
    Plot::new(
        title,
        PlotAxis {
            label: "τ [s]".into(),
            log: true,
        },
        PlotAxis {
            label: y,
            log: true,
        },
    )
}

/// The results of `sensor`'s channels.
fn of(sensor: Sensor, results: &[ChannelResult]) -> impl Iterator<Item = &ChannelResult> {
    results.iter().filter(move |r| r.channel.sensor == sensor)
}

/// ACF of each axis (from lag 1) with the fitted first-order GM ρ(τ) = σ²GM e^{−βτ} / γ̂(0) and the ±band
/// of white noise.
pub(crate) fn acf(
    unit: &str,
    sensor: Sensor,
    results: &[ChannelResult],
) -> Result<Option<Figure>, PlotError> {
    let mut p = Plot::new(
        format!("{unit} acf {}", sensor.name()),
        PlotAxis {
            label: "lag [s]".into(),
            log: false,
        },
        PlotAxis {
            label: "autocorrelation ρ [-]".into(),
            log: false,
        },
    );
    let mut band = None;
    for (k, r) in of(sensor, results).enumerate() {
        // From lag 1: ρ(0) = 1 always, and would flatten everything else.
        let Some(a) = r.acf.as_ref().filter(|a| a.lag_s.len() > 1) else {
            continue;
        };
        let (x, y) = (thin(&a.lag_s[1..]), thin(&a.rho[1..]));
        p.series.push(Series::new(
            format!("{} ACF", r.channel),
            &x,
            &y,
            k,
            Stroke::Solid,
        ));
        if let Some(e) = a.fit.estimate() {
            let gamma0 = e.sigma2_gm + e.lag0_excess_variance;
            let fitted: Vec<f64> = x
                .iter()
                .map(|t| e.sigma2_gm * (-e.beta * t).exp() / gamma0)
                .collect();
            p.series.push(Series::new(
                format!("{} GM fit", r.channel),
                &x,
                &fitted,
                k,
                Stroke::Dashed,
            ));
        }
        band = Some((a.band, x[0], *x.last().expect("ACF has lags")));
    }
    let Some((b, x0, x1)) = band else {
        return Ok(None);
    };
    p.bands.push(Band {
        label: "white-noise band".into(),
        x: vec![x0, x1],
        lo: vec![-b, -b],
        hi: vec![b, b],
        colour: 6,
    });
    figure(
        format!("{unit}-acf-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — autocorrelation per axis (solid), the fitted first-order Gauss–Markov curve (dashed) and the 95 % band of white noise (grey).",
            sensor_title(sensor)
        ),
        &p,
    )
    .map(Some)
}

/// Allan deviation per axis with its interval and dashed lines of the identified terms
/// (σ(τ) of each term alone, from the slope reading; B as its flat asymptote).
pub(crate) fn allan(
    unit: &str,
    sensor: Sensor,
    results: &[ChannelResult],
) -> Result<Option<Figure>, PlotError> {
    let mut p = tau_axes(
        &format!("{unit} adev {}", sensor.name()),
        format!("Allan deviation σ(τ) [{}]", sensor.si_unit()),
    );
    for (k, r) in of(sensor, results).enumerate() {
        let Some(a) = &r.allan else { continue };
        let pts = &a.av.points;
        let tau: Vec<f64> = pts.iter().map(|q| q.tau_s).collect();
        p.series.push(Series::new(
            r.channel.to_string(),
            &tau,
            &pts.iter().map(|q| q.adev).collect::<Vec<_>>(),
            k,
            Stroke::Solid,
        ));
        p.bands.push(Band {
            label: String::new(),
            x: tau.clone(),
            lo: pts.iter().map(|q| q.adev_lo).collect(),
            hi: pts.iter().map(|q| q.adev_hi).collect(),
            colour: k,
        });
        // Slope lines only where they fall within a decade of the measured curve.
        let lo = pts
            .iter()
            .map(|q| q.adev_lo)
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min)
            / 10.0;
        let hi = pts
            .iter()
            .map(|q| q.adev_hi)
            .fold(f64::NEG_INFINITY, f64::max)
            * 10.0;
        let rd = &a.reading;
        let terms = [
            (NoiseTerm::QN, rd.quantization.map(|s| s.value)),
            (NoiseTerm::WN, rd.white_noise.map(|s| s.value)),
            (NoiseTerm::BI, rd.bias_instability.map(|b| b.value)),
            (NoiseTerm::RW, rd.random_walk.map(|s| s.value)),
            (NoiseTerm::DR, rd.rate_ramp.map(|s| s.value)),
        ];
        for (term, value) in terms {
            let Some(v) = value else { continue };
            let dt = a.av.dt_s;
            let points: Vec<(f64, f64)> = tau
                .iter()
                .map(|&t| (t, v * term.unit_avar(t / dt, dt).sqrt()))
                .filter(|(_, y)| (lo..=hi).contains(y))
                .collect();
            p.series.push(Series {
                label: if k == 0 {
                    format!("{} line", term.code())
                } else {
                    String::new()
                },
                points,
                colour: k,
                stroke: Stroke::Dashed,
            });
        }
    }
    if p.series.is_empty() {
        return Ok(None);
    }
    figure(
        format!("{unit}-adev-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — Allan deviation per axis with its 95 % interval (shaded) and the slope lines of the identified noise terms (dashed).",
            sensor_title(sensor)
        ),
        &p,
    )
    .map(Some)
}

/// Series and interval band of a wavelet variance against the scale in seconds.
fn wv_curve(
    p: &mut Plot,
    wv: &WaveletVariance,
    dt_s: f64,
    label: String,
    colour: usize,
    stroke: Stroke,
) {
    let scale: Vec<f64> = wv.scales.iter().map(|s| s * dt_s).collect();
    p.series
        .push(Series::new(label, &scale, &wv.variance, colour, stroke));
    p.bands.push(Band {
        label: String::new(),
        x: scale,
        lo: wv.ci_low.clone(),
        hi: wv.ci_high.clone(),
        colour,
    });
}

/// Classical (solid) and robust (dashed) wavelet variance per axis with their intervals.
pub(crate) fn classical_vs_robust(
    unit: &str,
    sensor: Sensor,
    results: &[ChannelResult],
) -> Result<Option<Figure>, PlotError> {
    let mut p = tau_axes(
        &format!("{unit} wv {}", sensor.name()),
        format!("wavelet variance ν²(τ) [({})²]", sensor.si_unit()),
    );
    for (k, r) in of(sensor, results).enumerate() {
        let Some(w) = &r.wavelet else { continue };
        let ch = r.channel;
        wv_curve(
            &mut p,
            &w.classical,
            r.dt_s,
            format!("{ch} classical"),
            k,
            Stroke::Solid,
        );
        wv_curve(
            &mut p,
            &w.robust,
            r.dt_s,
            format!("{ch} robust"),
            k,
            Stroke::Dashed,
        );
    }
    if p.series.is_empty() {
        return Ok(None);
    }
    figure(
        format!("{unit}-wv-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — classical (solid) vs robust (dashed) wavelet variance per axis with 95 % intervals: the contamination test (cf. the paper's Figs. 4–5).",
            sensor_title(sensor)
        ),
        &p,
    )
    .map(Some)
}

/// Empirical WV (markers, with interval) vs the WV implied by the structure chosen for the
/// sensor type (solid) and each component's contribution (dashed).
pub(crate) fn implied(
    unit: &str,
    channel: ChannelId,
    result: &ChannelResult,
    s: &ModelSelection,
) -> Result<Option<Figure>, PlotError> {
    let (Some(fit), Some(w)) = (s.sensor_fit(channel), &result.wavelet) else {
        return Ok(None);
    };
    let empirical = match w.used {
        WvUsed::Classical => &w.classical,
        WvUsed::Robust => &w.robust,
    };
    let mut p = tau_axes(
        &format!("{unit} implied {channel}"),
        format!("wavelet variance ν²(τ) [({})²]", channel.sensor.si_unit()),
    );
    wv_curve(
        &mut p,
        empirical,
        s.dt_s,
        "empirical".into(),
        6,
        Stroke::Markers,
    );
    let scale: Vec<f64> = fit.implied.scales.iter().map(|t| t * s.dt_s).collect();
    p.series.push(Series::new(
        format!("implied {}", fit.model),
        &scale,
        &fit.implied.total,
        0,
        Stroke::Solid,
    ));
    for (c, comp) in fit.implied.components.iter().enumerate() {
        p.series.push(Series::new(
            format!("{}:{}", c + 1, fit.processes[c].kind().code()),
            &scale,
            comp,
            c + 1,
            Stroke::Dashed,
        ));
    }
    figure(
        format!("{unit}-implied-{channel}"),
        format!(
            "Unit {unit}, {channel}: empirical wavelet variance with its 95 % interval and the one implied by the selected model {} (solid), with each component's contribution (dashed) (cf. the paper's Figs. 12–13).",
            fit.model
        ),
        &p,
    )
    .map(Some)
}

/// The WIC of every candidate model against its index, one marker series per axis.
pub(crate) fn wic(
    unit: &str,
    sensor: Sensor,
    s: &ModelSelection,
) -> Result<Option<Figure>, PlotError> {
    let mut p = Plot::new(
        format!("{unit} wic {}", sensor.name()),
        PlotAxis {
            label: "model index".into(),
            log: false,
        },
        PlotAxis {
            label: "WIC [-]".into(),
            log: false,
        },
    );
    for (k, r) in s
        .rankings
        .iter()
        .filter(|r| r.channel.is_some_and(|c| c.sensor == sensor))
        .enumerate()
    {
        let x: Vec<f64> = r.rows.iter().map(|row| row.index as f64).collect();
        let y: Vec<f64> = r.rows.iter().map(|row| row.wic).collect();
        let ch = r.channel.expect("filtered on the channel");
        p.series
            .push(Series::new(ch.to_string(), &x, &y, k, Stroke::Markers));
    }
    let Some(choice) = s.sensor_choice(sensor) else {
        return Ok(None);
    };
    figure(
        format!("{unit}-wic-{}", sensor.name()),
        format!(
            "Unit {unit}: {} — WIC of every candidate model per axis (smaller is better); the structure chosen for the sensor type is {} (index {}).",
            sensor_title(sensor),
            choice.model,
            choice.index
        ),
        &p,
    )
    .map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends_and_at_most_the_limit_plus_one() {
        let x: Vec<f64> = (0..10_000).map(f64::from).collect();
        let t = thin(&x);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!(t[0], 0.0);
        assert_eq!(*t.last().unwrap(), 9999.0);
        let short = [1.0, 2.0];
        assert_eq!(thin(&short), short);
    }
}
