//! Consistency tuning on real data: how much to inflate the sensor states' process noise so
//! that a filter's covariance tells the truth about its outage errors.
//!
//! On a recorded drive the stochastic model is never complete (vibration rectification,
//! scale-factor and misalignment errors, timing): a filter with datasheet or Allan-derived
//! noise is overconfident in the outages (drive0708: 15 % of outage epochs inside 3σ, mean
//! NEES ≈ 160). The procedure (docs/drive0708.md):
//!
//! 1. run the variant over a grid of factors k on the σ of its sensor states' driving noise
//!    (`noise_scale`, [`crate::nav::error_model::ErrorModel::scale_sensor_noise`]), on every
//!    outage scheme of interest;
//! 2. for each run take, over the outage epochs, the share inside 3σ horizontally (north and
//!    east) and the mean over the outages of each outage's mean position NEES, with its band
//!    for that many outages ([`crate::nav::outage::Consistency`]);
//! 3. choose the smallest k for which, on every scheme, the share is at least the target
//!    (0.9) and the mean NEES is not above its band — the tightest covariance that is still
//!    honest; report the outage errors beside it (inflating the noise costs accuracy when it
//!    lets GNSS pull the biases around).
//!
//! [`choose_noise_scale`] is step 3, a pure function of the runs' figures.

use serde::{Deserialize, Serialize};

use super::outage::Consistency;

/// One run of the grid: a factor and, per outage scheme, the RMS of the per-outage maximum
/// horizontal error [m] and the consistency over the outage epochs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuningPoint {
    pub noise_scale: f64,
    pub schemes: Vec<(f64, Consistency)>,
}

/// The verdict on one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// Some scheme has fewer than the target share inside 3σ or a mean NEES above its band.
    Optimistic,
    /// Every scheme meets the target share and has its mean NEES inside the band.
    Consistent,
    /// Every scheme meets the target share, but some mean NEES lies below its band.
    Pessimistic,
}

/// The verdict of `point` for the target share `target` inside 3σ (e.g. 0.9).
pub fn verdict(point: &TuningPoint, target: f64) -> Verdict {
    let mut pessimistic = false;
    for (_, c) in &point.schemes {
        if c.share_horizontal_within_3sigma < target || c.mean_group_nees > c.mean_nees_band[1] {
            return Verdict::Optimistic;
        }
        pessimistic |= c.mean_group_nees < c.mean_nees_band[0];
    }
    if pessimistic {
        Verdict::Pessimistic
    } else {
        Verdict::Consistent
    }
}

/// Step 3 of the procedure: the index of the point with the smallest factor that is not
/// optimistic (consistent, or pessimistic when the grid jumps over the band); `None` when
/// every point is optimistic (extend the grid upwards).
pub fn choose_noise_scale(points: &[TuningPoint], target: f64) -> Option<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].noise_scale.total_cmp(&points[b].noise_scale));
    order
        .into_iter()
        .find(|&i| verdict(&points[i], target) != Verdict::Optimistic)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A consistency figure with the given share and mean NEES, band [1.73, 4.61] (11
    /// outages of 3 degrees of freedom at 95 %).
    fn c(share: f64, nees: f64) -> Consistency {
        Consistency {
            epochs: 600,
            share_within_3sigma: [share; 3],
            share_all_within_3sigma: share,
            share_horizontal_within_3sigma: share,
            mean_nees: nees,
            nees_band: [0.216, 9.348],
            share_nees_in_band: 0.5,
            share_nees_below_upper: 0.5,
            groups: 11,
            mean_group_nees: nees,
            mean_nees_band: [1.73, 4.61],
        }
    }

    #[test]
    fn the_smallest_honest_factor_is_chosen() {
        // drive0708's NHC + ZUPT extended variant (docs/drive0708.md): k = 3 and 10 are
        // overconfident on the 15 s scheme, 20 is consistent on all three, 30 pessimistic.
        let p = |k: f64, s: [(f64, f64); 3]| TuningPoint {
            noise_scale: k,
            schemes: s.iter().map(|&(sh, n)| (1.0, c(sh, n))).collect(),
        };
        let grid = vec![
            p(30.0, [(0.992, 2.49), (1.0, 1.88), (1.0, 2.14)]),
            p(3.0, [(0.571, 35.1), (0.833, 14.0), (0.903, 11.3)]),
            p(20.0, [(0.988, 3.75), (1.0, 2.37), (1.0, 2.33)]),
            p(10.0, [(0.876, 8.14), (1.0, 4.00), (1.0, 3.55)]),
        ];
        assert_eq!(verdict(&grid[1], 0.9), Verdict::Optimistic);
        assert_eq!(verdict(&grid[3], 0.9), Verdict::Optimistic);
        assert_eq!(verdict(&grid[2], 0.9), Verdict::Consistent);
        assert_eq!(choose_noise_scale(&grid, 0.9), Some(2));
        // A mean NEES below the band is pessimistic, but still chosen when it comes first.
        let low = vec![p(30.0, [(1.0, 1.2), (1.0, 1.5), (1.0, 1.4)])];
        assert_eq!(verdict(&low[0], 0.9), Verdict::Pessimistic);
        assert_eq!(choose_noise_scale(&low, 0.9), Some(0));
        // Nothing honest on the grid.
        assert_eq!(choose_noise_scale(&grid[1..2], 0.9), None);
    }
}
