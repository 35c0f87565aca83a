use std::path::Path;
use std::sync::OnceLock;

use serde::Serialize;

use super::estimator::cluster_sizes;
use super::*;
use crate::sim::simulate_model;
use crate::stochastic::distributions::chi2_quantile;
use crate::stochastic::process::Process;
use crate::test_data::{read_rows, shared_data, wn_rw_series};

fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
    let rel = ((actual - expected) / expected).abs();
    assert!(
        rel <= tol,
        "{what}: {actual:e} vs {expected:e}, relative error {rel:e} > {tol:e}"
    );
}

fn options(clusters: ClusterSizes, normalisation: Normalisation, ci: CiMethod) -> AllanOptions {
    AllanOptions {
        clusters,
        normalisation,
        ci,
        alpha: 0.05,
    }
}

/// Direct definition: overlapping cluster means, then the squared differences.
fn brute_force_avar(x: &[f64], n: usize, normalisation: Normalisation) -> f64 {
    let len = x.len();
    let means: Vec<f64> = (0..=len - n)
        .map(|k| x[k..k + n].iter().sum::<f64>() / n as f64)
        .collect();
    let all = len - 2 * n + 1;
    let summed = match normalisation {
        Normalisation::Correct => all,
        Normalisation::AvarCompat => all - 1,
    };
    (0..summed)
        .map(|k| (means[k + n] - means[k]).powi(2))
        .sum::<f64>()
        / (2.0 * all as f64)
}

/// OLS slope of ln adev on ln τ over the points `range`.
fn loglog_slope(av: &AllanVariance, range: std::ops::Range<usize>) -> f64 {
    let pts = &av.points[range];
    let xs: Vec<f64> = pts.iter().map(|p| p.tau_s.ln()).collect();
    let ys: Vec<f64> = pts.iter().map(|p| p.adev.ln()).collect();
    let mx = xs.iter().sum::<f64>() / xs.len() as f64;
    let my = ys.iter().sum::<f64>() / ys.len() as f64;
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

// --------------------------------------------------------------------------------------
// Real data: ../shared/data beside the crate.
// --------------------------------------------------------------------------------------

/// Header names and the columns (as text) of a CSV (lines starting with '#' skipped).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let (header, rows) = read_rows(path);
    let cols = (0..header.len())
        .map(|j| rows.iter().map(|r| r[j].clone()).collect())
        .collect();
    (header, cols)
}

fn numeric(col: &[String]) -> Vec<f64> {
    col.iter().map(|s| s.parse().unwrap()).collect()
}

/// Header and numeric columns of a CSV.
type Columns = (Vec<String>, Vec<Vec<f64>>);

/// The six columns of static/adis16405/imu1.csv.gz in file units (deg/s, g), read once.
fn adis_imu1() -> Option<&'static Columns> {
    static DATA: OnceLock<Option<Columns>> = OnceLock::new();
    DATA.get_or_init(|| {
        let data = shared_data("the ADIS16405 imu1 tests")?;
        let (header, cols) = read_csv(&data.join("static/adis16405/imu1.csv.gz"));
        Some((header, cols.iter().map(|c| numeric(c)).collect()))
    })
    .as_ref()
}

/// The imu1 column of a published-table axis name ("Gyro.X" → gyro_x_deg_per_s).
fn adis_column<'a>(data: &'a Columns, axis: &str) -> &'a [f64] {
    let (sensor, letter) = axis.split_once('.').unwrap();
    let prefix = format!("{}_{}_", sensor.to_lowercase(), letter.to_lowercase());
    let idx = data.0.iter().position(|h| h.starts_with(&prefix)).unwrap();
    &data.1[idx]
}

#[test]
fn reproduces_the_avar_package_table_adis_av() {
    let Some(data) = shared_data("reproduces_the_avar_package_table_adis_av") else {
        return;
    };
    let Some(imu1) = adis_imu1() else { return };
    // The table is in file units: level-1 gyro ADEV ≈ 0.26 deg/s, accel ≈ 0.003 g.
    let (header, cols) = read_csv(&data.join("published-tables/adis_av.csv"));
    let col = |name: &str| &cols[header.iter().position(|h| h == name).unwrap()];
    let (axis, level) = (col("axis"), numeric(col("level_i")));
    let (tau, clusters) = (numeric(col("tau_s")), numeric(col("cluster_samples")));
    let fields = ["allan_var", "errors", "adev", "adev_lci", "adev_uci"];
    let table: Vec<Vec<f64>> = fields.iter().map(|f| numeric(col(f))).collect();
    let mut worst = [0.0f64; 5];
    let mut rows = 0;
    for name in [
        "Gyro.X", "Gyro.Y", "Gyro.Z", "Accel.X", "Accel.Y", "Accel.Z",
    ] {
        let x = adis_column(imu1, name);
        let av = allan_variance(x, 0.01, &AllanOptions::avar_compat()).unwrap();
        assert_eq!(av.points.len(), 18, "J = ⌊log2 1e6⌋ − 1 = 18");
        for (r, _) in axis.iter().enumerate().filter(|(_, a)| *a == name) {
            let p = &av.points[level[r] as usize - 1];
            assert_eq!(p.cluster_samples as f64, clusters[r]);
            assert_rel(p.tau_s, tau[r], 1e-12, "tau");
            let ours = [p.avar, p.errors, p.adev, p.adev_lo, p.adev_hi];
            for k in 0..5 {
                let rel = ((ours[k] - table[k][r]) / table[k][r]).abs();
                worst[k] = worst[k].max(rel);
                assert!(
                    rel <= 1e-9,
                    "{name} level {}: {} {:e} vs published {:e} ({rel:e})",
                    level[r],
                    fields[k],
                    ours[k],
                    table[k][r]
                );
            }
            rows += 1;
        }
    }
    assert_eq!(rows, 108);
    eprintln!("adis_av worst relative differences {fields:?}: {worst:?}");
}

#[test]
fn matches_allantools_oadev_on_adis_gyro_x() {
    let Some(imu1) = adis_imu1() else { return };
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/allantools_oadev_adis_imu1_gyro_x.csv"
    ));
    let (header, cols) = read_csv(path);
    let col = |name: &str| numeric(&cols[header.iter().position(|h| h == name).unwrap()]);
    let (m, terms, adev) = (col("cluster_samples"), col("n_terms"), col("adev"));
    let clusters: Vec<usize> = m.iter().map(|&v| v as usize).collect();
    let x = adis_column(imu1, "Gyro.X");
    let opts = options(
        ClusterSizes::Explicit(clusters.clone()),
        Normalisation::Correct,
        CiMethod::Conservative,
    );
    let av = allan_variance(x, 0.01, &opts).unwrap();
    assert_eq!(av.points.len(), clusters.len());
    let mut worst = 0.0f64;
    for (i, p) in av.points.iter().enumerate() {
        assert_eq!(p.cluster_samples, clusters[i]);
        assert_eq!(
            p.n_terms as f64, terms[i],
            "allantools sums N − 2m + 1 terms"
        );
        let rel = ((p.adev - adev[i]) / adev[i]).abs();
        worst = worst.max(rel);
        // Both are the textbook estimator from mean-removed cumulative sums; they differ
        // only by rounding (~1e-13 here), so 1e-11 is a strict check.
        assert!(
            rel <= 1e-11,
            "m = {}: {:e} vs {:e} ({rel:e})",
            clusters[i],
            p.adev,
            adev[i]
        );
    }
    eprintln!("allantools worst relative ADEV difference {worst:e}");
}

#[test]
fn compat_avar_is_twice_the_published_haar_wavelet_variance() {
    let Some(data) = shared_data("compat_avar_is_twice_the_published_haar_wavelet_variance") else {
        return;
    };
    let Some(imu1) = adis_imu1() else { return };
    let (header, cols) = read_csv(&data.join("published-tables/adis_wv.csv"));
    let col = |name: &str| &cols[header.iter().position(|h| h == name).unwrap()];
    let (axis, scale, wv) = (
        col("axis"),
        numeric(col("scale_samples")),
        numeric(col("variance")),
    );
    for name in ["Gyro.X", "Accel.Z"] {
        let av =
            allan_variance(adis_column(imu1, name), 0.01, &AllanOptions::avar_compat()).unwrap();
        for p in &av.points {
            // The table stops at scale 2^18, so the last AV level has no partner.
            let Some(r) = (0..axis.len())
                .find(|&r| axis[r] == name && scale[r] == 2.0 * p.cluster_samples as f64)
            else {
                assert_eq!(p.cluster_samples, 1 << 18);
                continue;
            };
            // AV_compat(n) = 2ν̂²(2n)·(N − 2n)/(N − 2n + 1): within 1e-5 of 2ν̂² here.
            let ratio = p.avar / (2.0 * wv[r]);
            assert!(
                (0.99999..=1.0 + 1e-12).contains(&ratio),
                "{name} n {}: {ratio}",
                p.cluster_samples
            );
        }
    }
}

// --------------------------------------------------------------------------------------
// The estimator
// --------------------------------------------------------------------------------------

#[test]
fn cluster_size_grids() {
    let sizes = |spec: ClusterSizes, len: usize| cluster_sizes(&spec, len);
    let octave = sizes(ClusterSizes::Octave, 1_000_000).unwrap();
    assert_eq!(octave.len(), 18);
    assert_eq!((octave[0], octave[17]), (2, 262_144));
    assert_eq!(sizes(ClusterSizes::Octave, 4).unwrap(), vec![2]);
    assert_eq!(sizes(ClusterSizes::Octave, 7).unwrap(), vec![2]);
    assert_eq!(sizes(ClusterSizes::Octave, 8).unwrap(), vec![2, 4]);
    assert_eq!(
        sizes(ClusterSizes::LogSpaced { per_decade: 4 }, 1000).unwrap(),
        vec![1, 2, 3, 6, 10, 18, 32, 56, 100, 178, 316]
    );
    // Duplicates at the dense start collapse.
    let dense = sizes(ClusterSizes::LogSpaced { per_decade: 20 }, 100).unwrap();
    assert_eq!(&dense[..6], &[1, 2, 3, 4, 5, 6]);
    assert!(dense.windows(2).all(|w| w[0] < w[1]) && *dense.last().unwrap() <= 50);
    assert_eq!(
        sizes(ClusterSizes::Explicit(vec![8, 2, 8, 1]), 16).unwrap(),
        vec![1, 2, 8]
    );
    assert_eq!(
        sizes(ClusterSizes::Explicit(vec![9]), 16),
        Err(AllanError::InvalidClusterSize { n: 9, max: 8 })
    );
    assert_eq!(
        sizes(ClusterSizes::Explicit(vec![0]), 16),
        Err(AllanError::InvalidClusterSize { n: 0, max: 8 })
    );
    assert_eq!(
        sizes(ClusterSizes::Explicit(vec![]), 16),
        Err(AllanError::NoClusterSizes)
    );
    assert_eq!(
        sizes(ClusterSizes::LogSpaced { per_decade: 0 }, 16),
        Err(AllanError::InvalidPerDecade)
    );
}

#[test]
fn hand_computed_values() {
    // x = 1, 3, 2, 6, 4, n = 1: differences 2, −1, 4, −2, squares 4 + 1 + 16 + 4 = 25;
    // Correct 25/(2·4) = 3.125; compat drops the last: 21/(2·4) = 2.625.
    // n = 2: means 2, 2.5, 4, 5; differences 2, 2.5; Correct 10.25/4, compat 4/4.
    let x = [1.0, 3.0, 2.0, 6.0, 4.0];
    let run = |norm| {
        let o = options(
            ClusterSizes::Explicit(vec![1, 2]),
            norm,
            CiMethod::Conservative,
        );
        allan_variance(&x, 0.5, &o).unwrap()
    };
    let correct = run(Normalisation::Correct);
    assert_rel(correct.points[0].avar, 3.125, 1e-15, "n = 1");
    assert_rel(correct.points[1].avar, 10.25 / 4.0, 1e-15, "n = 2");
    assert_eq!(
        (correct.points[0].n_terms, correct.points[1].n_terms),
        (4, 2)
    );
    assert_eq!(correct.points[1].tau_s, 1.0);
    let compat = run(Normalisation::AvarCompat);
    assert_rel(compat.points[0].avar, 2.625, 1e-15, "compat n = 1");
    assert_rel(compat.points[1].avar, 1.0, 1e-15, "compat n = 2");
    assert_eq!((compat.points[0].n_terms, compat.points[1].n_terms), (3, 1));
    // errors = 1/√(2(N/n − 1)): n = 2, N = 5 → 1/√3.
    assert_rel(compat.points[1].errors, 1.0 / 3f64.sqrt(), 1e-15, "errors");
}

#[test]
fn prefix_sums_match_the_direct_definition() {
    // An offset, a trend and noise; every cluster size up to N/2; lengths that split into
    // four equal prefix-sum segments or not, and that are or are not multiples of the
    // accumulator width.
    for len in [1_003, 1_000, 1_024, 4, 5, 6, 7, 9] {
        let noise = simulate_model(&[Process::WhiteNoise { sigma2: 0.3 }], len, 5, 0);
        let x: Vec<f64> = noise
            .iter()
            .enumerate()
            .map(|(i, v)| 7.5 + 1e-3 * i as f64 + v)
            .collect();
        for norm in [Normalisation::Correct, Normalisation::AvarCompat] {
            let all: Vec<usize> = (1..=len / 2).collect();
            let o = options(ClusterSizes::Explicit(all), norm, CiMethod::Conservative);
            let av = allan_variance(&x, 1.0, &o).unwrap();
            for p in &av.points {
                let direct = brute_force_avar(&x, p.cluster_samples, norm);
                if direct == 0.0 {
                    // Compat at n = N/2 sums no term.
                    assert_eq!((p.avar, p.n_terms), (0.0, 0));
                } else {
                    let what = format!("N {len} {norm:?} n {}", p.cluster_samples);
                    assert_rel(p.avar, direct, 1e-10, &what);
                }
            }
        }
    }
}

#[test]
fn constants_do_not_matter_and_inputs_are_checked() {
    let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 4096, 6, 0);
    let shifted: Vec<f64> = x.iter().map(|v| v + 1e3).collect();
    let o = AllanOptions::default();
    let (a, b) = (
        allan_variance(&x, 0.01, &o).unwrap(),
        allan_variance(&shifted, 0.01, &o).unwrap(),
    );
    for (p, q) in a.points.iter().zip(&b.points) {
        // The offset only adds rounding: ~1e3·ε per sample against unit noise.
        assert_rel(q.avar, p.avar, 1e-9, "offset");
    }
    assert_eq!(
        allan_variance(&x[..3], 0.01, &o),
        Err(AllanError::TooShort { samples: 3 })
    );
    assert_eq!(allan_variance(&x, 0.0, &o), Err(AllanError::InvalidDt(0.0)));
    let mut bad = x.clone();
    bad[17] = f64::NAN;
    assert_eq!(
        allan_variance(&bad, 0.01, &o),
        Err(AllanError::NonFinite { index: 17 })
    );
    let o = AllanOptions { alpha: 1.0, ..o };
    assert_eq!(
        allan_variance(&x, 0.01, &o),
        Err(AllanError::InvalidAlpha(1.0))
    );
}

/// Haar MODWT wavelet variance by the pyramid algorithm (periodic filtering, the first
/// 2^j − 1 coefficients dropped), for levels j = 1..=levels: scale τ_j = 2^j.
fn haar_modwt_wv(x: &[f64], levels: u32) -> Vec<f64> {
    let len = x.len();
    let mut v = x.to_vec();
    let mut out = Vec::new();
    for j in 1..=levels {
        let shift = 1usize << (j - 1);
        let mut w = vec![0.0; len];
        let mut next = vec![0.0; len];
        for t in 0..len {
            let lag = v[(t + len - shift) % len];
            w[t] = 0.5 * v[t] - 0.5 * lag;
            next[t] = 0.5 * v[t] + 0.5 * lag;
        }
        let first = (1usize << j) - 1;
        out.push(w[first..].iter().map(|c| c * c).sum::<f64>() / (len - first) as f64);
        v = next;
    }
    out
}

#[test]
fn allan_variance_is_twice_the_haar_wavelet_variance() {
    let model = [
        Process::WhiteNoise { sigma2: 1.0 },
        Process::RandomWalk { gamma2: 1e-4 },
        Process::Quantization { q2: 0.5 },
    ];
    let x = simulate_model(&model, 50_000, 21, 0);
    let wv = haar_modwt_wv(&x, 14);
    let clusters: Vec<usize> = (0..14).map(|j| 1usize << j).collect();
    let o = options(
        ClusterSizes::Explicit(clusters),
        Normalisation::Correct,
        CiMethod::Conservative,
    );
    let av = allan_variance(&x, 0.01, &o).unwrap();
    for (p, nu2) in av.points.iter().zip(&wv) {
        // AV(n) = 2ν²(2n): the same N − 2n + 1 squared cluster differences, ×¼ in W.
        assert_rel(
            p.avar,
            2.0 * nu2,
            1e-10,
            &format!("n {}", p.cluster_samples),
        );
    }
}

// --------------------------------------------------------------------------------------
// Simulated processes
// --------------------------------------------------------------------------------------

const SIM_LEN: usize = 1 << 20;
const DT: f64 = 0.01;

fn simulate_av(process: Process, seed: u64, ci: CiMethod, alpha: f64) -> AllanVariance {
    let x = simulate_model(&[process], SIM_LEN, seed, 0);
    let o = AllanOptions {
        clusters: ClusterSizes::Octave,
        normalisation: Normalisation::Correct,
        ci,
        alpha,
    };
    allan_variance(&x, DT, &o).unwrap()
}

#[test]
fn loglog_slopes_of_the_basic_processes() {
    // N = 2^20, octave levels n = 2 … 2^19 (index i ↔ n = 2^{i+1}).
    // Tolerances are ~5 SD of the slope over 20 seeds (SDs: WN 0.005, QN 1e-4, RW 0.01).
    // WN over n = 2 … 2^14, where the EDF is ≥ 1.5N/n ≈ 96: tolerance 0.03.
    let wn = simulate_av(
        Process::WhiteNoise { sigma2: 1.0 },
        101,
        CiMethod::Conservative,
        0.05,
    );
    let s = loglog_slope(&wn, 0..14);
    assert!((s + 0.5).abs() < 0.03, "WN slope {s}");
    // QN over n = 2 … 2^12: white-angle EDF ≈ N/2, so the slope is nearly exact: 0.002.
    let qn = simulate_av(
        Process::Quantization { q2: 1.0 },
        102,
        CiMethod::Conservative,
        0.05,
    );
    let s = loglog_slope(&qn, 0..12);
    assert!((s + 1.0).abs() < 0.002, "QN slope {s}");
    // RW over n = 8 … 2^14 (below n = 8 the (2n² + 1)/(6n) form bends away from n/3),
    // EDF ≈ N/n: tolerance 0.05.
    let rw = simulate_av(
        Process::RandomWalk { gamma2: 1e-6 },
        103,
        CiMethod::Conservative,
        0.05,
    );
    let s = loglog_slope(&rw, 2..14);
    assert!((s - 0.5).abs() < 0.05, "RW slope {s}");
    // DR: deterministic, every cluster difference is exactly ωn: slope 1 up to rounding.
    let dr = simulate_av(
        Process::Drift { omega: 1e-4 },
        104,
        CiMethod::Conservative,
        0.05,
    );
    let s = loglog_slope(&dr, 0..19);
    assert!((s - 1.0).abs() < 1e-7, "DR slope {s}");
    eprintln!(
        "slopes: WN {:.4}, QN {:.4}, RW {:.4}, DR {:.9}",
        loglog_slope(&wn, 0..14),
        loglog_slope(&qn, 0..12),
        loglog_slope(&rw, 2..14),
        s
    );
}

#[test]
fn simulated_avar_matches_the_implied_avar_within_the_intervals() {
    // 99 % intervals with the EDF of the simulated noise type; each of the 19 levels
    // misses with probability ~1 %, so allow one miss per process.
    let cases = [
        (
            Process::WhiteNoise { sigma2: 2.0 },
            PowerLawNoise::WhiteRate,
            201,
        ),
        (
            Process::Quantization { q2: 0.7 },
            PowerLawNoise::WhiteAngle,
            202,
        ),
        (
            Process::RandomWalk { gamma2: 1e-6 },
            PowerLawNoise::RandomWalkRate,
            203,
        ),
    ];
    for (process, noise, seed) in cases {
        let av = simulate_av(process, seed, CiMethod::Edf(NoiseId::Fixed(noise)), 0.01);
        let misses: Vec<usize> = av
            .points
            .iter()
            .filter(|p| {
                let implied = process.implied_avar(p.cluster_samples as f64).sqrt();
                !(p.adev_lo..=p.adev_hi).contains(&implied)
            })
            .map(|p| p.cluster_samples)
            .collect();
        assert!(
            misses.len() <= 1,
            "{process:?}: implied ADEV outside the CI at n = {misses:?}"
        );
    }
    // DR is deterministic: the estimate equals ω²n²/2 up to the prefix-sum rounding, which
    // for a ramp grows with N² (S_k ~ ωN²/8): 1e-6 relative.
    let dr = Process::Drift { omega: 3e-5 };
    let av = simulate_av(dr, 204, CiMethod::Conservative, 0.05);
    for p in &av.points {
        assert_rel(
            p.avar,
            dr.implied_avar(p.cluster_samples as f64),
            1e-6,
            "DR",
        );
    }
    // GM (AR1) with automatic noise identification (its AVAR changes slope from −1 to +1
    // through a maximum near the correlation time).
    let gm = Process::gauss_markov(0.5, 1e-2, DT);
    let av = simulate_av(gm, 205, CiMethod::Edf(NoiseId::Auto), 0.01);
    let misses = av
        .points
        .iter()
        .filter(|p| {
            let implied = gm.implied_avar(p.cluster_samples as f64).sqrt();
            !(p.adev_lo..=p.adev_hi).contains(&implied)
        })
        .count();
    assert!(misses <= 1, "GM: {misses} levels outside the CI");
}

#[test]
fn edf_intervals_have_their_nominal_coverage() {
    // 400 independent white-noise and random-walk series of 2^14 samples, 95 % intervals
    // with the matching fixed noise type, 13 octave levels each. With correct EDFs the
    // coverage is 95 %; its SE over 400 replicates is ~1.1 % per level. Accept 90-99 %
    // at every level (the EDF formulae are approximations) and 93-97 % on average.
    let len = 1 << 14;
    for (process, noise) in [
        (
            Process::WhiteNoise { sigma2: 1.0 },
            PowerLawNoise::WhiteRate,
        ),
        (
            Process::RandomWalk { gamma2: 1.0 },
            PowerLawNoise::RandomWalkRate,
        ),
    ] {
        let o = AllanOptions {
            ci: CiMethod::Edf(NoiseId::Fixed(noise)),
            ..AllanOptions::default()
        };
        let replicates = 400;
        let mut inside = [0usize; 13];
        for r in 0..replicates {
            let x = simulate_model(&[process], len, 300, r);
            let av = allan_variance(&x, 1.0, &o).unwrap();
            for (count, p) in inside.iter_mut().zip(&av.points) {
                let implied = process.implied_avar(p.cluster_samples as f64).sqrt();
                if (p.adev_lo..=p.adev_hi).contains(&implied) {
                    *count += 1;
                }
            }
        }
        let coverage: Vec<f64> = inside
            .iter()
            .map(|&c| c as f64 / replicates as f64)
            .collect();
        let mean = coverage.iter().sum::<f64>() / coverage.len() as f64;
        eprintln!("{noise:?} coverage per level {coverage:.3?}, mean {mean:.4}");
        assert!(
            coverage.iter().all(|c| (0.90..=0.99).contains(c)),
            "{noise:?} {coverage:?}"
        );
        assert!(
            (0.93..=0.97).contains(&mean),
            "{noise:?} mean coverage {mean}"
        );
    }
}

#[test]
fn automatic_noise_identification_follows_the_slope() {
    let auto = CiMethod::Edf(NoiseId::Auto);
    let wn = simulate_av(Process::WhiteNoise { sigma2: 1.0 }, 401, auto, 0.05);
    // Where the estimate is precise (n ≤ 2^12) the slope is −1 ± noise: white rate or a
    // neighbour, and the EDF is never above the white-rate one (conservative).
    for p in &wn.points[..12] {
        let white = PowerLawNoise::WhiteRate.edf(SIM_LEN, p.cluster_samples);
        assert!(
            p.edf.unwrap() <= white * (1.0 + 1e-12),
            "n {}",
            p.cluster_samples
        );
        assert!(
            matches!(
                p.noise,
                Some(
                    PowerLawNoise::WhiteRate
                        | PowerLawNoise::FlickerRate
                        | PowerLawNoise::FlickerAngle
                        | PowerLawNoise::WhiteAngle
                )
            ),
            "n {}: {:?}",
            p.cluster_samples,
            p.noise
        );
    }
    let qn = simulate_av(Process::Quantization { q2: 1.0 }, 402, auto, 0.05);
    for p in &qn.points[..12] {
        assert!(
            matches!(
                p.noise,
                Some(PowerLawNoise::WhiteAngle | PowerLawNoise::FlickerAngle)
            ),
            "QN n {}: {:?}",
            p.cluster_samples,
            p.noise
        );
    }
    let rw = simulate_av(Process::RandomWalk { gamma2: 1e-6 }, 403, auto, 0.05);
    let rw_hits = rw.points[2..14]
        .iter()
        .filter(|p| matches!(p.noise, Some(PowerLawNoise::RandomWalkRate)))
        .count();
    assert!(rw_hits >= 10, "RW identified at {rw_hits} of 12 levels");
}

#[test]
fn edf_formulae_hand_values() {
    // N = 99 samples → 100 phase points; m = 4.
    let (len, m) = (99, 4);
    let e = |p: PowerLawNoise| p.edf(len, m);
    assert_rel(
        e(PowerLawNoise::WhiteAngle),
        101.0 * 92.0 / (2.0 * 96.0),
        1e-15,
        "WPM",
    );
    let fpm = ((99.0f64 / 8.0).ln() * (9.0f64 * 99.0 / 4.0).ln())
        .sqrt()
        .exp();
    assert_rel(e(PowerLawNoise::FlickerAngle), fpm, 1e-15, "FPM");
    let wfm = (3.0 * 99.0 / 8.0 - 2.0 * 98.0 / 100.0) * 64.0 / 69.0;
    assert_rel(e(PowerLawNoise::WhiteRate), wfm, 1e-15, "WFM");
    assert_rel(
        e(PowerLawNoise::FlickerRate),
        5e4 / (16.0 * 112.0),
        1e-15,
        "FFM",
    );
    let rwfm = 98.0 / 4.0 * (99.0f64.powi(2) - 12.0 * 99.0 + 64.0) / 97.0f64.powi(2);
    assert_rel(e(PowerLawNoise::RandomWalkRate), rwfm, 1e-15, "RWFM");
    assert_rel(
        PowerLawNoise::FlickerRate.edf(len, 1),
        2.0 * 98.0 * 98.0 / (230.0 - 4.9),
        1e-15,
        "FFM m = 1",
    );
    // Positive and finite over the whole range of cluster sizes.
    for len in [4usize, 5, 100, 1_000_001] {
        for m in 1..=len / 2 {
            for p in PowerLawNoise::ALL {
                let v = p.edf(len, m);
                assert!(v.is_finite() && v > 0.0, "{p:?} N {len} m {m}: {v}");
            }
            if m > 64 && len > 1000 {
                break;
            }
        }
    }
    for p in PowerLawNoise::ALL {
        assert_eq!(PowerLawNoise::from_alpha(p.alpha()), Some(p));
    }
}

#[test]
fn interval_constructions() {
    let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 10_000, 7, 0);
    // Conservative: chi-square with N/n − 1 dof.
    let o = options(
        ClusterSizes::Octave,
        Normalisation::Correct,
        CiMethod::Conservative,
    );
    let av = allan_variance(&x, 1.0, &o).unwrap();
    for p in &av.points {
        let dof = 10_000.0 / p.cluster_samples as f64 - 1.0;
        assert_eq!(p.edf, Some(dof));
        assert_eq!(p.noise, None);
        let lo = (dof * p.avar / chi2_quantile(0.975, dof)).sqrt();
        let hi = (dof * p.avar / chi2_quantile(0.025, dof)).sqrt();
        assert_rel(p.adev_lo, lo, 1e-15, "lo");
        assert_rel(p.adev_hi, hi, 1e-15, "hi");
        assert!(p.adev_lo < p.adev && p.adev < p.adev_hi);
    }
    // avar's: adev(1 ∓ 2e).
    let av = allan_variance(&x, 1.0, &AllanOptions::avar_compat()).unwrap();
    for p in &av.points {
        assert_eq!((p.edf, p.noise), (None, None));
        assert_rel(
            p.adev_lo,
            p.adev * (1.0 - 2.0 * p.errors),
            1e-14,
            "compat lo",
        );
        assert_rel(
            p.adev_hi,
            p.adev * (1.0 + 2.0 * p.errors),
            1e-14,
            "compat hi",
        );
    }
}

// --------------------------------------------------------------------------------------
// Noise-term reading and AVLR
// --------------------------------------------------------------------------------------

/// An AllanVariance whose AVAR is exactly `f(n)` at the octave sizes of `len` samples.
fn exact_curve(len: usize, dt: f64, f: impl Fn(f64) -> f64) -> AllanVariance {
    let x = vec![0.0; len];
    let o = options(
        ClusterSizes::Octave,
        Normalisation::Correct,
        CiMethod::Conservative,
    );
    let mut av = allan_variance(&x, dt, &o).unwrap();
    for p in &mut av.points {
        p.avar = f(p.cluster_samples as f64);
        p.adev = p.avar.sqrt();
    }
    av
}

#[test]
fn reading_exact_single_term_curves() {
    let dt = 0.01;
    let len = 1 << 20;
    let reading = |process: Process| {
        read_noise_terms(
            &exact_curve(len, dt, |n| process.implied_avar(n)),
            &ReadingOptions::default(),
        )
    };
    // WN: ADEV = N/√τ exactly, every point on the −½ line.
    let r = reading(Process::white_noise_from_density(2e-3, dt));
    let wn = r.white_noise.unwrap();
    assert_rel(wn.value, 2e-3, 1e-12, "N");
    assert_eq!(wn.n_points, 19);
    assert!(r.random_walk.is_none() && r.quantization.is_none() && r.rate_ramp.is_none());
    assert!(r.bias_instability.is_none(), "monotone curve: no flat part");
    // QN: ADEV = √3Q/τ.
    let r = reading(Process::quantization_from_coefficient(5e-5, dt));
    assert_rel(r.quantization.unwrap().value, 5e-5, 1e-12, "Q");
    assert!(r.white_noise.is_none());
    // DR: ADEV = Rτ/√2.
    let r = reading(Process::drift_from_slope(4e-6, dt));
    assert_rel(r.rate_ramp.unwrap().value, 4e-6, 1e-12, "R");
    // RW: ADEV² = K²τ/3 + K²dt²/(6τ), which is on the +½ line to < 1e-3 for n ≥ 8.
    let r = reading(Process::random_walk_from_coefficient(3e-5, dt));
    let rw = r.random_walk.unwrap();
    assert_rel(rw.value, 3e-5, 0.01, "K");
    assert!(rw.n_points >= 17);
    // A U-shaped WN + RW curve: the minimum is interior, B = min/0.6643.
    let model = [
        Process::white_noise_from_density(1e-3, dt),
        Process::random_walk_from_coefficient(1e-5, dt),
    ];
    let av = exact_curve(len, dt, |n| model.iter().map(|p| p.implied_avar(n)).sum());
    let r = read_noise_terms(&av, &ReadingOptions::default());
    let bi = r.bias_instability.unwrap();
    let (i_min, min) = av
        .points
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev))
        .map(|(i, p)| (i, p.adev))
        .unwrap();
    assert_eq!(bi.tau_s, av.points[i_min].tau_s);
    assert_rel(bi.value, min / BIAS_INSTABILITY_FACTOR, 1e-15, "B");
    assert_rel(
        BIAS_INSTABILITY_FACTOR,
        (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt(),
        1e-15,
        "0.664",
    );
}

#[test]
fn reading_recovers_white_noise_and_random_walk() {
    let (x, n_true, k_true) = wn_rw_series(501);
    let av = allan_variance(&x, DT, &AllanOptions::default()).unwrap();
    let r = read_noise_terms(&av, &ReadingOptions::default());
    let wn = r.white_noise.unwrap();
    let rw = r.random_walk.unwrap();
    eprintln!("reading: {wn:?}\n         {rw:?}");
    // Over 40 seeds: N −½ region of ~9 precise points, relative error +0.6 % on average
    // (the RW share at its upper end biases it up), at most 0.9 %: tolerance 3 %.
    assert_rel(wn.value, n_true, 0.03, "N");
    // K: the +½ region is the last few octaves, EDF ≈ N/n down to ~4 and strongly
    // correlated along one RW path: SD 7 %, at most 24 % over 40 seeds: tolerance 30 %.
    assert_rel(rw.value, k_true, 0.30, "K");
    assert!(rw.tau_min_s > 17.0 && wn.tau_max_s < 17.0);
}

#[test]
fn avlr_recovers_exact_coefficients() {
    let dt = 0.005;
    let (q, n, b, k, r) = (2e-6, 3e-4, 5e-5, 2e-6, 1e-8);
    let bi = (BIAS_INSTABILITY_FACTOR * b).powi(2);
    let procs = [
        Process::quantization_from_coefficient(q, dt),
        Process::white_noise_from_density(n, dt),
        Process::random_walk_from_coefficient(k, dt),
        Process::drift_from_slope(r, dt),
    ];
    let av = exact_curve(1 << 24, dt, |m| {
        bi + procs.iter().map(|p| p.implied_avar(m)).sum::<f64>()
    });
    let fit = fit_avlr(&av, &AvlrOptions::new(&NoiseTerm::ALL)).unwrap();
    for (term, want) in [
        (NoiseTerm::QN, q),
        (NoiseTerm::WN, n),
        (NoiseTerm::BI, b),
        (NoiseTerm::RW, k),
        (NoiseTerm::DR, r),
    ] {
        assert_rel(fit.value(term).unwrap(), want, 1e-6, term.code());
    }
    assert!(fit.rms_log_residual < 1e-9, "{}", fit.rms_log_residual);
    assert_rel(
        fit.avar_at(av.points[3].tau_s),
        av.points[3].avar,
        1e-9,
        "avar_at",
    );
    // A term that is absent comes out as 0 (the constraint is active), the others exact.
    let model = [procs[1], procs[2]];
    let av = exact_curve(1 << 20, dt, |m| {
        model.iter().map(|p| p.implied_avar(m)).sum()
    });
    let fit = fit_avlr(
        &av,
        &AvlrOptions {
            tau_ranges_s: vec![(0.0, 1e9)],
            weighting: AvlrWeighting::Uniform,
            ..AvlrOptions::new(&[NoiseTerm::WN, NoiseTerm::RW, NoiseTerm::DR])
        },
    )
    .unwrap();
    assert_rel(fit.value(NoiseTerm::WN).unwrap(), n, 1e-9, "WN");
    assert_rel(fit.value(NoiseTerm::RW).unwrap(), k, 1e-9, "RW");
    assert!(
        fit.value(NoiseTerm::DR).unwrap() < 1e-3 * r,
        "DR {:?}",
        fit.value(NoiseTerm::DR)
    );
    assert_eq!(fit.value(NoiseTerm::QN), None);
    let ps = fit.processes();
    assert_eq!(ps.len(), 3);
    assert_rel(
        ps[0].implied_avar(4.0),
        model[0].implied_avar(4.0),
        1e-9,
        "process WN",
    );
    // Errors.
    let bad = |terms: Vec<NoiseTerm>, ranges: Vec<(f64, f64)>| {
        fit_avlr(
            &av,
            &AvlrOptions {
                tau_ranges_s: ranges,
                ..AvlrOptions::new(&terms)
            },
        )
    };
    assert_eq!(bad(vec![], vec![]), Err(AllanError::InvalidTerms));
    assert_eq!(
        bad(vec![NoiseTerm::WN, NoiseTerm::WN], vec![]),
        Err(AllanError::InvalidTerms)
    );
    assert_eq!(
        bad(vec![NoiseTerm::WN], vec![(1e6, 1e7)]),
        Err(AllanError::NoPoints)
    );
}

#[test]
fn avlr_recovers_white_noise_and_random_walk_from_simulation() {
    let (x, n_true, k_true) = wn_rw_series(501);
    let av = allan_variance(&x, DT, &AllanOptions::default()).unwrap();
    let fit = fit_avlr(&av, &AvlrOptions::new(&[NoiseTerm::WN, NoiseTerm::RW])).unwrap();
    eprintln!(
        "avlr: {:?}, rms log residual {:.4}",
        fit.terms, fit.rms_log_residual
    );
    // EDF-weighted log-space least squares over all 21 levels. Over 20 seeds: N SD 0.05 %,
    // at most 0.1 %; K SD 2.5 %, at most 4.5 % (unweighted: N 1.5 %, K 15 % SD).
    // Tolerances 0.5 % and 12 %.
    assert_rel(fit.value(NoiseTerm::WN).unwrap(), n_true, 0.005, "N");
    assert_rel(fit.value(NoiseTerm::RW).unwrap(), k_true, 0.12, "K");
}

#[test]
fn adis_noise_terms_are_plausible() {
    let Some(imu1) = adis_imu1() else { return };
    // Gyro X in deg/s: ARW ≈ 0.036 deg/s at τ = 1.28 s on the −½ line, so N ≈ 0.04
    // deg/√s (≈ 2.4 deg/√h); the minimum ADEV ≈ 0.0052 deg/s at τ ≈ 1311 s.
    let av = allan_variance(adis_column(imu1, "Gyro.X"), 0.01, &AllanOptions::default()).unwrap();
    let r = read_noise_terms(&av, &ReadingOptions::default());
    eprintln!("ADIS gyro x reading: {r:?}");
    let wn = r.white_noise.unwrap();
    assert!((0.035..0.045).contains(&wn.value), "N {}", wn.value);
    let bi = r.bias_instability.unwrap();
    assert_rel(bi.adev_min, 0.005_213, 1e-3, "min ADEV");
    assert_eq!(bi.tau_s, 1310.72);
}

#[test]
fn results_round_trip_through_the_cache_format() {
    fn round_trip<T: Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug>(v: &T) {
        let mut bytes = Vec::new();
        ciborium::into_writer(v, &mut bytes).unwrap();
        let back: T = ciborium::from_reader(bytes.as_slice()).unwrap();
        assert_eq!(&back, v);
    }
    let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 256, 9, 0);
    let av = allan_variance(&x, 0.01, &AllanOptions::default()).unwrap();
    assert!(av.points.iter().all(|p| p.avar.is_finite() && p.avar > 0.0));
    round_trip(&av);
    round_trip(&read_noise_terms(&av, &ReadingOptions::default()));
    round_trip(&AllanOptions::avar_compat());
}
