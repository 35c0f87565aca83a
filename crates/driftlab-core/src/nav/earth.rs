//! WGS-84 Earth model for strapdown navigation in the local north-east-down (NED) frame.
//!
//! Everything the mechanization and the filter need from the Earth: the ellipsoid constants,
//! the meridian and prime-vertical radii of curvature, normal gravity with height (the
//! closed-form series KF-GINS uses), the Earth rate and transport rate in NED, and the
//! conversions between geodetic coordinates, ECEF and local NED offsets in metres.
//!
//! Units: angles in rad, lengths in m, rates in rad/s, gravity in m/s². Latitude is geodetic,
//! height is ellipsoidal.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// WGS-84 semi-major axis a [m].
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening f [-].
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared e² = f(2 − f) [-] (0.00669437999014132).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// WGS-84 semi-minor axis b = a(1 − f) [m].
pub const WGS84_B_M: f64 = WGS84_A_M * (1.0 - WGS84_F);
/// WGS-84 Earth rotation rate ω_ie [rad/s].
pub const WGS84_OMEGA_IE_RAD_S: f64 = 7.292_115_146_7e-5;
/// Standard gravity g₀ [m/s²] (CGPM 1901): the `g` of specific-force units (1 mg = 1e-3 g₀)
/// and the default gravity of a level accelerometer at rest.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// A geodetic position: latitude and longitude [rad], ellipsoidal height [m].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    /// Geodetic latitude φ [rad], positive north.
    pub lat_rad: f64,
    /// Longitude λ [rad], positive east.
    pub lon_rad: f64,
    /// Height above the WGS-84 ellipsoid h [m].
    pub height_m: f64,
}

impl Geodetic {
    /// A position from latitude and longitude [rad] and height [m].
    pub fn new(lat_rad: f64, lon_rad: f64, height_m: f64) -> Self {
        Self {
            lat_rad,
            lon_rad,
            height_m,
        }
    }

    /// A position from latitude and longitude in degrees and height [m].
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Self::new(lat_deg.to_radians(), lon_deg.to_radians(), height_m)
    }
}

/// Meridian (north-south) radius of curvature R_M = a(1 − e²)/(1 − e² sin²φ)^{3/2} [m] at
/// geodetic latitude `lat_rad`.
pub fn meridian_radius(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    let w2 = 1.0 - WGS84_E2 * s * s;
    WGS84_A_M * (1.0 - WGS84_E2) / (w2 * w2.sqrt())
}

/// Prime-vertical (east-west) radius of curvature R_N = a/√(1 − e² sin²φ) [m] at geodetic
/// latitude `lat_rad`.
pub fn prime_vertical_radius(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M / (1.0 - WGS84_E2 * s * s).sqrt()
}

/// Both radii of curvature (R_M, R_N) [m] from sin φ, sharing the square root.
#[inline]
pub(crate) fn radii_from_sin(sin_lat: f64) -> (f64, f64) {
    let w2 = 1.0 - WGS84_E2 * sin_lat * sin_lat;
    let w = w2.sqrt();
    let rn = WGS84_A_M / w;
    let rm = rn * (1.0 - WGS84_E2) / w2;
    (rm, rn)
}

/// Both radii of curvature (R_M, R_N) [m] at geodetic latitude `lat_rad`.
pub fn radii(lat_rad: f64) -> (f64, f64) {
    radii_from_sin(lat_rad.sin())
}

/// Normal gravity from sin²φ and h, see [`normal_gravity`].
#[inline]
pub(crate) fn normal_gravity_from_sin2(sin2: f64, height_m: f64) -> f64 {
    let s2 = sin2;
    let gamma0 = 9.780_326_771_5
        * (1.0
            + s2 * (0.005_279_041_4
                + s2 * (0.000_023_271_8 + s2 * (0.000_000_126_2 + s2 * 0.000_000_000_7))));
    gamma0 - (3.0877e-6 - 4.3e-9 * s2) * height_m + 0.72e-12 * height_m * height_m
}

/// Magnitude of normal gravity γ(φ, h) [m/s²] (gravitation plus centrifugal, along the
/// ellipsoid normal, pointing down), as KF-GINS (`Earth::gravity`, after Torge & Müller,
/// *Geodesy*, eqs. 4.78a/4.79):
///
/// ```text
/// γ₀ = 9.7803267715 (1 + 0.0052790414 s² + 0.0000232718 s⁴ + 0.0000001262 s⁶
///                      + 0.0000000007 s⁸),   s = sin φ,
/// γ  = γ₀ − (3.0877·10⁻⁶ − 4.3·10⁻⁹ s²) h + 0.72·10⁻¹² h²,   h [m],
/// ```
///
/// the series expansion of Somigliana's closed form for the GRS80 normal field (equal to it
/// within 2·10⁻¹⁰ m/s²) with the usual second-order height correction.
pub fn normal_gravity(lat_rad: f64, height_m: f64) -> f64 {
    let s = lat_rad.sin();
    normal_gravity_from_sin2(s * s, height_m)
}

/// Gravity vector in NED g^n = [0, 0, γ(φ, h)] [m/s²] (the small north component of the
/// normal field off the ellipsoid is neglected, as in KF-GINS).
pub fn gravity_ned(pos: &Geodetic) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, normal_gravity(pos.lat_rad, pos.height_m))
}

/// Earth rotation rate in NED ω_ie^n = ω_ie [cos φ, 0, −sin φ] [rad/s].
pub fn earth_rate_ned(lat_rad: f64) -> Vector3<f64> {
    let (s, c) = lat_rad.sin_cos();
    Vector3::new(WGS84_OMEGA_IE_RAD_S * c, 0.0, -WGS84_OMEGA_IE_RAD_S * s)
}

/// Transport rate in NED (rotation of the NED frame w.r.t. ECEF as the vehicle moves)
/// ω_en^n = [v_E/(R_N + h), −v_N/(R_M + h), −v_E tan φ/(R_N + h)] [rad/s], for ground velocity
/// `vel_ned_m_s` = (v_N, v_E, v_D) [m/s] at `pos`.
pub fn transport_rate_ned(pos: &Geodetic, vel_ned_m_s: &Vector3<f64>) -> Vector3<f64> {
    let (rm, rn) = radii(pos.lat_rad);
    let h = pos.height_m;
    let (vn, ve) = (vel_ned_m_s.x, vel_ned_m_s.y);
    Vector3::new(
        ve / (rn + h),
        -vn / (rm + h),
        -ve * pos.lat_rad.tan() / (rn + h),
    )
}

/// The diagonal of D_R = diag(R_M + h, (R_N + h) cos φ, −1): the metres of a small NED offset
/// per unit change of (latitude [rad], longitude [rad], height [m]) at `pos`, so that
/// δr_NED ≈ D_R (δφ, δλ, δh). This is the curvilinear-to-metres map of KF-GINS' GNSS update
/// and of outage evaluation; for exact offsets between distant points use [`ned_offset`].
pub fn metres_per_geodetic(pos: &Geodetic) -> Vector3<f64> {
    let (rm, rn) = radii(pos.lat_rad);
    Vector3::new(
        rm + pos.height_m,
        (rn + pos.height_m) * pos.lat_rad.cos(),
        -1.0,
    )
}

/// Position in ECEF [m] of a geodetic point:
/// x = (R_N + h) cos φ cos λ, y = (R_N + h) cos φ sin λ, z = (R_N (1 − e²) + h) sin φ.
pub fn geodetic_to_ecef(pos: &Geodetic) -> Vector3<f64> {
    let (sl, cl) = pos.lat_rad.sin_cos();
    let (so, co) = pos.lon_rad.sin_cos();
    let rn = WGS84_A_M / (1.0 - WGS84_E2 * sl * sl).sqrt();
    let h = pos.height_m;
    Vector3::new(
        (rn + h) * cl * co,
        (rn + h) * cl * so,
        (rn * (1.0 - WGS84_E2) + h) * sl,
    )
}

/// Geodetic coordinates of an ECEF point [m].
///
/// Fixed-point iteration on latitude, φ ← atan2(z + e² R_N sin φ, p) with p = √(x² + y²),
/// started from the geocentric-corrected guess atan2(z, p(1 − e²)); for points within a few
/// hundred km of the ellipsoid the error shrinks by a factor ~e² per step, so the loop stops
/// after a handful of steps (at most 20) once φ changes by less than 10⁻¹⁵ rad. Height is
/// h = p cos φ + (z + e² R_N sin φ) sin φ − R_N, which stays accurate at the poles. On the
/// polar axis (p = 0) longitude is returned as 0. The centre of the Earth is not supported.
pub fn ecef_to_geodetic(ecef: &Vector3<f64>) -> Geodetic {
    let (x, y, z) = (ecef.x, ecef.y, ecef.z);
    let p = x.hypot(y);
    let lon = if p == 0.0 { 0.0 } else { y.atan2(x) };
    let mut lat = z.atan2(p * (1.0 - WGS84_E2));
    let mut rn = prime_vertical_radius(lat);
    for _ in 0..20 {
        let s = lat.sin();
        rn = WGS84_A_M / (1.0 - WGS84_E2 * s * s).sqrt();
        let next = (z + WGS84_E2 * rn * s).atan2(p);
        let done = (next - lat).abs() < 1e-15;
        lat = next;
        if done {
            rn = prime_vertical_radius(lat);
            break;
        }
    }
    let (s, c) = lat.sin_cos();
    let height = p * c + (z + WGS84_E2 * rn * s) * s - rn;
    Geodetic::new(lat, lon, height)
}

/// Direction cosine matrix C_e^n from ECEF to the NED frame at geodetic (`lat_rad`,
/// `lon_rad`): rows are the north, east and down unit vectors in ECEF.
pub fn dcm_ecef_to_ned(lat_rad: f64, lon_rad: f64) -> Matrix3<f64> {
    let (sl, cl) = lat_rad.sin_cos();
    let (so, co) = lon_rad.sin_cos();
    Matrix3::new(
        -sl * co,
        -sl * so,
        cl, // north
        -so,
        co,
        0.0, // east
        -cl * co,
        -cl * so,
        -sl, // down
    )
}

/// Exact offset δr = (north, east, down) [m] of `point` from `reference`, in the NED frame at
/// `reference`: δr = C_e^n(reference) (r^e(point) − r^e(reference)). Straight-line (chord)
/// coordinates, as `geodetic2ned` of MATLAB's Mapping Toolbox and of `map_3d`.
pub fn ned_offset(reference: &Geodetic, point: &Geodetic) -> Vector3<f64> {
    let d = geodetic_to_ecef(point) - geodetic_to_ecef(reference);
    dcm_ecef_to_ned(reference.lat_rad, reference.lon_rad) * d
}

/// The inverse of [`ned_offset`]: the geodetic point at offset `offset_ned_m` (north, east,
/// down) [m], expressed in the NED frame at `reference`, from `reference`.
pub fn offset_to_geodetic(reference: &Geodetic, offset_ned_m: &Vector3<f64>) -> Geodetic {
    let c_ne = dcm_ecef_to_ned(reference.lat_rad, reference.lon_rad).transpose();
    ecef_to_geodetic(&(geodetic_to_ecef(reference) + c_ne * offset_ned_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(actual: f64, expected: f64, tol: f64, what: &str) {
        assert!(
            (actual - expected).abs() <= tol,
            "{what}: {actual} vs {expected} (|diff| {:e} > {tol:e})",
            (actual - expected).abs()
        );
    }

    #[test]
    fn constants() {
        assert_close(WGS84_E2, 0.006_694_379_990_141_316, 1e-18, "e²");
        assert_close(WGS84_B_M, 6_356_752.314_245_179, 1e-8, "b");
    }

    #[test]
    fn radii_hand_values() {
        // Equator: R_N = a, R_M = a(1 − e²).
        assert_close(prime_vertical_radius(0.0), WGS84_A_M, 1e-9, "R_N(0)");
        assert_close(
            meridian_radius(0.0),
            6_335_439.327_292_82,
            1e-6,
            "R_M(0) = a(1 − e²)",
        );
        // 45°: w² = 1 − e²/2; R_N = a/w, R_M = a(1 − e²)/w³ (hand-evaluated).
        let lat = 45f64.to_radians();
        assert_close(
            prime_vertical_radius(lat),
            6_388_838.290_121_15,
            1e-6,
            "R_N(45°)",
        );
        assert_close(meridian_radius(lat), 6_367_381.815_619_55, 1e-6, "R_M(45°)");
        // Pole: R_M = R_N = a²/b = a/√(1 − e²).
        let pole = std::f64::consts::FRAC_PI_2;
        let polar = WGS84_A_M * WGS84_A_M / WGS84_B_M;
        assert_close(polar, 6_399_593.625_758_49, 1e-6, "a²/b");
        assert_close(prime_vertical_radius(pole), polar, 1e-6, "R_N(90°)");
        assert_close(meridian_radius(pole), polar, 1e-6, "R_M(90°)");
        let (rm, rn) = radii(lat);
        assert_close(rm, meridian_radius(lat), 1e-8, "radii().0");
        assert_close(rn, prime_vertical_radius(lat), 1e-8, "radii().1");
    }

    #[test]
    fn normal_gravity_hand_values() {
        // Equator: γ_e of GRS80 exactly; with h = 1000 m: γ_e − 3.0877e-3 + 0.72e-6.
        assert_close(normal_gravity(0.0, 0.0), 9.780_326_771_5, 1e-13, "γ(0°, 0)");
        assert_close(
            normal_gravity(0.0, 1000.0),
            9.777_239_791_5,
            1e-13,
            "γ(0°, 1 km)",
        );
        // 45°: s² = ½ in the series; h = 1000 m subtracts (3.0877e-6 − 2.15e-9)·1000 − 0.72e-6.
        let lat = 45f64.to_radians();
        assert_close(
            normal_gravity(lat, 0.0),
            9.806_199_202_630_82,
            1e-12,
            "γ(45°, 0)",
        );
        assert_close(
            normal_gravity(lat, 1000.0),
            9.803_114_372_630_82,
            1e-12,
            "γ(45°, 1 km)",
        );
        // Pole: s = 1, γ_e(1 + 0.0053024401) and 9.8291036884 at 1 km.
        let pole = std::f64::consts::FRAC_PI_2;
        assert_close(
            normal_gravity(pole, 0.0),
            9.832_186_368_364_30,
            1e-12,
            "γ(90°, 0)",
        );
        assert_close(
            normal_gravity(pole, 1000.0),
            9.829_103_688_364_30,
            1e-12,
            "γ(90°, 1 km)",
        );
    }

    #[test]
    fn normal_gravity_matches_somigliana_closed_form() {
        // Somigliana for GRS80: γ = γ_e (1 + k s²)/√(1 − e² s²), k = (b γ_p − a γ_e)/(a γ_e);
        // the series truncation leaves < 2e-10 m/s².
        let (ge, gp) = (9.780_326_771_5, 9.832_186_368_5);
        let f = 1.0 / 298.257_222_101;
        let (a, b) = (6_378_137.0, 6_378_137.0 * (1.0 - f));
        let e2 = f * (2.0 - f);
        let k = (b * gp - a * ge) / (a * ge);
        for deg in (0..=90).step_by(5) {
            let s2 = f64::from(deg).to_radians().sin().powi(2);
            let closed = ge * (1.0 + k * s2) / (1.0 - e2 * s2).sqrt();
            let lat = f64::from(deg).to_radians();
            assert_close(
                normal_gravity(lat, 0.0),
                closed,
                2e-10,
                "series vs closed form",
            );
        }
    }

    #[test]
    fn rates_in_ned() {
        let lat = 30f64.to_radians();
        let w = earth_rate_ned(lat);
        assert_close(
            w.x,
            WGS84_OMEGA_IE_RAD_S * 3f64.sqrt() / 2.0,
            1e-20,
            "ω_ie N",
        );
        assert_eq!(w.y, 0.0);
        assert_close(w.z, -WGS84_OMEGA_IE_RAD_S / 2.0, 1e-20, "ω_ie D");
        let pos = Geodetic::new(lat, 0.3, 100.0);
        let v = Vector3::new(10.0, 20.0, -1.0);
        let (rm, rn) = radii(lat);
        let t = transport_rate_ned(&pos, &v);
        assert_close(t.x, 20.0 / (rn + 100.0), 1e-20, "ω_en N");
        assert_close(t.y, -10.0 / (rm + 100.0), 1e-20, "ω_en E");
        assert_close(t.z, -20.0 * lat.tan() / (rn + 100.0), 1e-20, "ω_en D");
        assert_eq!(gravity_ned(&pos).z, normal_gravity(lat, 100.0));
    }

    fn sample_points() -> Vec<Geodetic> {
        let mut points = Vec::new();
        for lat in [
            -89.999, -60.0, -30.0, 0.0, 1e-9, 30.5, 45.0, 60.0, 89.9, 89.999_999,
        ] {
            for lon in [-179.9, -90.0, 0.0, 45.0, 114.3, 180.0] {
                for h in [-100.0, 0.0, 35.5, 8_848.0, 400_000.0] {
                    points.push(Geodetic::from_degrees(lat, lon, h));
                }
            }
        }
        points
    }

    #[test]
    fn geodetic_ecef_round_trip() {
        for p in sample_points() {
            let back = ecef_to_geodetic(&geodetic_to_ecef(&p));
            assert_close(back.lat_rad, p.lat_rad, 1e-14, "lat round trip");
            // Longitude is ill-defined on the axis; compare through the horizontal position.
            let dlon = (back.lon_rad - p.lon_rad + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(
                (dlon * p.lat_rad.cos()).abs() < 1e-14,
                "lon round trip {p:?} → {back:?}"
            );
            assert_close(back.height_m, p.height_m, 2e-8, "h round trip");
        }
        // The poles themselves.
        for sign in [-1.0, 1.0] {
            let pole = Geodetic::new(sign * std::f64::consts::FRAC_PI_2, 0.0, 12.0);
            let e = geodetic_to_ecef(&pole);
            let back = ecef_to_geodetic(&Vector3::new(0.0, 0.0, e.z));
            assert_close(back.lat_rad, pole.lat_rad, 1e-15, "pole lat");
            assert_close(back.height_m, 12.0, 1e-8, "pole h");
        }
    }

    #[test]
    fn geodetic_ecef_against_map_3d() {
        use map_3d::Ellipsoid;
        for p in sample_points() {
            let e = geodetic_to_ecef(&p);
            let (x, y, z) =
                map_3d::geodetic2ecef(p.lat_rad, p.lon_rad, p.height_m, Ellipsoid::WGS84);
            assert_close(e.x, x, 1e-8, "x");
            assert_close(e.y, y, 1e-8, "y");
            assert_close(e.z, z, 1e-8, "z");
            let g = ecef_to_geodetic(&e);
            let (lat, lon, h) = map_3d::ecef2geodetic(e.x, e.y, e.z, Ellipsoid::WGS84);
            // map_3d's closed form (one Bowring-type correction) agrees to ~2e-16 rad and
            // 1 nm near the surface, but is itself off by up to 4.4e-11 rad at 400 km height,
            // where our iteration still round-trips to 1e-14 rad (test above).
            let lat_tol = if p.height_m > 10_000.0 { 1e-10 } else { 1e-14 };
            assert_close(g.lat_rad, lat, lat_tol, "lat vs map_3d");
            if p.lat_rad.abs() < 89.99f64.to_radians() {
                assert_close(g.lon_rad, lon, 1e-14, "lon vs map_3d");
            }
            assert_close(g.height_m, h, 1e-8, "h vs map_3d");
        }
    }

    #[test]
    fn ned_offsets_against_map_3d_and_inverse() {
        use map_3d::Ellipsoid;
        let reference = Geodetic::from_degrees(30.528, 114.356, 22.0);
        let offsets = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(10.0, -5.0, 1.0),
            Vector3::new(1500.0, 2500.0, -30.0),
            Vector3::new(-40_000.0, 25_000.0, 200.0),
        ];
        for off in offsets {
            let point = offset_to_geodetic(&reference, &off);
            let (lat, lon, h) = map_3d::ned2geodetic(
                off.x,
                off.y,
                off.z,
                reference.lat_rad,
                reference.lon_rad,
                reference.height_m,
                Ellipsoid::WGS84,
            );
            assert_close(point.lat_rad, lat, 1e-11, "ned→geodetic lat vs map_3d");
            assert_close(point.lon_rad, lon, 1e-11, "ned→geodetic lon vs map_3d");
            assert_close(point.height_m, h, 1e-5, "ned→geodetic h vs map_3d");
            let back = ned_offset(&reference, &point);
            assert!((back - off).norm() < 1e-7, "round trip {off} → {back}");
            let (n, e, d) = map_3d::geodetic2ned(
                point.lat_rad,
                point.lon_rad,
                point.height_m,
                reference.lat_rad,
                reference.lon_rad,
                reference.height_m,
                Ellipsoid::WGS84,
            );
            assert!(
                (back - Vector3::new(n, e, d)).norm() < 1e-7,
                "geodetic2ned: {back} vs ({n}, {e}, {d})"
            );
        }
    }

    #[test]
    fn curvilinear_metres_agree_with_exact_offsets_for_small_steps() {
        let p = Geodetic::from_degrees(45.0, 10.0, 300.0);
        let d = metres_per_geodetic(&p);
        let step = Geodetic::new(p.lat_rad + 1e-6, p.lon_rad + 2e-6, p.height_m - 0.5);
        let exact = ned_offset(&p, &step);
        let linear = Vector3::new(d.x * 1e-6, d.y * 2e-6, d.z * -0.5);
        // Second-order terms: (6.4 m)²/R ~ 1e-5 m.
        assert!((exact - linear).norm() < 1e-4, "{exact} vs {linear}");
    }
}
