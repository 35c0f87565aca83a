//! Normal and chi-square quantiles for confidence intervals (wavelet and Allan variance), from
//! the regularised incomplete gamma function. Accurate to ~1e-13 relative, like R's
//! `qnorm`/`qchisq` which the reference packages use, so published CI bounds reproduce.

use std::f64::consts::PI;

/// Natural log of Γ(a), a > 0 (Lanczos, g = 7, nine terms; ~1e-15 relative).
pub fn ln_gamma(a: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // Reflection: Γ(a)Γ(1−a) = π / sin(πa).
        return (PI / (PI * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut sum = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        sum += c / (a + i as f64);
    }
    let t = a + G + 0.5;
    0.5 * (2.0 * PI).ln() + (a + 0.5) * t.ln() - t + sum.ln()
}

/// Regularised incomplete gamma functions (P(a, x), Q(a, x) = 1 − P), each computed directly
/// on the side where it is small so tails keep their relative precision.
pub fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // Series: P = e^{−x} x^a / Γ(a+1) · Σ x^n / ((a+1)…(a+n)).
        let (mut term, mut sum) = (1.0 / a, 1.0 / a);
        for n in 1..100_000 {
            term *= x / (a + n as f64);
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        let p = sum * log_prefactor.exp();
        (p, 1.0 - p)
    } else {
        // Continued fraction for Q (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-17 {
                break;
            }
        }
        let q = log_prefactor.exp() * h;
        (1.0 - q, q)
    }
}

/// Standard normal CDF Φ(z), accurate in relative terms in the lower tail.
pub fn normal_cdf(z: f64) -> f64 {
    normal_cdf_pair(z).0
}

/// Standard normal CDF Φ(z) and its complement, via erfc(x) = Q(½, x²).
fn normal_cdf_pair(z: f64) -> (f64, f64) {
    let x = z / std::f64::consts::SQRT_2;
    let (_, q) = gamma_pq(0.5, x * x);
    // erfc(|x|) = q; Φ(z) = ½ erfc(−x).
    let tail = 0.5 * q;
    if z >= 0.0 {
        (1.0 - tail, tail)
    } else {
        (tail, 1.0 - tail)
    }
}

/// The p-quantile of the standard normal distribution, 0 < p < 1.
pub fn normal_quantile(p: f64) -> f64 {
    assert!(
        p > 0.0 && p < 1.0,
        "normal_quantile needs 0 < p < 1, got {p}"
    );
    // Acklam's rational start (~1e-9), then Halley steps on the smaller tail.
    let mut z = acklam(p);
    for _ in 0..3 {
        let (lower, upper) = normal_cdf_pair(z);
        let err = if p < 0.5 {
            lower - p
        } else {
            (1.0 - p) - upper
        };
        let pdf = (-0.5 * z * z).exp() / (2.0 * PI).sqrt();
        // err = Φ(z) − p in both branches (computed on the smaller tail).
        let u = err / pdf;
        z -= u / (1.0 + 0.5 * z * u);
    }
    z
}

/// Acklam's approximation of the normal quantile (relative error < 1.2e-9).
fn acklam(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The p-quantile of the chi-square distribution with `dof` > 0 degrees of freedom (which need
/// not be an integer: equivalent degrees of freedom are not), 0 < p < 1.
pub fn chi2_quantile(p: f64, dof: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0, "chi2_quantile needs 0 < p < 1, got {p}");
    assert!(dof > 0.0, "chi2_quantile needs dof > 0, got {dof}");
    let a = 0.5 * dof;
    // Wilson–Hilferty start, kept positive.
    let z = normal_quantile(p);
    let h = 2.0 / (9.0 * dof);
    let mut x = (dof * (1.0 - h + z * h.sqrt()).powi(3)).max(1e-8 * dof.max(1.0));
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    for _ in 0..200 {
        let (pl, pu) = gamma_pq(a, 0.5 * x);
        // Residual on the smaller tail keeps relative precision at both ends.
        let f = if p < 0.5 { pl - p } else { (1.0 - p) - pu };
        if f > 0.0 {
            hi = hi.min(x);
        } else {
            lo = lo.max(x);
        }
        let log_pdf = (a - 1.0) * x.ln() - 0.5 * x - a * 2f64.ln() - ln_gamma(a);
        let pdf = log_pdf.exp();
        let mut next = x - f / pdf;
        if !(next > lo && next < hi && next.is_finite()) {
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * x
            };
        }
        if (next - x).abs() <= 1e-15 * x {
            return next;
        }
        x = next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn gamma_function_at_known_points() {
        // Γ(5) = 24, Γ(½) = √π, Γ(10.5) = 1133278.3889487855 (= 19!!/2^10 · √π).
        assert!(close(ln_gamma(5.0), 24f64.ln(), 1e-14));
        assert!(close(ln_gamma(0.5), PI.sqrt().ln(), 1e-14));
        assert!(close(
            ln_gamma(10.5),
            1_133_278.388_948_785_5f64.ln(),
            1e-14
        ));
    }

    #[test]
    fn normal_quantiles_match_tables() {
        // qnorm(0.975), qnorm(0.95), qnorm(1e-10) in R.
        assert!(close(normal_quantile(0.975), 1.959_963_984_540_054, 1e-14));
        assert!(close(normal_quantile(0.95), 1.644_853_626_951_472_2, 1e-14));
        assert!(close(normal_quantile(1e-10), -6.361_340_902_404_056, 1e-12));
        assert!(normal_quantile(0.5).abs() < 1e-15);
    }

    #[test]
    fn chi2_quantiles_match_tables_and_invert_the_cdf() {
        // qchisq(0.975, 10) = 20.48317735, qchisq(0.025, 10) = 3.246972780,
        // qchisq(0.5, 1) = 0.4549364231195724 (R).
        assert!(close(
            chi2_quantile(0.975, 10.0),
            20.483_177_350_807_4,
            1e-9
        ));
        assert!(close(
            chi2_quantile(0.025, 10.0),
            3.246_972_780_236_841,
            1e-9
        ));
        assert!(close(
            chi2_quantile(0.5, 1.0),
            0.454_936_423_119_572_4,
            1e-12
        ));
        // Exact inversion across small, fractional and huge degrees of freedom.
        for dof in [0.7, 1.0, 2.5, 10.0, 123.4, 5_000.0, 499_999.5] {
            for p in [1e-6, 0.025, 0.5, 0.975, 1.0 - 1e-6] {
                let x = chi2_quantile(p, dof);
                let (pl, pu) = gamma_pq(0.5 * dof, 0.5 * x);
                let got = if p < 0.5 { pl } else { pu };
                let want = if p < 0.5 { p } else { 1.0 - p };
                // For huge dof the prefactor e^{−x} x^a / Γ(a) loses ~1e-10 to cancellation; the
                // quantile itself stays far more precise (ΔP/(pdf·x) ≪ 1e-12).
                let tol = if dof > 1e4 { 1e-9 } else { 1e-11 };
                assert!(close(got, want, tol), "dof {dof} p {p}: {got} vs {want}");
            }
        }
        // dof = 2 has the closed form −2 ln(1 − p).
        assert!(close(chi2_quantile(0.9, 2.0), -2.0 * 0.1f64.ln(), 1e-13));
    }
}
