use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::params::n_params;
use super::*;
use crate::sim::simulate_model;
use crate::stochastic::process::ProcessKind;
use crate::stochastic::wavelet::{LevelConvention, Tuning, classical_wv, max_levels, robust_wv};
use crate::test_data::{data_file, read_columns, synthetic_wv, three_gm_truth};

fn m(s: &str) -> Model {
    Model::parse(s).unwrap()
}

fn values(processes: &[Process]) -> Vec<f64> {
    processes
        .iter()
        .flat_map(|p| match *p {
            Process::Ar1 { phi, sigma2 } => vec![phi, sigma2],
            Process::WhiteNoise { sigma2: v }
            | Process::Quantization { q2: v }
            | Process::RandomWalk { gamma2: v }
            | Process::Drift { omega: v } => vec![v],
        })
        .collect()
}

#[test]
fn noise_free_wv_is_fitted_exactly() {
    // The implied WV of a model as data: the fit must return the model (objective ≈ 0).
    for (model, truth) in [
        ("3GM+WN+RW", three_gm_truth()),
        (
            "WN+QN+RW+DR",
            vec![
                Process::WhiteNoise { sigma2: 2e-6 },
                Process::Quantization { q2: 1e-6 },
                Process::RandomWalk { gamma2: 1e-12 },
                Process::Drift { omega: 1e-9 },
            ],
        ),
        (
            "2GM",
            vec![
                Process::Ar1 {
                    phi: 0.5,
                    sigma2: 1.0,
                },
                Process::Ar1 {
                    phi: 0.999,
                    sigma2: 1e-3,
                },
            ],
        ),
    ] {
        let wv = synthetic_wv(&truth, 1 << 20, 20);
        let fit = fit(&m(model), &wv, &FitOptions::default()).unwrap();
        assert!(
            fit.objective < 1e-16,
            "{model}: objective {}",
            fit.objective
        );
        assert!(fit.optimiser.converged, "{model}");
        for (got, want) in values(&fit.processes)
            .iter()
            .zip(values(&sort_gms(truth.clone())))
        {
            assert!(
                ((got - want) / want).abs() < 1e-6,
                "{model}: {got:e} vs {want:e}"
            );
        }
        // The implied WV equals the data, per component as well.
        for (j, v) in wv.variance.iter().enumerate() {
            assert!(((fit.implied.total[j] - v) / v).abs() < 1e-8);
            let sum: f64 = fit.implied.components.iter().map(|c| c[j]).sum();
            assert!(((sum - fit.implied.total[j]) / v).abs() < 1e-14);
        }
    }
}

#[test]
fn gms_are_sorted_by_correlation_time() {
    let wv = synthetic_wv(&three_gm_truth(), 1 << 20, 20);
    let fit = fit(&m("RW+3GM+WN"), &wv, &FitOptions::default()).unwrap();
    let phis: Vec<f64> = fit
        .processes
        .iter()
        .filter_map(|p| match *p {
            Process::Ar1 { phi, .. } => Some(phi),
            _ => None,
        })
        .collect();
    assert_eq!(phis.len(), 3);
    assert!(phis.windows(2).all(|w| w[0] <= w[1]), "{phis:?}");
    assert_eq!(fit.processes[3].kind(), ProcessKind::WN);
    assert_eq!(fit.processes[4].kind(), ProcessKind::RW);
    // Physical correlation times ascending.
    let tau_c: Vec<f64> = fit
        .physical(0.01)
        .iter()
        .filter(|p| p.param.symbol == "τ_c")
        .map(|p| p.param.value_si)
        .collect();
    assert!(
        (tau_c[0] - 0.1).abs() < 1e-6 && (tau_c[2] - 10.0).abs() < 1e-4,
        "{tau_c:?}"
    );
}

fn simulated_wv(processes: &[Process], n: usize, seed: u64) -> WaveletVariance {
    let x = simulate_model(processes, n, seed, 0);
    classical_wv(&x, max_levels(n, LevelConvention::Estimation), 0.05)
}

#[test]
fn more_starts_never_increase_the_objective_and_fits_repeat_bit_for_bit() {
    let wv = simulated_wv(&three_gm_truth(), 1 << 18, 3);
    let model = m("4GM+WN+RW");
    let mut previous = f64::INFINITY;
    for starts in 1..=16 {
        let options = FitOptions {
            starts,
            ..FitOptions::default()
        };
        let fit = fit(&model, &wv, &options).unwrap();
        assert!(
            fit.objective <= previous,
            "{starts} starts: {} > {previous}",
            fit.objective
        );
        previous = fit.objective;
    }
    let a = fit(&model, &wv, &FitOptions::default()).unwrap();
    let b = fit(&model, &wv, &FitOptions::default()).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // The objective is what `evaluate` says for the fitted processes, bit for bit.
    let e = evaluate(&a.processes, std::slice::from_ref(&wv)).unwrap();
    assert_eq!(e.objective.to_bits(), a.objective.to_bits());
    assert_eq!(e.implied, a.implied);
}

#[test]
fn given_starts_can_only_help() {
    // Starting from the truth too: the result is at least as good as the truth.
    let truth = three_gm_truth();
    let wv = simulated_wv(&truth, 1 << 18, 9);
    let at_truth = evaluate(&truth, std::slice::from_ref(&wv))
        .unwrap()
        .objective;
    let data = WvData::new(&wv).unwrap();
    let options = FitOptions {
        starts: 0,
        ..FitOptions::default()
    };
    let fit = fit_data(
        &m("3GM+WN+RW"),
        &data,
        &options,
        std::slice::from_ref(&truth),
    )
    .unwrap();
    assert!(fit.objective <= at_truth);
    assert_eq!(fit.optimiser.start_kind, StartKind::Given);
    // Errors: a start of another model, and no start at all.
    assert!(matches!(
        fit_data(
            &m("2GM+WN+RW"),
            &data,
            &options,
            std::slice::from_ref(&truth)
        ),
        Err(GmwmError::ProcessMismatch { .. })
    ));
    assert_eq!(
        fit_data(&m("GM"), &data, &options, &[]).unwrap_err(),
        GmwmError::NoStarts
    );
}

#[test]
fn errors() {
    let wv = synthetic_wv(&[Process::WhiteNoise { sigma2: 1.0 }], 64, 4);
    assert!(matches!(
        fit(&m("2GM+WN"), &wv, &FitOptions::default()),
        Err(GmwmError::Model(ModelError::NotIdentifiable { .. }))
    ));
    let mut bad = wv.clone();
    bad.ci_high[2] = bad.ci_low[2];
    assert!(matches!(
        fit(&m("WN"), &bad, &FitOptions::default()),
        Err(GmwmError::InvalidLevel { level: 3, .. })
    ));
    assert_eq!(
        fit_replicates(&m("WN"), &[], &FitOptions::default()).unwrap_err(),
        GmwmError::NoData
    );
    let data = WvData::new(&wv).unwrap();
    assert!(matches!(
        inference(&[], &data, &DMatrix::zeros(3, 3), CiOptions::default()),
        Err(GmwmError::CovarianceShape {
            expected: 4,
            got: 3
        })
    ));
}

#[test]
fn multi_replicate_objective_is_stacked() {
    let truth = three_gm_truth();
    let wv_a = simulated_wv(&truth, 1 << 17, 1);
    let wv_b = simulated_wv(&truth, 1 << 16, 2); // shorter: one level fewer
    let model = m("3GM+WN+RW");
    let joint = fit_replicates(
        &model,
        &[wv_a.clone(), wv_b.clone()],
        &FitOptions::default(),
    )
    .unwrap();
    assert_eq!(joint.replicates, 2);
    let e_a = evaluate(&joint.processes, std::slice::from_ref(&wv_a))
        .unwrap()
        .objective;
    let e_b = evaluate(&joint.processes, std::slice::from_ref(&wv_b))
        .unwrap()
        .objective;
    assert!((joint.objective - (e_a + e_b)).abs() <= 1e-12 * joint.objective);
    // Implied WV at the union of the scales.
    assert_eq!(joint.implied.scales.len(), wv_a.len());
    // The same data twice: the same fit as once, with twice the objective.
    let once = fit(&model, &wv_a, &FitOptions::default()).unwrap();
    let twice = fit_replicates(
        &model,
        &[wv_a.clone(), wv_a.clone()],
        &FitOptions::default(),
    )
    .unwrap();
    assert!((twice.objective - 2.0 * once.objective).abs() <= 1e-8 * once.objective);
    for (a, b) in values(&once.processes).iter().zip(values(&twice.processes)) {
        assert!((a - b).abs() <= 1e-4 * a.abs().max(b.abs()), "{a} vs {b}");
    }
    // Its standard errors shrink by about √2.
    let se_once = once.inference.parameters[6].se;
    let se_twice = twice.inference.parameters[6].se;
    assert!(
        (se_once / se_twice - 2f64.sqrt()).abs() < 0.05,
        "{se_once} {se_twice}"
    );
}

#[test]
fn intervals_and_delta_method() {
    let truth = three_gm_truth();
    let wv = simulated_wv(&truth, 1 << 18, 4);
    let model = m("3GM+WN+RW");
    let fit = fit(&model, &wv, &FitOptions::default()).unwrap();
    let z = 1.959_963_984_540_054;
    assert!((fit.inference.ci.z() - z).abs() < 1e-12);
    for p in &fit.inference.parameters {
        assert!(
            p.se > 0.0 && p.ci_low <= p.value && p.value <= p.ci_high,
            "{p:?}"
        );
        // Wald on the optimiser's scale: ln(hi/value) = z·SE/value for variances.
        if p.name != "phi" {
            assert!(((p.ci_high / p.value).ln() - z * p.se / p.value).abs() < 1e-12);
        } else {
            assert!(p.ci_high < 1.0 && p.ci_low > 0.0);
        }
    }
    let dt = 0.01;
    let physical = fit.physical(dt);
    assert_eq!(physical.len(), 3 * 3 + 2);
    // Delta method against central differences of the catalogue's conversion.
    let cov = &fit.inference.covariance;
    for est in &physical {
        let c = est.component;
        let k: usize = fit.processes[..c].iter().map(|q| n_params(q.kind())).sum();
        let np = n_params(fit.processes[c].kind());
        let value_at = |delta: &[f64]| {
            let mut v = values(&fit.processes[c..=c]);
            for (vi, d) in v.iter_mut().zip(delta) {
                *vi += d;
            }
            let q = match fit.processes[c] {
                Process::Ar1 { .. } => Process::Ar1 {
                    phi: v[0],
                    sigma2: v[1],
                },
                Process::WhiteNoise { .. } => Process::WhiteNoise { sigma2: v[0] },
                Process::RandomWalk { .. } => Process::RandomWalk { gamma2: v[0] },
                _ => unreachable!(),
            };
            q.physical(dt)
                .into_iter()
                .find(|x| x.symbol == est.param.symbol)
                .unwrap()
                .value_si
        };
        let mut grad = Vec::new();
        for i in 0..np {
            let h = 1e-6
                * values(&fit.processes[c..=c])[i].abs().max(1e-12)
                * if i == 0 && np == 2 { 1e-3 } else { 1.0 };
            let mut plus = vec![0.0; np];
            plus[i] = h;
            let mut minus = vec![0.0; np];
            minus[i] = -h;
            grad.push((value_at(&plus) - value_at(&minus)) / (2.0 * h));
        }
        let g = DVector::from_vec(grad);
        let block = cov.view((k, k), (np, np)).clone_owned();
        let se = g.dot(&(&block * &g)).sqrt();
        assert!(
            (se - est.se).abs() <= 1e-5 * est.se,
            "{}: {se} vs {}",
            est.param.symbol,
            est.se
        );
        assert!(est.ci_low <= est.param.value_si && est.param.value_si <= est.ci_high);
    }
    // β's interval is the image of φ's.
    let phi0 = &fit.inference.parameters[0];
    let beta0 = physical.iter().find(|p| p.param.symbol == "β").unwrap();
    assert!((beta0.ci_low - (-phi0.ci_high.ln() / dt)).abs() < 1e-12 * beta0.ci_low);
    // The reference's convention: symmetric natural-scale intervals with z_{0.95}.
    let simts = inference(
        &fit.processes,
        &WvData::new(&wv).unwrap(),
        &WvData::new(&wv).unwrap().interval_covariance(),
        CiOptions {
            level: 0.95,
            convention: CiConvention::Simts,
        },
    )
    .unwrap();
    for (a, b) in simts.parameters.iter().zip(&fit.inference.parameters) {
        assert_eq!(a.se, b.se);
        assert!(
            (a.ci_high - a.value - 1.644_853_626_951_472_2 * a.se).abs()
                <= 1e-12 * a.value.abs().max(a.se)
        );
    }
}

#[test]
fn bootstrap_covariance_is_seeded() {
    let truth = [
        Process::WhiteNoise { sigma2: 1.0 },
        Process::Ar1 {
            phi: 0.9,
            sigma2: 0.1,
        },
    ];
    let wv = simulated_wv(&truth, 1 << 12, 1);
    let a = bootstrap_wv_covariance(&truth, &wv, 20, 5);
    let b = bootstrap_wv_covariance(&truth, &wv, 20, 5);
    let c = bootstrap_wv_covariance(&truth, &wv, 20, 6);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.nrows(), wv.len());
    // Symmetric with a positive diagonal; level 1's variance ≈ 2ν²/M-ish (order check).
    assert_eq!(a, a.transpose());
    assert!((0..wv.len()).all(|j| a[(j, j)] > 0.0));
}

/// Coverage of the 95 % intervals over seeded replications of known models.
fn coverage(truth: &[Process], model: &str, n: usize, replications: u64) -> (Vec<usize>, usize) {
    let model = m(model);
    let truth_values = values(&sort_gms(truth.to_vec()));
    let fits: Vec<GmwmFit> = (0..replications)
        .into_par_iter()
        .map(|seed| {
            fit(
                &model,
                &simulated_wv(truth, n, 1000 + seed),
                &FitOptions::default(),
            )
            .unwrap()
        })
        .collect();
    let mut covered = vec![0; truth_values.len()];
    let mut converged = 0;
    for f in &fits {
        converged += usize::from(f.optimiser.converged);
        for (k, p) in f.inference.parameters.iter().enumerate() {
            covered[k] += usize::from(p.ci_low <= truth_values[k] && truth_values[k] <= p.ci_high);
        }
    }
    (covered, converged)
}

#[test]
fn recovery_three_gm_wn_rw_coverage() {
    // 3GM+WN+RW at 100 Hz, τ_c = 0.1, 1, 10 s, N = 2^20, 40 replications.
    let reps = 40;
    let (covered, converged) = coverage(&three_gm_truth(), "3GM+WN+RW", 1 << 20, reps);
    eprintln!(
        "3GM+WN+RW coverage of 95 % intervals over {reps}: {covered:?}, converged {converged}"
    );
    assert_eq!(converged, reps as usize);
    assert!(
        covered.iter().all(|&c| c * 10 >= 9 * reps as usize),
        "{covered:?}"
    );
}

#[test]
fn recovery_qn_wn_rw_dr_coverage() {
    let truth = [
        Process::WhiteNoise { sigma2: 1.0 },
        Process::Quantization { q2: 0.5 },
        Process::RandomWalk { gamma2: 1e-6 },
        Process::Drift { omega: 1e-5 },
    ];
    let reps = 40;
    let (covered, converged) = coverage(&truth, "QN+WN+RW+DR", 1 << 18, reps);
    eprintln!(
        "QN+WN+RW+DR coverage of 95 % intervals over {reps}: {covered:?}, converged {converged}"
    );
    assert_eq!(converged, reps as usize);
    assert!(
        covered.iter().all(|&c| c * 10 >= 9 * reps as usize),
        "{covered:?}"
    );
}

fn cont_imu1(test: &str) -> Option<(WaveletVariance, WaveletVariance, WaveletVariance)> {
    let path = data_file(test, "static/mtig-contaminated/gyro_x.csv.gz")?;
    let x = read_columns(&path, &["gyro_x_rad_per_s"]).remove(0);
    let levels = max_levels(x.len(), LevelConvention::Estimation);
    assert_eq!(levels, 18);
    Some((
        classical_wv(&x, levels, 0.05),
        robust_wv(&x, levels, 0.05, 0.6, Tuning::Simts),
        robust_wv(&x, levels, 0.05, 0.6, Tuning::Correct),
    ))
}

/// The reference's published `cont.imu1` fits (SMAC-Group course, chapter 5): its
/// estimates reproduce its objectives on our WV and Ω, and our fits go lower.
#[test]
fn beats_published_cont_imu1_objectives() {
    let Some((classical, robust, _)) = cont_imu1("beats_published_cont_imu1_objectives") else {
        return;
    };
    let ar = |phi, sigma2| Process::Ar1 { phi, sigma2 };
    let cases = [
        (
            &classical,
            "2GM",
            vec![
                ar(9.939795e-01, 1.176002e-09),
                ar(1.607737e-02, 3.154224e-05),
            ],
            4.2688,
        ),
        (
            &robust,
            "2GM",
            vec![
                ar(9.946183e-01, 1.214890e-09),
                ar(1.382817e-01, 2.199745e-05),
            ],
            4.5557,
        ),
        (
            &robust,
            "3GM",
            vec![
                ar(9.582837e-01, 5.476432e-10),
                ar(9.957771e-01, 8.927788e-10),
                ar(1.385728e-01, 2.200131e-05),
            ],
            4.4208,
        ),
    ];
    for (wv, model, published, objective) in cases {
        let at_published = evaluate(&published, std::slice::from_ref(wv))
            .unwrap()
            .objective;
        // Printed to 4 decimals, from estimates printed to 7 digits.
        assert!(
            (at_published - objective).abs() < 1e-3,
            "{model}: {at_published}"
        );
        let ours = fit(&m(model), wv, &FitOptions::default()).unwrap();
        eprintln!(
            "cont.imu1 {model} ({:?}): reference {objective}, ours {:.6}",
            wv.kind, ours.objective
        );
        assert!(ours.objective < objective);
        assert!(ours.optimiser.converged);
    }
}

#[test]
fn robust_fit_does_not_collapse_a_component() {
    let Some((classical, robust_simts, robust)) =
        cont_imu1("robust_fit_does_not_collapse_a_component")
    else {
        return;
    };
    let phis = |f: &GmwmFit| -> Vec<f64> {
        f.processes
            .iter()
            .filter_map(|p| match *p {
                Process::Ar1 { phi, .. } => Some(phi),
                _ => None,
            })
            .collect()
    };
    for model in ["2GM", "2GM+WN"] {
        let c = fit(&m(model), &classical, &FitOptions::default()).unwrap();
        let pc = phis(&c);
        // The outliers inflate the small scales: the classical fit spends an AR1 on them
        // as near-white noise.
        assert!(pc[0] < 0.02, "classical {model}: {pc:?}");
        for wv in [&robust, &robust_simts] {
            let r = fit(&m(model), wv, &FitOptions::default()).unwrap();
            let pr = phis(&r);
            eprintln!(
                "{model}: classical φ {pc:?}, robust ({:?}) φ {pr:?}",
                wv.kind
            );
            assert!(pr[0] > 0.1 && pr[1] > 0.99, "robust {model}: {pr:?}");
            for p in &r.processes[..2] {
                let Process::Ar1 { sigma2, .. } = *p else {
                    unreachable!()
                };
                assert!(sigma2 > 0.0);
            }
        }
    }
}

/// Self-timing (not a timed assertion): `cargo test --release -- --ignored --nocapture
/// timing_one_fit`.
#[test]
#[ignore]
fn timing_one_fit() {
    let test = "timing_one_fit";
    let Some(path) = data_file(test, "static/adis16405/imu1.csv.gz") else {
        return;
    };
    let x: Vec<f64> = read_columns(&path, &["gyro_x_deg_per_s"])
        .remove(0)
        .into_iter()
        .map(f64::to_radians)
        .collect();
    let wv = classical_wv(&x, max_levels(x.len(), LevelConvention::Estimation), 0.05);
    for model in ["3GM+WN+RW", "5GM+WN+RW+DR"] {
        let mut times: Vec<f64> = (0..21)
            .map(|_| {
                let start = std::time::Instant::now();
                std::hint::black_box(fit(&m(model), &wv, &FitOptions::default()).unwrap());
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        eprintln!(
            "{model} on 1e6 samples (J = {}): median {:.1} ms",
            wv.len(),
            times[10]
        );
    }
}
