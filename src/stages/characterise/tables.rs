//! The characterisation results as tables: CSV artefacts (SI and display units side by side)
//! and the text summary in the shapes of the paper's Tables 2 (ACF Gauss–Markov) and 3 (Allan
//! noise terms).

use std::fmt::Write as _;

use super::ChannelResult;
use crate::display::{Quantity, to_display};
use crate::imu_log::Sensor;
use crate::io::artefact::{CsvTable, num, opt};
use crate::stochastic::acf::GmFit;
use crate::stochastic::allan::NoiseTerm;

/// Every artefact table of one unit: (file name, table).
pub(super) fn tables(results: &[ChannelResult]) -> Vec<(&'static str, CsvTable)> {
    let mut allan = CsvTable::new(&[
        "channel",
        "cluster_samples",
        "tau_s",
        "avar",
        "adev",
        "adev_lo",
        "adev_hi",
        "edf",
        "unit",
    ]);
    let mut wavelet = CsvTable::new(&[
        "channel",
        "level",
        "scale_samples",
        "scale_s",
        "classical",
        "classical_low",
        "classical_high",
        "robust",
        "robust_low",
        "robust_high",
        "ratio",
        "overlap",
        "unit",
    ]);
    let mut acf = CsvTable::new(&["channel", "lag_s", "rho", "band"]);
    let mut terms = CsvTable::new(&[
        "channel", "term", "method", "value_si", "value", "unit", "tau_s",
    ]);
    let mut gm = CsvTable::new(&[
        "channel",
        "status",
        "beta_per_s",
        "beta_se_per_s",
        "correlation_time_s",
        "sigma2_gm_si",
        "sigma_gm",
        "unit",
        "first_lag_s",
        "last_lag_s",
    ]);
    for r in results {
        let ch = r.channel.to_string();
        let sensor = r.channel.sensor;
        let si = sensor.si_unit();
        if let Some(a) = &r.allan {
            for p in &a.av.points {
                allan.push(vec![
                    ch.clone(),
                    p.cluster_samples.to_string(),
                    num(p.tau_s),
                    num(p.avar),
                    num(p.adev),
                    num(p.adev_lo),
                    num(p.adev_hi),
                    opt(p.edf),
                    si.to_owned(),
                ]);
            }
            let mut term_row = |term: NoiseTerm, method: &str, v: f64, tau: Option<f64>| {
                let (d, unit) = to_display(sensor, Quantity::of_noise_term(term), v);
                terms.push(vec![
                    ch.clone(),
                    term.code().to_owned(),
                    method.to_owned(),
                    num(v),
                    num(d),
                    unit.to_owned(),
                    opt(tau),
                ]);
            };
            let rd = &a.reading;
            for (term, s) in [
                (NoiseTerm::QN, &rd.quantization),
                (NoiseTerm::WN, &rd.white_noise),
                (NoiseTerm::RW, &rd.random_walk),
                (NoiseTerm::DR, &rd.rate_ramp),
            ] {
                if let Some(s) = s {
                    term_row(term, "slope", s.value, None);
                }
            }
            if let Some(b) = &rd.bias_instability {
                term_row(NoiseTerm::BI, "minimum", b.value, Some(b.tau_s));
            }
            for t in a.avlr.iter().flat_map(|f| &f.terms) {
                term_row(t.term, "least_squares", t.value, None);
            }
        }
        if let Some(w) = &r.wavelet {
            for (k, row) in w.contamination.rows.iter().enumerate() {
                wavelet.push(vec![
                    ch.clone(),
                    row.level.to_string(),
                    num(row.scale),
                    num(w.classical.scales[k] * r.dt_s),
                    num(row.classical),
                    num(row.classical_low),
                    num(row.classical_high),
                    num(row.robust),
                    num(row.robust_low),
                    num(row.robust_high),
                    num(row.ratio),
                    row.overlap.to_string(),
                    format!("({si})^2"),
                ]);
            }
        }
        if let Some(a) = &r.acf {
            for (l, rho) in a.lag_s.iter().zip(&a.rho) {
                acf.push(vec![ch.clone(), num(*l), num(*rho), num(a.band)]);
            }
            let (d, unit) = to_display(sensor, Quantity::Rate, 1.0);
            match &a.fit {
                GmFit::Fitted(e) => gm.push(vec![
                    ch.clone(),
                    "fitted".into(),
                    num(e.beta),
                    num(e.beta_se),
                    num(e.correlation_time_s),
                    num(e.sigma2_gm),
                    num(e.sigma_gm * d),
                    unit.to_owned(),
                    num(e.first_lag_s),
                    num(e.last_lag_s),
                ]),
                GmFit::NoCorrelation { .. } => gm.push(vec![
                    ch.clone(),
                    "no_correlation".into(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    unit.to_owned(),
                    String::new(),
                    String::new(),
                ]),
            }
        }
    }
    vec![
        ("allan.csv", allan),
        ("wavelet.csv", wavelet),
        ("acf.csv", acf),
        ("noise_terms.csv", terms),
        ("gauss_markov.csv", gm),
    ]
}

/// A number with its unit, or a dash.
fn cell(v: Option<(f64, &str)>) -> String {
    v.map_or_else(|| "—".to_owned(), |(x, u)| format!("{x:.4e} {u}"))
}

/// The text summary of one unit's characterisation.
pub(super) fn text(results: &[ChannelResult]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "    Allan noise terms (slope reading; BI from the minimum) and ACF first-order Gauss-Markov:"
    );
    let _ = writeln!(
        t,
        "    {:<8} {:<24} {:<38} {:<26} {:<40} contamination",
        "channel",
        "white noise N",
        "bias instability B (at τ)",
        "random walk K",
        "GM β, σ_GM (ACF)"
    );
    for r in results {
        let sensor: Sensor = r.channel.sensor;
        let disp = |term: NoiseTerm, v: f64| to_display(sensor, Quantity::of_noise_term(term), v);
        let (wn, bi, rw) = match &r.allan {
            Some(a) => (
                cell(a.reading.white_noise.map(|s| disp(NoiseTerm::WN, s.value))),
                a.reading.bias_instability.map_or_else(
                    || "—".to_owned(),
                    |b| {
                        let (v, u) = disp(NoiseTerm::BI, b.value);
                        format!("{v:.4e} {u} (at {:.4} s)", b.tau_s)
                    },
                ),
                cell(a.reading.random_walk.map(|s| disp(NoiseTerm::RW, s.value))),
            ),
            None => ("—".into(), "—".into(), "—".into()),
        };
        let gm = match r.acf.as_ref().map(|a| &a.fit) {
            Some(GmFit::Fitted(e)) => {
                let (s, u) = to_display(sensor, Quantity::Rate, e.sigma_gm);
                format!("{:.4e} 1/s, {s:.4e} {u}", e.beta)
            }
            Some(GmFit::NoCorrelation { .. }) => "no correlation found".into(),
            None => "—".into(),
        };
        let spikes = r
            .wavelet
            .as_ref()
            .and_then(|w| w.contamination.spikes.as_ref())
            .filter(|s| s.found());
        let cont = match &r.wavelet {
            Some(w) if w.contamination.contaminated => format!(
                "contaminated ({}using {:?} WV)",
                match (&w.contamination.contaminated_levels[..], spikes) {
                    ([], Some(_)) => "a spike; ".to_owned(),
                    (levels, Some(_)) => format!("levels {levels:?} and a spike; "),
                    (levels, None) => format!("levels {levels:?}; "),
                },
                w.used
            ),
            Some(w) => format!("clean (using {:?} WV)", w.used),
            None => "—".into(),
        };
        let _ = writeln!(
            t,
            "    {:<8} {wn:<24} {bi:<38} {rw:<26} {gm:<40} {}",
            r.channel.to_string(),
            cont.to_lowercase()
        );
        if let Some(scan) = spikes {
            let listed: Vec<String> = scan.beyond().map(ToString::to_string).collect();
            let _ = writeln!(
                t,
                "    {:<8} spikes: {} samples beyond the {:.2}σ bound of the neighbour residuals (α = {}); largest: {}",
                "",
                scan.exceedances,
                scan.threshold,
                scan.alpha,
                listed.join(", ")
            );
        }
    }
    t
}
