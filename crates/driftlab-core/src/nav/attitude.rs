//! Attitude representations of the body (FRD) frame w.r.t. the navigation (NED) frame.
//!
//! Convention (KF-GINS): the attitude is the rotation C_b^n that maps body-frame coordinates
//! to NED coordinates, v^n = C_b^n v^b, held as the unit quaternion q_b^n. Euler angles are
//! the ZYX (yaw-pitch-roll) sequence: C_b^n = R_z(yaw) R_y(pitch) R_x(roll), roll positive
//! right wing down, pitch positive nose up, yaw (heading) positive clockwise from north seen
//! from above. This is exactly nalgebra's `from_euler_angles(roll, pitch, yaw)`.
//!
//! All angles in rad. Rotation vectors φ (axis × angle) are converted exactly (no small-angle
//! approximation); q(φ) is the rotation by |φ| about φ/|φ|.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Skew-symmetric (cross-product) matrix [v×], with [v×] w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// q_b^n from roll, pitch, yaw [rad] (ZYX): R_z(yaw) R_y(pitch) R_x(roll).
pub fn quat_from_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// C_b^n from roll, pitch, yaw [rad] (ZYX): R_z(yaw) R_y(pitch) R_x(roll).
pub fn dcm_from_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// Roll, pitch, yaw [rad] of the rotation C_b^n (ZYX): roll = atan2(C₃₂, C₃₃),
/// pitch = atan2(−C₃₁, √(C₃₂² + C₃₃²)) ∈ [−π/2, π/2], yaw = atan2(C₂₁, C₁₁) ∈ (−π, π].
///
/// At gimbal lock (|cos pitch| < 10⁻¹², i.e. pitch within ~1e-12 rad of ±90°) roll and yaw
/// are not separable; roll is then set to 0 and yaw absorbs the whole rotation about the
/// vertical, as KF-GINS does (without its warning).
pub fn euler_from_dcm(c: &Matrix3<f64>) -> [f64; 3] {
    let horizontal = c[(2, 1)].hypot(c[(2, 2)]);
    let pitch = (-c[(2, 0)]).atan2(horizontal);
    if horizontal < 1e-12 {
        // C = R_z(yaw) R_y(±π/2): C₁₂ = −sin(yaw) (pitch +π/2, roll 0), C₂₂ = cos(yaw).
        let yaw = (-c[(0, 1)]).atan2(c[(1, 1)]);
        return [0.0, pitch, yaw];
    }
    let roll = c[(2, 1)].atan2(c[(2, 2)]);
    let yaw = c[(1, 0)].atan2(c[(0, 0)]);
    [roll, pitch, yaw]
}

/// Roll, pitch, yaw [rad] of q_b^n, see [`euler_from_dcm`] for ranges and gimbal lock.
pub fn euler_from_quat(q: &UnitQuaternion<f64>) -> [f64; 3] {
    euler_from_dcm(q.to_rotation_matrix().matrix())
}

/// Wraps an angle [rad] to (−π, π].
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let w = (angle_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    if w == 0.0 {
        std::f64::consts::PI
    } else {
        w - std::f64::consts::PI
    }
}

/// Wraps an angle [rad] to [0, 2π) (KF-GINS' output range for yaw).
pub fn wrap_two_pi(angle_rad: f64) -> f64 {
    let w = angle_rad.rem_euclid(std::f64::consts::TAU);
    // rem_euclid can round up to exactly 2π for tiny negative inputs.
    if w >= std::f64::consts::TAU { 0.0 } else { w }
}

/// The unit quaternion of rotation vector `phi` [rad]: [cos(|φ|/2), sin(|φ|/2) φ/|φ|].
///
/// Below |φ| = 0.01 rad (every IMU increment at practical rates) cos(|φ|/2) and
/// sin(|φ|/2)/|φ| are evaluated by their Taylor series to |φ|⁶ (truncation < 10⁻²³), which is
/// both faster than `sin_cos` and free of cancellation for tiny rotations.
#[inline]
pub fn quat_from_rotvec(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    let angle2 = phi.norm_squared();
    let (w, k) = if angle2 < 1e-4 {
        // cos(θ/2) = 1 − θ²/8 + θ⁴/384 − θ⁶/46080,
        // sin(θ/2)/θ = ½ − θ²/48 + θ⁴/3840 − θ⁶/645120.
        let x = angle2;
        (
            1.0 - x * (1.0 / 8.0 - x * (1.0 / 384.0 - x / 46_080.0)),
            0.5 - x * (1.0 / 48.0 - x * (1.0 / 3_840.0 - x / 645_120.0)),
        )
    } else {
        let angle = angle2.sqrt();
        let (s, c) = (0.5 * angle).sin_cos();
        (c, s / angle)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(w, k * phi.x, k * phi.y, k * phi.z))
}

/// The rotation vector [rad] of a unit quaternion, with angle in [0, π]: the inverse of
/// [`quat_from_rotvec`] (q and −q give the same vector).
pub fn rotvec_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = if q.w < 0.0 {
        -q.into_inner()
    } else {
        q.into_inner()
    };
    let v = q.imag();
    let s = v.norm();
    if s < 1e-8 {
        // angle / sin(angle/2) = 2 asin(s)/s = 2(1 + s²/6 + …) with s = sin(angle/2).
        return v * (2.0 * (1.0 + s * s / 6.0));
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn rx(a: f64) -> Matrix3<f64> {
        let (s, c) = a.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
    fn ry(a: f64) -> Matrix3<f64> {
        let (s, c) = a.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }
    fn rz(a: f64) -> Matrix3<f64> {
        let (s, c) = a.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    fn angles() -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        for roll in [-3.0, -1.2, -0.1, 0.0, 0.4, 2.9] {
            for pitch in [-1.5, -0.7, 0.0, 0.05, 1.2, 1.5] {
                for yaw in [-3.1, -2.0, 0.0, 0.3, 1.7, 3.1] {
                    out.push([roll, pitch, yaw]);
                }
            }
        }
        out
    }

    #[test]
    fn convention_is_zyx_body_to_ned() {
        for [r, p, y] in angles() {
            let expected = rz(y) * ry(p) * rx(r);
            let dcm = dcm_from_euler(r, p, y);
            let quat = quat_from_euler(r, p, y);
            assert!((dcm.matrix() - expected).abs().max() < 1e-15);
            assert!((quat.to_rotation_matrix().matrix() - expected).abs().max() < 1e-15);
        }
        // Yaw 90°: the body x axis (forward) points east.
        let c = dcm_from_euler(0.0, 0.0, FRAC_PI_2);
        assert!((c * Vector3::x() - Vector3::y()).norm() < 1e-15);
        // Pitch +θ (nose up): forward gets a negative down component.
        let c = dcm_from_euler(0.0, 0.3, 0.0);
        assert!((c * Vector3::x() - Vector3::new(0.3f64.cos(), 0.0, -0.3f64.sin())).norm() < 1e-15);
        // Roll +φ (right wing down): the right axis gets a positive down component.
        let c = dcm_from_euler(0.2, 0.0, 0.0);
        assert!((c * Vector3::y() - Vector3::new(0.0, 0.2f64.cos(), 0.2f64.sin())).norm() < 1e-15);
    }

    #[test]
    fn euler_round_trips() {
        for [r, p, y] in angles() {
            let [r2, p2, y2] = euler_from_dcm(dcm_from_euler(r, p, y).matrix());
            assert!((r2 - r).abs() < 1e-12 && (p2 - p).abs() < 1e-12 && (y2 - y).abs() < 1e-12);
            let [r3, p3, y3] = euler_from_quat(&quat_from_euler(r, p, y));
            assert!((r3 - r).abs() < 1e-12 && (p3 - p).abs() < 1e-12 && (y3 - y).abs() < 1e-12);
            // nalgebra's own extraction agrees.
            let (r4, p4, y4) = quat_from_euler(r, p, y).euler_angles();
            assert!((r4 - r).abs() < 1e-12 && (p4 - p).abs() < 1e-12 && (y4 - y).abs() < 1e-12);
            // DCM ↔ quaternion.
            let q = UnitQuaternion::from_rotation_matrix(&dcm_from_euler(r, p, y));
            assert!(q.angle_to(&quat_from_euler(r, p, y)) < 1e-14);
        }
    }

    #[test]
    fn gimbal_lock_puts_everything_in_yaw() {
        for sign in [-1.0, 1.0] {
            let c = dcm_from_euler(0.0, sign * FRAC_PI_2, 0.7);
            let [r, p, y] = euler_from_dcm(c.matrix());
            assert_eq!(r, 0.0);
            assert!((p - sign * FRAC_PI_2).abs() < 1e-12);
            let rebuilt = dcm_from_euler(r, p, y);
            assert!((rebuilt.matrix() - c.matrix()).abs().max() < 1e-12, "{y}");
        }
    }

    #[test]
    fn wrapping() {
        assert_eq!(wrap_pi(PI), PI);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-15);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_pi(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-15);
        assert!((wrap_two_pi(-0.5) - (2.0 * PI - 0.5)).abs() < 1e-15);
        assert_eq!(wrap_two_pi(-1e-300), 0.0);
        assert!((wrap_two_pi(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-15);
    }

    #[test]
    fn rotation_vector_round_trips_and_matches_nalgebra() {
        let vectors = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-12, -3e-12, 2e-12),
            Vector3::new(1e-6, 2e-6, -5e-7),
            Vector3::new(3e-5, -9e-5, 1e-5),
            Vector3::new(1e-3, 2e-3, -5e-4),
            Vector3::new(7e-3, -7e-3, 1e-4),
            Vector3::new(7.1e-3, -7.1e-3, 1e-4),
            Vector3::new(0.3, -0.2, 1.1),
            Vector3::new(2.0, 1.0, -1.5),
        ];
        for v in vectors {
            let q = quat_from_rotvec(&v);
            assert!((q.norm() - 1.0).abs() < 1e-15);
            let reference = UnitQuaternion::from_scaled_axis(v);
            assert!(
                (q.into_inner() - reference.into_inner()).norm() < 1e-16,
                "{v}: {q} vs {reference}"
            );
            let back = rotvec_from_quat(&q);
            assert!(
                (back - v).norm() <= 1e-15 * (1.0 + v.norm()),
                "{v} → {back}"
            );
            assert!(
                (back - rotvec_from_quat(&UnitQuaternion::new_unchecked(-q.into_inner()))).norm()
                    < 1e-15
            );
        }
        // A rotation about z by 90° maps x to y.
        let q = quat_from_rotvec(&Vector3::new(0.0, 0.0, FRAC_PI_2));
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.1, 0.9);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }
}
