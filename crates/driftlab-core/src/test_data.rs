//! Test support, not API: for the core's tests and, through the `test-data` feature, for the
//! tests of the crates built on it. Access to `../shared/data` (third-party data, never copied
//! into the crate): paths, a skip notice when the folder is absent, a tiny CSV / CSV.gz reader;
//! synthetic series and wavelet variances of known models.
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::sim::simulate_model;
use crate::stochastic::distributions::chi2_quantile;
use crate::stochastic::process::Process;
use crate::stochastic::wavelet::{WaveletVariance, WvKind};

/// `../shared/data` relative to the package root.
pub const DATA_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");

/// Whether a missing data set fails the test instead of skipping it: CI (`.ci/run`) sets
/// `DRIFTLAB_REQUIRE_DATA=1`, since CI always has `../shared/data`.
pub fn data_required() -> bool {
    std::env::var_os("DRIFTLAB_REQUIRE_DATA").is_some_and(|v| !v.is_empty() && v != "0")
}

/// The path of `relative` inside the data folder, or `None` (after printing why the test
/// is skipped) when the folder or the file is absent; a panic instead under
/// [`data_required`].
pub fn data_file(test: &str, relative: &str) -> Option<PathBuf> {
    let path = Path::new(DATA_DIR).join(relative);
    if path.exists() {
        return Some(path);
    }
    let why = format!("{test}: {} not found", path.display());
    assert!(!data_required(), "{why}, and DRIFTLAB_REQUIRE_DATA is set");
    eprintln!("skipping {why}");
    None
}

/// Header and rows of a comma-separated file (gzip-compressed if its name ends in .gz),
/// each field as text. No quoting: the data files have none.
pub fn read_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let file =
        std::fs::File::open(path).unwrap_or_else(|e| panic!("cannot open {}: {e}", path.display()));
    let reader: Box<dyn Read> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::read::GzDecoder::new(file))
    } else {
        Box::new(file)
    };
    // Comment lines (`# …`) are skipped.
    let mut lines = BufReader::new(reader)
        .lines()
        .filter(|l| l.as_ref().map_or(true, |l| !l.starts_with('#')));
    let split = |line: String| {
        line.split(',')
            .map(|f| f.trim().to_owned())
            .collect::<Vec<_>>()
    };
    let header = split(lines.next().expect("empty file").expect("read error"));
    let rows = lines.map(|line| split(line.expect("read error"))).collect();
    (header, rows)
}

/// The named numeric columns of a CSV / CSV.gz file, in the order asked.
pub fn read_columns(path: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let file =
        std::fs::File::open(path).unwrap_or_else(|e| panic!("cannot open {}: {e}", path.display()));
    let reader: Box<dyn Read> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::read::GzDecoder::new(file))
    } else {
        Box::new(file)
    };
    let mut lines = BufReader::new(reader).lines();
    let header = lines.next().expect("empty file").expect("read error");
    let header: Vec<&str> = header.split(',').collect();
    let index: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .unwrap_or_else(|| panic!("no column {n} in {}", path.display()))
        })
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for (row, line) in lines.enumerate() {
        let line = line.expect("read error");
        let fields: Vec<&str> = line.split(',').collect();
        for (column, &i) in columns.iter_mut().zip(&index) {
            let value = fields[i].parse::<f64>().unwrap_or_else(|e| {
                panic!("{} row {}: {:?}: {e}", path.display(), row + 2, fields[i])
            });
            column.push(value);
        }
    }
    columns
}

/// The data folder itself, or `None` (after printing why the test is skipped).
pub fn shared_data(test: &str) -> Option<PathBuf> {
    data_file(test, "")
}

/// 3GM+WN+RW at 100 Hz with correlation times 0.1 s, 1 s and 10 s (per-sample parameters).
pub fn three_gm_truth() -> Vec<Process> {
    let dt = 0.01;
    vec![
        // β = 1/τ_c.
        Process::gauss_markov(10.0, 0.5, dt),
        Process::gauss_markov(1.0, 0.25, dt),
        Process::gauss_markov(0.1, 0.15, dt),
        Process::WhiteNoise { sigma2: 1.0 },
        Process::RandomWalk { gamma2: 1e-5 },
    ]
}

/// WN + RW at 100 Hz, 2^22 samples (11.7 h), stream 0 of `seed`: N = 1e-3 u·√s,
/// K = 1e-4 u/√s, so the ADEV lines cross at τ = √3 N/K ≈ 17 s, with 9 octaves of −½ slope
/// below and 7 of +½ above. Returns the series, N and K.
pub fn wn_rw_series(seed: u64) -> (Vec<f64>, f64, f64) {
    let dt = 0.01;
    let (n_true, k_true) = (1e-3, 1e-4);
    let model = [
        Process::white_noise_from_density(n_true, dt),
        Process::random_walk_from_coefficient(k_true, dt),
    ];
    (simulate_model(&model, 1 << 22, seed, 0), n_true, k_true)
}

/// A classical WV equal to the implied WV of `processes` at levels 1..=`levels`, with the eta3
/// intervals a series of `n` samples would have.
pub fn synthetic_wv(processes: &[Process], n: usize, levels: u32) -> WaveletVariance {
    let alpha = 0.05;
    let levels_v: Vec<u32> = (1..=levels).collect();
    let scales: Vec<f64> = levels_v.iter().map(|&j| f64::from(j).exp2()).collect();
    let variance: Vec<f64> = scales
        .iter()
        .map(|&t| processes.iter().map(|p| p.implied_wv(t)).sum())
        .collect();
    let coefficients: Vec<usize> = levels_v.iter().map(|&j| n - (1 << j) + 1).collect();
    let dof: Vec<f64> = coefficients
        .iter()
        .zip(&scales)
        .map(|(&m, &t)| (m as f64 / t).max(1.0))
        .collect();
    let ci_low = variance
        .iter()
        .zip(&dof)
        .map(|(v, &e)| e * v / chi2_quantile(1.0 - alpha / 2.0, e))
        .collect();
    let ci_high = variance
        .iter()
        .zip(&dof)
        .map(|(v, &e)| e * v / chi2_quantile(alpha / 2.0, e))
        .collect();
    WaveletVariance {
        kind: WvKind::Classical,
        n,
        levels: levels_v,
        scales,
        variance,
        ci_low,
        ci_high,
        coefficients,
        dof,
        alpha,
    }
}
