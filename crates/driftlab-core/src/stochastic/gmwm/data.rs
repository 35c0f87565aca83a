//! The data of a GMWM fit: one or several wavelet variances stacked into rows, with the
//! diagonal weight Ω^{1/2}, the interval-implied variances and what the starts need.

use nalgebra::{DMatrix, DVector};

use super::GmwmError;
use crate::stochastic::distributions::normal_quantile;
use crate::stochastic::wavelet::WaveletVariance;

/// The stacked data of one or several wavelet variances: one row per (replicate, level).
#[derive(Clone, Debug, PartialEq)]
pub struct WvData {
    /// Scale of each row [samples].
    pub(super) tau: Vec<f64>,
    /// ν̂ of each row [u²].
    pub(super) nu_hat: Vec<f64>,
    /// Ω^{1/2} of each row: 1/(hi − lo).
    pub(super) weight: Vec<f64>,
    /// V_jj estimated from the interval of each row: ((hi − lo)/(2 z_{1−α/2}))².
    pub(super) interval_variance: Vec<f64>,
    /// Distinct scales, ascending.
    pub(super) distinct: Vec<f64>,
    /// Index into `distinct` of each row.
    pub(super) row_scale: Vec<usize>,
    /// Mean ν̂ per distinct scale (for starting values).
    pub(super) curve: Vec<f64>,
    /// Rows of each replicate.
    pub(super) blocks: Vec<std::ops::Range<usize>>,
    /// Level 2 interval of the first replicate and level 1 estimate (dominance rule).
    pub(super) dominance: (f64, f64, f64),
    /// Series length of the first replicate.
    pub(super) n: usize,
}

impl WvData {
    /// Rows of one wavelet variance.
    ///
    /// # Errors
    /// [`GmwmError::InvalidLevel`] for a non-positive estimate or interval width.
    pub fn new(wv: &WaveletVariance) -> Result<WvData, GmwmError> {
        WvData::replicates(std::slice::from_ref(wv))
    }

    /// Stacked rows of several wavelet variances of the same sensor type.
    ///
    /// # Errors
    /// [`GmwmError::NoData`], [`GmwmError::InvalidLevel`].
    pub fn replicates(wvs: &[WaveletVariance]) -> Result<WvData, GmwmError> {
        let first = wvs.first().ok_or(GmwmError::NoData)?;
        let mut tau = Vec::new();
        let mut nu_hat = Vec::new();
        let mut weight = Vec::new();
        let mut interval_variance = Vec::new();
        let mut blocks = Vec::new();
        for (r, wv) in wvs.iter().enumerate() {
            let z = normal_quantile(1.0 - wv.alpha / 2.0);
            let start = tau.len();
            for j in 0..wv.len() {
                let (v, lo, hi) = (wv.variance[j], wv.ci_low[j], wv.ci_high[j]);
                let width = hi - lo;
                if !(v > 0.0 && v.is_finite() && width > 0.0 && width.is_finite()) {
                    return Err(GmwmError::InvalidLevel {
                        replicate: r,
                        level: wv.levels[j],
                        variance: v,
                        low: lo,
                        high: hi,
                    });
                }
                tau.push(wv.scales[j]);
                nu_hat.push(v);
                weight.push(1.0 / width);
                interval_variance.push((width / (2.0 * z)).powi(2));
            }
            blocks.push(start..tau.len());
        }
        let mut distinct = tau.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        let row_scale: Vec<usize> = tau
            .iter()
            .map(|t| {
                distinct
                    .binary_search_by(|d| d.total_cmp(t))
                    .expect("present")
            })
            .collect();
        let mut sums = vec![0.0; distinct.len()];
        let mut counts = vec![0usize; distinct.len()];
        for (&d, &v) in row_scale.iter().zip(&nu_hat) {
            sums[d] += v;
            counts[d] += 1;
        }
        let curve = sums
            .iter()
            .zip(&counts)
            .map(|(s, &c)| s / c as f64)
            .collect();
        let dominance = if first.len() >= 2 {
            (first.variance[0], first.ci_low[1], first.ci_high[1])
        } else {
            (first.variance[0], first.variance[0], first.variance[0])
        };
        Ok(WvData {
            tau,
            nu_hat,
            weight,
            interval_variance,
            distinct,
            row_scale,
            curve,
            blocks,
            dominance,
            n: first.n,
        })
    }

    /// Number of rows (levels summed over replicates).
    pub fn len(&self) -> usize {
        self.tau.len()
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.tau.is_empty()
    }

    /// Scale of each row [samples].
    pub fn scales(&self) -> &[f64] {
        &self.tau
    }

    /// ν̂ of each row [u²].
    pub fn variance(&self) -> &[f64] {
        &self.nu_hat
    }

    /// Ω_jj of each row.
    pub fn omega(&self) -> Vec<f64> {
        self.weight.iter().map(|w| w * w).collect()
    }

    /// The diagonal covariance of ν̂ estimated from the intervals, per row.
    pub fn interval_covariance(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_column_slice(&self.interval_variance))
    }

    /// Row ranges of the replicates.
    pub fn blocks(&self) -> &[std::ops::Range<usize>] {
        &self.blocks
    }

    /// Number of levels of the smallest replicate (the identifiability limit).
    pub fn min_levels(&self) -> usize {
        self.blocks.iter().map(|b| b.len()).min().unwrap_or(0)
    }
}
