//! Compact series of a navigated drive for figures: the reference's horizontal track in
//! metres north and east of its first epoch, the solution during the outages on the same
//! axes, and the horizontal error against time. Each is thinned to a bounded number of points
//! ([`thin`]) that keeps, for every outage, its first and last epoch, the epoch before it and
//! (for errors) its largest error, and spends at least half of the budget inside the outages,
//! so the drift stays visible while the aided stretches are sampled more coarsely.

use serde::{Deserialize, Serialize};

use super::earth::ned_offset;
use super::outage::{ErrorSample, OutageWindow, Reference};

/// Most points per curve that a drive's summary carries for figures.
pub const FIGURE_POINTS: usize = 2000;

/// A horizontal track: points in metres north and east of an origin, with their times and the
/// outage each lies in.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanarTrack {
    /// Time of each point [s] (the drive's time base).
    pub time_s: Vec<f64>,
    /// North of the origin [m], along the origin's NED frame.
    pub north_m: Vec<f64>,
    /// East of the origin [m], along the origin's NED frame.
    pub east_m: Vec<f64>,
    /// Index of the outage window containing the point (into the drive's windows), if any.
    pub outage: Vec<Option<usize>>,
}

/// Horizontal position error against time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorSeries {
    /// Time of each point [s] (the drive's time base).
    pub time_s: Vec<f64>,
    /// Horizontal error √(δN² + δE²) [m].
    pub horizontal_m: Vec<f64>,
    /// Index of the outage window containing the point, if any.
    pub outage: Vec<Option<usize>>,
}

/// The increasing indices of at most `max_points` of the samples whose outage memberships
/// are `outage`: all of them when they fit, else the first and last sample, for every run of
/// one outage its first and last sample and the sample before it, every index in `keep`, and
/// evenly strided samples inside the outages (at least half of the remaining budget, more
/// when the rest needs less) and outside them. When the kept samples alone exceed
/// `max_points` (over a quarter as many outage runs as points), only they are returned.
pub fn thin(outage: &[Option<usize>], keep: &[usize], max_points: usize) -> Vec<usize> {
    let n = outage.len();
    if n <= max_points {
        return (0..n).collect();
    }
    let mut chosen = vec![false; n];
    chosen[0] = true;
    chosen[n - 1] = true;
    for (i, o) in outage.iter().enumerate() {
        let Some(k) = *o else { continue };
        let starts = i == 0 || outage[i - 1] != Some(k);
        let ends = i + 1 == n || outage[i + 1] != Some(k);
        if starts {
            chosen[i.saturating_sub(1)] = true;
        }
        chosen[i] |= starts || ends;
    }
    for &i in keep.iter().filter(|&&i| i < n) {
        chosen[i] = true;
    }
    let fixed = chosen.iter().filter(|c| **c).count();
    let free = max_points.saturating_sub(fixed);
    let inside = outage.iter().filter(|o| o.is_some()).count();
    let outside = n - inside;
    let for_inside = inside.min((free / 2).max(free - outside.min(free)));
    let for_outside = free - for_inside;
    let stride = |count: usize, budget: usize| (budget > 0).then(|| count.div_ceil(budget));
    let strides = [
        stride(outside, for_outside.min(outside)),
        stride(inside, for_inside),
    ];
    let mut seen = [0usize; 2];
    for (i, o) in outage.iter().enumerate() {
        let group = usize::from(o.is_some());
        if let Some(s) = strides[group]
            && seen[group] % s == 0
        {
            chosen[i] = true;
        }
        seen[group] += 1;
    }
    (0..n).filter(|&i| chosen[i]).collect()
}

impl PlanarTrack {
    /// The points at `indices`.
    fn pick(&self, indices: &[usize]) -> PlanarTrack {
        PlanarTrack {
            time_s: indices.iter().map(|&i| self.time_s[i]).collect(),
            north_m: indices.iter().map(|&i| self.north_m[i]).collect(),
            east_m: indices.iter().map(|&i| self.east_m[i]).collect(),
            outage: indices.iter().map(|&i| self.outage[i]).collect(),
        }
    }

    /// At most `max_points` of the track's points, chosen by [`thin`].
    pub fn thinned(&self, max_points: usize) -> PlanarTrack {
        self.pick(&thin(&self.outage, &[], max_points))
    }

    /// North and east [m] at time `t_s`, interpolated linearly; `None` outside the track.
    fn at(&self, t_s: f64) -> Option<(f64, f64)> {
        let i = self.time_s.partition_point(|&t| t <= t_s);
        if i == 0 {
            return None;
        }
        let a = i - 1;
        if self.time_s[a] == t_s {
            return Some((self.north_m[a], self.east_m[a]));
        }
        let b = i;
        let t = *self.time_s.get(b)?;
        let u = (t_s - self.time_s[a]) / (t - self.time_s[a]);
        let lerp = |x: &[f64]| x[a] + u * (x[b] - x[a]);
        Some((lerp(&self.north_m), lerp(&self.east_m)))
    }

    /// The solution during the outages on this (reference) track's axes: at every error
    /// sample inside an outage, the reference at its time plus its north and east error
    /// (solution − reference); thinned to `max_points`, keeping each outage's largest error.
    /// Neglects the rotation between the NED frames of the origin and of the sample (below
    /// 1 cm for a 100 m error 1 km away).
    pub fn solution_in_outages(&self, samples: &[ErrorSample], max_points: usize) -> PlanarTrack {
        let mut all = PlanarTrack::default();
        let mut errors = Vec::new();
        for s in samples.iter().filter(|s| s.outage.is_some()) {
            let Some((n, e)) = self.at(s.time_s) else {
                continue;
            };
            all.time_s.push(s.time_s);
            all.north_m.push(n + s.ned_m[0]);
            all.east_m.push(e + s.ned_m[1]);
            all.outage.push(s.outage);
            errors.push(s.horizontal_m());
        }
        all.pick(&thin(&all.outage, &peaks(&all.outage, &errors), max_points))
    }
}

/// For every outage, the index of its largest value.
fn peaks(outage: &[Option<usize>], values: &[f64]) -> Vec<usize> {
    let mut best: Vec<(usize, usize)> = Vec::new();
    for (i, (o, v)) in outage.iter().zip(values).enumerate() {
        let Some(k) = *o else { continue };
        match best.iter_mut().find(|(kk, _)| *kk == k) {
            Some(b) if values[b.1] < *v => b.1 = i,
            Some(_) => {}
            None => best.push((k, i)),
        }
    }
    best.into_iter().map(|(_, i)| i).collect()
}

/// The reference's horizontal track between `from_s` and `to_s` (inclusive), in metres north
/// and east of its first epoch in that span (exact ECEF offsets in that epoch's NED frame),
/// each point marked with the window of `windows` containing it.
pub fn reference_track(
    reference: &Reference,
    from_s: f64,
    to_s: f64,
    windows: &[OutageWindow],
) -> PlanarTrack {
    let mut track = PlanarTrack::default();
    let mut epochs = reference
        .epochs
        .iter()
        .filter(|e| (from_s..=to_s).contains(&e.time_s));
    let Some(origin) = epochs.next() else {
        return track;
    };
    for e in std::iter::once(origin).chain(epochs) {
        let d = ned_offset(&origin.pos, &e.pos);
        track.time_s.push(e.time_s);
        track.north_m.push(d.x);
        track.east_m.push(d.y);
        track
            .outage
            .push(windows.iter().position(|w| w.contains(e.time_s)));
    }
    track
}

/// The horizontal error of every sample against time, thinned to `max_points` keeping each
/// outage's largest error (so the maxima of Table 6 are on the curve).
pub fn error_series(samples: &[ErrorSample], max_points: usize) -> ErrorSeries {
    let outage: Vec<Option<usize>> = samples.iter().map(|s| s.outage).collect();
    let errors: Vec<f64> = samples.iter().map(ErrorSample::horizontal_m).collect();
    let kept = thin(&outage, &peaks(&outage, &errors), max_points);
    ErrorSeries {
        time_s: kept.iter().map(|&i| samples[i].time_s).collect(),
        horizontal_m: kept.iter().map(|&i| errors[i]).collect(),
        outage: kept.iter().map(|&i| outage[i]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::earth::Geodetic;
    use crate::nav::outage::RefEpoch;

    /// Membership of `n` samples at 1 Hz (sample i at i s) in windows (start, end].
    fn membership(n: usize, windows: &[(usize, usize)]) -> Vec<Option<usize>> {
        (0..n)
            .map(|i| windows.iter().position(|&(a, b)| i > a && i <= b))
            .collect()
    }

    #[test]
    fn thinning_keeps_everything_that_fits_and_the_outage_landmarks_otherwise() {
        let short = membership(50, &[(10, 20)]);
        assert_eq!(thin(&short, &[], 50), (0..50).collect::<Vec<_>>());
        let outage = membership(10_000, &[(3000, 3600), (7000, 7600)]);
        let kept = thin(&outage, &[3333], 500);
        assert!(kept.len() <= 500, "{}", kept.len());
        assert!(kept.windows(2).all(|p| p[0] < p[1]));
        // Ends of the data, each outage's first and last sample and the one before it, `keep`.
        for i in [0, 9999, 3000, 3001, 3600, 7000, 7001, 7600, 3333] {
            assert!(kept.contains(&i), "{i} dropped");
        }
        // At least half of the 491 free points go to the 1200 outage samples: every 5th.
        let inside: Vec<usize> = kept
            .iter()
            .copied()
            .filter(|&i| outage[i].is_some())
            .collect();
        assert!(inside.len() >= 240, "{}", inside.len());
        let largest_gap = |v: &[usize], lo: usize, hi: usize| {
            v.windows(2)
                .filter(|p| p[0] >= lo && p[1] <= hi)
                .map(|p| p[1] - p[0])
                .max()
                .unwrap()
        };
        assert!(largest_gap(&inside, 3001, 3600) <= 5);
        // The other 8800 samples share the rest: gaps of at most ⌈8800 / 246⌉ = 36.
        assert!(largest_gap(&kept, 0, 3000) <= 36);
        // More landmarks than points: the landmarks only.
        let many: Vec<(usize, usize)> = (0..100).map(|k| (10 * k + 2, 10 * k + 5)).collect();
        let outage = membership(1000, &many);
        let kept = thin(&outage, &[], 10);
        let landmarks: Vec<usize> = std::iter::once(0)
            .chain((0..100).flat_map(|k| [10 * k + 2, 10 * k + 3, 10 * k + 5]))
            .chain([999])
            .collect();
        assert_eq!(kept, landmarks);
    }

    /// WGS-84 semi-major axis [m] and first eccentricity squared.
    const A_M: f64 = 6_378_137.0;
    const E2: f64 = 6.694_379_990_14e-3;

    /// A reference along the parallel at 45° N, height 100 m: epoch k at t = k s and
    /// longitude (k − 5) δ, δ chosen for ~10 m per epoch; with the exact north and east of
    /// each epoch relative to epoch 5 on the ellipsoid: a parallel of radius (N + h) cos φ, so
    /// east = (N + h) cos φ sin Δλ and north = (N + h) sin φ cos φ (1 − cos Δλ).
    fn parallel() -> (Reference, Vec<(f64, f64)>) {
        let (lat, h) = (45f64.to_radians(), 100.0);
        let radius = A_M / (1.0 - E2 * lat.sin().powi(2)).sqrt() + h;
        let delta = 10.0 / (radius * lat.cos());
        let mut epochs = Vec::new();
        let mut expected = Vec::new();
        for k in 0..=105 {
            let dl = (k as f64 - 5.0) * delta;
            epochs.push(RefEpoch {
                time_s: k as f64,
                pos: Geodetic::new(lat, dl, h),
                att: None,
            });
            expected.push((
                radius * lat.sin() * lat.cos() * (1.0 - dl.cos()),
                radius * lat.cos() * dl.sin(),
            ));
        }
        let reference = Reference {
            epochs,
            point_b_m: [0.0; 3],
        };
        (reference, expected)
    }

    fn windows() -> Vec<OutageWindow> {
        vec![
            OutageWindow::new(20.0, 30.0).unwrap(),
            OutageWindow::new(60.0, 70.0).unwrap(),
        ]
    }

    #[test]
    fn the_reference_track_is_metres_north_and_east_of_its_first_epoch() {
        let (reference, expected) = parallel();
        let track = reference_track(&reference, 5.0, 100.0, &windows());
        assert_eq!(track.time_s.len(), 96);
        for (i, &t) in track.time_s.iter().enumerate() {
            let (n, e) = expected[t as usize];
            assert!(
                (track.north_m[i] - n).abs() < 1e-6,
                "{t}: {}",
                track.north_m[i]
            );
            assert!(
                (track.east_m[i] - e).abs() < 1e-6,
                "{t}: {}",
                track.east_m[i]
            );
            let inside = match t {
                t if t > 20.0 && t <= 30.0 => Some(0),
                t if t > 60.0 && t <= 70.0 => Some(1),
                _ => None,
            };
            assert_eq!(track.outage[i], inside, "{t}");
        }
        // 950 m east of the origin, the parallel has bent 0.0706 m (E² tan φ / 2(N + h)) north of the tangent plane.
        assert!((track.east_m[95] - 950.0).abs() < 0.01);
        assert!(
            (track.north_m[95] - 0.0706).abs() < 1e-4,
            "{}",
            track.north_m[95]
        );
        let thinned = track.thinned(20);
        assert!(thinned.time_s.len() <= 20);
        assert_eq!(thinned.time_s[0], 5.0);
        assert_eq!(*thinned.time_s.last().unwrap(), 100.0);
        for t in [20.0, 21.0, 30.0, 60.0, 61.0, 70.0] {
            assert!(thinned.time_s.contains(&t), "{t}");
        }
        assert!(
            reference_track(&reference, 200.0, 300.0, &[])
                .time_s
                .is_empty()
        );
    }

    /// An error sample at `t_s` (error north, east, down [m]) in `windows`.
    fn sample(t_s: f64, ned_m: [f64; 3], windows: &[OutageWindow]) -> ErrorSample {
        ErrorSample {
            time_s: t_s,
            outage: windows.iter().position(|w| w.contains(t_s)),
            ned_m,
            att_rad: None,
            sd_ned_m: None,
            nees: None,
            att_nees: None,
        }
    }

    #[test]
    fn the_solution_in_the_outages_is_the_reference_plus_the_error() {
        let (reference, expected) = parallel();
        let w = windows();
        let track = reference_track(&reference, 5.0, 100.0, &w);
        // Samples every 0.5 s (between reference epochs): 3 m north, 4 m west in the outages.
        let samples: Vec<ErrorSample> = (10..200)
            .map(|k| {
                let t = 0.5 * k as f64;
                let ned = if w.iter().any(|w| w.contains(t)) {
                    [3.0, -4.0, 1.0]
                } else {
                    [0.2, 0.0, 0.0]
                };
                sample(t, ned, &w)
            })
            .collect();
        let sol = track.solution_in_outages(&samples, 1000);
        assert_eq!(sol.time_s.len(), 40, "20 samples per outage");
        for i in 0..sol.time_s.len() {
            let t = sol.time_s[i];
            assert!(w.iter().any(|w| w.contains(t)));
            // The reference between epochs: linear in east; north varies by < 1e-4 m.
            let (n0, e0) = expected[t.floor() as usize];
            let (n1, e1) = expected[t.ceil() as usize];
            let (n, e) = (0.5 * (n0 + n1), 0.5 * (e0 + e1));
            assert!((sol.north_m[i] - (n + 3.0)).abs() < 1e-4, "{t}");
            assert!((sol.east_m[i] - (e - 4.0)).abs() < 1e-6, "{t}");
        }
        assert_eq!(sol.outage.iter().filter(|o| **o == Some(1)).count(), 20);
        let few = track.solution_in_outages(&samples, 10);
        assert!(few.time_s.len() <= 10);
        for t in [20.5, 30.0, 60.5, 70.0] {
            assert!(few.time_s.contains(&t), "{t}");
        }
    }

    #[test]
    fn the_error_series_keeps_each_outages_peak_and_ends_within_the_budget() {
        let w = vec![
            OutageWindow::new(200.0, 260.0).unwrap(),
            OutageWindow::new(500.0, 560.0).unwrap(),
        ];
        // 10 Hz for 1000 s; horizontal error h = 0.3 m aided, 100 sin(π s / 60) m at s
        // seconds into an outage (peak 100 m at 30 s), split 0.6 h north and 0.8 h east.
        let samples: Vec<ErrorSample> = (0..=10_000)
            .map(|k| {
                let t = k as f64 / 10.0;
                let h = match w.iter().find(|w| w.contains(t)) {
                    Some(w) => 100.0 * (std::f64::consts::PI * (t - w.start_s) / 60.0).sin(),
                    None => 0.3,
                };
                sample(t, [0.6 * h, 0.8 * h, 5.0], &w)
            })
            .collect();
        let s = error_series(&samples, 300);
        assert!(s.time_s.len() <= 300, "{}", s.time_s.len());
        assert!(s.time_s.windows(2).all(|p| p[0] < p[1]));
        for (k, w) in w.iter().enumerate() {
            let inside: Vec<usize> = (0..s.time_s.len())
                .filter(|&i| s.outage[i] == Some(k))
                .collect();
            let peak = inside
                .iter()
                .map(|&i| s.horizontal_m[i])
                .fold(0.0, f64::max);
            assert!((peak - 100.0).abs() < 1e-9, "outage {k}: peak {peak} m");
            let first = inside[0];
            assert!((s.time_s[first] - (w.start_s + 0.1)).abs() < 1e-9);
            assert!((s.time_s[first - 1] - w.start_s).abs() < 1e-9);
            assert_eq!(s.time_s[*inside.last().unwrap()], w.end_s);
            assert!((s.horizontal_m[first - 1] - 0.3).abs() < 1e-12);
        }
        assert_eq!((s.time_s[0], *s.time_s.last().unwrap()), (0.0, 1000.0));
        // Untouched values: every kept point is √(δN² + δE²) of its sample.
        for (t, h) in s.time_s.iter().zip(&s.horizontal_m) {
            let k = (t * 10.0).round() as usize;
            assert_eq!(*h, samples[k].horizontal_m());
        }
    }

    #[test]
    fn series_round_trip_through_json() {
        let s = ErrorSeries {
            time_s: vec![1.0, 2.5],
            horizontal_m: vec![0.25, 7.0],
            outage: vec![None, Some(3)],
        };
        let back: ErrorSeries = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        let (reference, _) = parallel();
        let t = reference_track(&reference, 0.0, 30.0, &windows());
        let back: PlanarTrack = serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
        // serde_json parses floats to within an ulp, not always exactly.
        assert_eq!((&back.time_s, &back.outage), (&t.time_s, &t.outage));
        for (a, b) in [(&back.north_m, &t.north_m), (&back.east_m, &t.east_m)] {
            assert_eq!(a.len(), b.len());
            assert!(
                a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs())
            );
        }
    }
}
