//! Each mode's per-cell solution, in f32 (rendering) and f64 (checking):
//! classic correction of one opacity, the paper's quadratic CTF factor
//! and the exact CTF root by safeguarded Newton.

use super::Correction;

/// Classic correction of one opacity, f32: `-expm1(log1p(-α)·L/N)`.
#[inline]
pub fn classic_f32(alpha: f32, exponent: f32) -> f32 {
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= 1.0 {
        return 1.0;
    }
    (-((-alpha).ln_1p() * exponent).exp_m1()).clamp(0.0, 1.0)
}

/// Classic correction of one opacity, f64.
#[inline]
pub fn classic_f64(alpha: f64, exponent: f64) -> f64 {
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= 1.0 {
        return 1.0;
    }
    (-((-alpha).ln_1p() * exponent).exp_m1()).clamp(0.0, 1.0)
}

/// The paper's quadratic CTF factor, f64: the smaller root of
/// `e2·p² - e1·p + A = 0` in its rationalised form.
pub fn ctf_quadratic_p_f64(alphas: &[f64], l: f64) -> f64 {
    let (e1, e2) = sym_sums_f64(alphas);
    if e1 <= 0.0 {
        return 0.0;
    }
    let a = -(l * (-alphas[0]).ln_1p()).exp_m1();
    let d = e1 * e1 - 4.0 * e2 * a;
    if d < 0.0 {
        return e1 / (2.0 * e2);
    }
    2.0 * a / (e1 + d.sqrt())
}

/// The paper's quadratic CTF factor, f32.
pub fn ctf_quadratic_p_f32(alphas: &[f32], l: f32) -> f32 {
    let (e1, e2) = sym_sums_f32(alphas);
    if e1 <= 0.0 {
        return 0.0;
    }
    let a = entry_target_f32(alphas[0], l);
    let d = e1 * e1 - 4.0 * e2 * a;
    if d < 0.0 {
        return e1 / (2.0 * e2);
    }
    2.0 * a / (e1 + d.sqrt())
}

/// `A = 1 - (1 - α_1)^L` in f32 (exact `α_1` when `L = 1`).
#[inline]
fn entry_target_f32(a1: f32, l: f32) -> f32 {
    if l == 1.0 {
        a1
    } else {
        -(l * (-a1).ln_1p()).exp_m1()
    }
}

/// First and second elementary symmetric sums, f64.
fn sym_sums_f64(a: &[f64]) -> (f64, f64) {
    // e2 = Σ_{i<j} a_i a_j, accumulated with the running prefix sum.
    let (mut e1, mut e2) = (0.0, 0.0);
    for &x in a {
        e2 += e1 * x;
        e1 += x;
    }
    (e1, e2)
}

/// First and second elementary symmetric sums, f32.
fn sym_sums_f32(a: &[f32]) -> (f32, f32) {
    let (mut e1, mut e2) = (0.0f32, 0.0f32);
    for &x in a {
        e2 = e1.mul_add(x, e2);
        e1 += x;
    }
    (e1, e2)
}

/// The exact CTF factor, f64: the root of `Π (1 - p·α_j) = (1 - α_1)^L` in
/// `[0, 1/max α]`, by Newton on the log form, safeguarded by bisection.
pub fn ctf_p_f64(alphas: &[f64], l: f64) -> f64 {
    let a1 = alphas[0];
    if a1 <= 0.0 {
        return 0.0;
    }
    let amax = alphas.iter().cloned().fold(0.0, f64::max);
    let upper = 1.0 / amax;
    if a1 >= 1.0 {
        // (1 - α_1)^L = 0: the first sample to become opaque is the max.
        return upper;
    }
    let target = l * (-a1).ln_1p();
    // g(p) = Σ log1p(-p α_j) - target: falls monotonically, concave.
    let g = |p: f64| -> (f64, f64) {
        let (mut v, mut d) = (-target, 0.0);
        for &a in alphas {
            let q = 1.0 - p * a;
            v += (-p * a).ln_1p();
            d -= a / q;
        }
        (v, d)
    };
    let e1: f64 = alphas.iter().sum();
    let (mut lo, mut hi) = (0.0, upper);
    // First-order guess A/e1 lies left of the root (Weierstrass product
    // inequality), so the bracket stays valid.
    let mut p = (-target.exp_m1() / e1).min(upper);
    for _ in 0..100 {
        let (v, d) = g(p);
        if v == 0.0 {
            return p;
        }
        if v > 0.0 {
            lo = p;
        } else {
            hi = p;
        }
        let mut next = p - v / d;
        if !(next > lo && next < hi && next.is_finite()) {
            next = 0.5 * (lo + hi);
        }
        if (next - p).abs() <= 1e-15 * p.abs() || hi - lo <= 1e-15 * hi {
            return next;
        }
        p = next;
    }
    p
}

/// The exact CTF factor, f32: same method; stops at f32 resolution.
pub fn ctf_p_f32(alphas: &[f32], l: f32) -> f32 {
    let a1 = alphas[0];
    if a1 <= 0.0 {
        return 0.0;
    }
    let mut amax = 0.0f32;
    let mut e1 = 0.0f32;
    for &a in alphas {
        amax = amax.max(a);
        e1 += a;
    }
    let upper = 1.0 / amax;
    if a1 >= 1.0 {
        return upper;
    }
    if alphas.len() == 1 && l == 1.0 {
        return 1.0;
    }
    let target = l * (-a1).ln_1p();
    let (mut lo, mut hi) = (0.0f32, upper);
    // The quadratic fit is already close to the root, so Newton needs one
    // or two steps from it; the bracket keeps a bad start harmless.
    let mut p = ctf_quadratic_p_f32(alphas, l);
    if !(p > 0.0 && p < upper) {
        p = (entry_target_f32(a1, l) / e1).min(upper);
    }
    for _ in 0..40 {
        let (mut v, mut d) = (-target, 0.0f32);
        for &a in alphas {
            let pa = p * a;
            v += (-pa).ln_1p();
            d -= a / (1.0 - pa);
        }
        if v == 0.0 {
            return p;
        }
        if v > 0.0 {
            lo = p;
        } else {
            hi = p;
        }
        let mut next = p - v / d;
        if !(next > lo && next < hi && next.is_finite()) {
            next = 0.5 * (lo + hi);
        }
        if (next - p).abs() <= 2e-7 * p || hi - lo <= 2e-7 * hi {
            return next;
        }
        p = next;
    }
    p
}

/// The CTF factor of one cell of unit length (L = 1), exact
/// ([`ctf_p_f32`]) for `ctf`, the quadratic fit otherwise.
#[inline]
pub fn ctf_cell_factor_f32(mode: Correction, cell: &[f32]) -> f32 {
    if mode == Correction::Ctf {
        ctf_p_f32(cell, 1.0)
    } else {
        ctf_quadratic_p_f32(cell, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::test_cells::cells;

    #[test]
    fn ctf_root_f64_restores_unit_sampling_opacity() {
        for n in [2usize, 3, 5, 8, 16] {
            for l in [1.0, 0.7, 1.6] {
                for cell in cells(n, 200) {
                    let p = ctf_p_f64(&cell, l);
                    assert!(p >= 0.0 && p * cell.iter().cloned().fold(0.0, f64::max) <= 1.0 + 1e-12);
                    let prod: f64 = cell.iter().map(|a| 1.0 - p * a).product();
                    let want = (1.0 - cell[0]).powf(l);
                    let err = (prod - want).abs();
                    assert!(err <= 1e-6 * want.max(1e-300) || err < 1e-15, "n={n} l={l} {cell:?}: {prod} vs {want}");
                }
            }
        }
    }

    #[test]
    fn ctf_root_f32_is_close_to_f64() {
        for n in [2usize, 5, 8] {
            for cell in cells(n, 300) {
                let c32: Vec<f32> = cell.iter().map(|&a| a as f32).collect();
                let c64: Vec<f64> = c32.iter().map(|&a| a as f64).collect();
                let p64 = ctf_p_f64(&c64, 1.0);
                let p32 = ctf_p_f32(&c32, 1.0) as f64;
                assert!((p32 - p64).abs() <= 2e-6 * p64.max(1e-30) + 1e-12, "n={n} {cell:?}: {p32} vs {p64}");
            }
        }
    }

    #[test]
    fn ctf_for_l1_lies_in_unit_interval() {
        for cell in cells(5, 500) {
            let p = ctf_p_f64(&cell, 1.0);
            assert!((0.0..=1.0 + 1e-12).contains(&p), "{cell:?}: {p}");
        }
    }

    #[test]
    fn quadratic_is_exact_for_n2() {
        for cell in cells(2, 500) {
            let q = ctf_quadratic_p_f64(&cell, 1.0);
            let p = ctf_p_f64(&cell, 1.0);
            assert!((q - p).abs() <= 1e-9 * p.max(1e-30) + 1e-15, "{cell:?}: {q} vs {p}");
        }
    }

    #[test]
    fn quadratic_f32_rationalised_form_is_accurate_for_small_alpha() {
        let cell = [1e-4f32, 2e-4, 1.5e-4, 1e-4, 3e-4];
        let c64: Vec<f64> = cell.iter().map(|&a| a as f64).collect();
        let q32 = ctf_quadratic_p_f32(&cell, 1.0) as f64;
        let q64 = ctf_quadratic_p_f64(&c64, 1.0);
        assert!((q32 - q64).abs() < 1e-6 * q64, "{q32} vs {q64}");
    }
}
