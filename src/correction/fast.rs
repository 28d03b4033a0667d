//! The f32 kernels the rendering loops call per sample: `ln(1 + x)`,
//! `e^x - 1`, `e^x` and the classic correction from arithmetic and bit
//! operations only, so that loops over them vectorise (libm's functions
//! are a call per element). The GLSL twins are in `glsl/lib/math.glsl`.

/// `ln(1 + x)` in f32 from arithmetic and bit operations only, so loops
/// over it vectorise (libm's `log1pf` is a call per element). Accurate to a
/// few ulp for `x` in `[-1, 1]`; `-inf` at `x = -1`. The GLSL twin is
/// `log1p_f` in `glsl/lib/math.glsl`.
#[inline(always)]
pub fn log1p_fast(x: f32) -> f32 {
    const SQRT2: f32 = std::f32::consts::SQRT_2;
    // fdlibm's split of ln 2: e·LN2_HI is exact for |e| < 2^8.
    const LN2_HI: f32 = f32::from_bits(0x3f31_7180);
    const LN2_LO: f32 = f32::from_bits(0x3717_f7d1);
    let u = 1.0 + x;
    // The rounding of u = 1 + x, put back to first order (u - 1 is exact
    // for u in [0.5, 2], and 1 + x is exact below 0.5).
    let c = (x - (u - 1.0)) / u;
    let bits = u.to_bits() as i32;
    let e0 = ((bits >> 23) & 0xff) - 127;
    let m0 = f32::from_bits(((bits & 0x007f_ffff) | 0x3f80_0000) as u32); // [1, 2)
    let big = m0 > SQRT2;
    let m = if big { 0.5 * m0 } else { m0 };
    let e = if big { e0 + 1 } else { e0 };
    let f = m - 1.0;
    let z = f / (2.0 + f);
    let z2 = z * z;
    // Horner's rule with fused steps, as in `exp_parts`.
    let poly = [1.0 / 11.0, 1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0]
        .iter()
        .fold(1.0f32 / 13.0, |q, &c| z2.mul_add(q, c));
    let fe = e as f32;
    let r = fe * LN2_HI + (2.0 * z * poly + (fe * LN2_LO + c));
    if u > 0.0 {
        if x == 0.0 {
            0.0
        } else {
            r
        }
    } else {
        f32::NEG_INFINITY
    }
}

/// `x = k·ln 2 + r` with `|r| ≤ ln 2 / 2`: `2^k` (the smallest normal
/// below `2^-126`), `e^r - 1` by its series, and `k`; `x` clamped to
/// `[-87, 88]`.
#[inline(always)]
pub(super) fn exp_parts(x: f32) -> (f32, f32, i32) {
    const LN2_HI: f32 = f32::from_bits(0x3f31_7180);
    const LN2_LO: f32 = f32::from_bits(0x3717_f7d1);
    // 1.5·2^23: adding and subtracting it rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    let xc = x.clamp(-87.0, 88.0);
    let kr = xc * std::f32::consts::LOG2_E + ROUND;
    let k = kr - ROUND;
    // The r^9 term of the series is below 2e-10·|r|.
    let r = (-k).mul_add(LN2_LO, (-k).mul_add(LN2_HI, xc));
    // Horner's rule with fused steps: half the operations and half the
    // latency of separate products and sums, and each step rounds once.
    let q = [1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5]
        .iter()
        .fold(1.0f32 / 40320.0, |q, &c| r.mul_add(q, c));
    let p = (r * r).mul_add(q, r);
    // k from the bits of kr (its ulp is 1): `k as i32` would be a
    // saturating conversion, which does not vectorise.
    let ki = kr.to_bits() as i32 - ROUND.to_bits() as i32;
    let two_k = f32::from_bits(((ki + 127).max(1) << 23) as u32);
    (two_k, p, ki)
}

/// `e^x - 1` in f32 from arithmetic and bit operations only (vectorises),
/// accurate to a few ulp; -1 below -87.
#[inline(always)]
pub fn expm1_fast(x: f32) -> f32 {
    let (two_k, p, ki) = exp_parts(x);
    // expm1(x) = 2^k·(expm1(r) + 1) - 1 = 2^k·expm1(r) + (2^k - 1).
    let out = if ki == 0 { p } else { two_k.mul_add(p, two_k - 1.0) };
    if x < -87.0 {
        -1.0
    } else if x == 0.0 {
        x
    } else {
        out
    }
}

/// `e^x` in f32 like [`expm1_fast`] (vectorises), accurate to a few ulp
/// relative, also where it is far below 1 (where `1 + expm1_fast` keeps
/// only an absolute 6e-8); 0 below -87.
#[inline(always)]
pub fn exp_fast(x: f32) -> f32 {
    let (two_k, p, _) = exp_parts(x);
    if x < -87.0 {
        0.0
    } else {
        two_k * (p + 1.0)
    }
}

/// Classic correction with [`log1p_fast`] and [`expm1_fast`], so loops
/// over samples vectorise; agrees with [`classic_f32`] to a few ulp.
#[inline(always)]
pub fn classic_fast(alpha: f32, exponent: f32) -> f32 {
    classic_fast_parts(alpha, exponent).0
}

/// [`classic_fast`]'s opacity `1 - (1 - α)^e` and the transmittance
/// `(1 - α)^e` itself, from one logarithm ([`exp_fast`]: relative
/// precision where the opacity rounds to 1).
#[inline(always)]
pub(super) fn classic_fast_parts(alpha: f32, exponent: f32) -> (f32, f32) {
    classic_fast_from_log(alpha, ln_transmittance(alpha), exponent)
}

/// `ln(1 - α)` of the clamped opacity, as [`classic_fast`] takes it.
#[inline(always)]
pub(super) fn ln_transmittance(alpha: f32) -> f32 {
    log1p_fast(-alpha.clamp(0.0, 1.0))
}

/// [`classic_fast_parts`] from `ln(1 - α)` ([`ln_transmittance`]), so that
/// one logarithm serves several exponents.
#[inline(always)]
pub(super) fn classic_fast_from_log(alpha: f32, ln_t: f32, exponent: f32) -> (f32, f32) {
    let lg = ln_t * exponent;
    let v = (-expm1_fast(lg)).clamp(0.0, 1.0);
    let opacity = if alpha <= 0.0 {
        0.0
    } else if alpha >= 1.0 {
        1.0
    } else {
        v
    };
    (opacity, exp_fast(lg))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::classic_f64;

    #[test]
    fn log1p_fast_matches_libm() {
        let mut x = -1.0f32 + 1e-7;
        while x < 1.0 {
            let (a, b) = (log1p_fast(x), x.ln_1p());
            assert!((a - b).abs() <= 4.0 * f32::EPSILON * b.abs().max(1e-30), "x={x}: {a} vs {b}");
            x = if x.abs() < 1e-6 { x + 1.3e-8 } else { x + x.abs() * 1e-3 + 1e-9 };
        }
        for x in [0.0f32, -0.0, 1e-30, -1e-30, 1e-8, -1e-8, -0.5, 0.5, -0.75] {
            let (a, b) = (log1p_fast(x), x.ln_1p());
            assert!((a - b).abs() <= 4.0 * f32::EPSILON * b.abs().max(1e-38), "x={x}: {a} vs {b}");
        }
        assert_eq!(log1p_fast(-1.0), f32::NEG_INFINITY);
    }

    #[test]
    fn expm1_fast_matches_libm() {
        let mut x = -90.0f32;
        while x < 10.0 {
            let (a, b) = (expm1_fast(x), x.exp_m1());
            assert!((a - b).abs() <= 4.0 * f32::EPSILON * b.abs().max(1e-38), "x={x}: {a} vs {b}");
            x = if x.abs() < 1e-5 { x + 1.7e-8 } else { x + x.abs() * 7e-4 + 1e-9 };
        }
        assert_eq!(expm1_fast(0.0), 0.0);
        assert_eq!(expm1_fast(f32::NEG_INFINITY), -1.0);
    }

    #[test]
    fn exp_fast_matches_libm_far_below_one_too() {
        let mut x = -90.0f32;
        while x < 10.0 {
            let (a, b) = (exp_fast(x), x.exp());
            let tol = if x < -87.0 { b } else { 4.0 * f32::EPSILON * b };
            assert!((a - b).abs() <= tol, "x={x}: {a} vs {b}");
            x += x.abs() * 7e-4 + 1e-7;
        }
        assert_eq!(exp_fast(0.0), 1.0);
        assert_eq!(exp_fast(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn classic_fast_matches_classic() {
        for n in [2.0f32, 3.0, 5.0, 16.0] {
            let mut a = 0.0f32;
            while a <= 1.0 {
                let (x, y) = (classic_fast(a, 1.0 / n), classic_f64(a as f64, 1.0 / n as f64));
                assert!((x as f64 - y).abs() <= 5e-7 * y.max(1e-30) + 1e-12, "a={a} n={n}: {x} vs {y}");
                a += if a < 1e-3 { 1.3e-6 } else { 7.7e-4 };
            }
            assert_eq!(classic_fast(1.0, 1.0 / n), 1.0);
            assert_eq!(classic_fast(0.0, 1.0 / n), 0.0);
        }
    }
}
