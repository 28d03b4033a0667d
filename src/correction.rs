//! Opacity correction (SPEC 4): the four modes as pure functions on one
//! cell's classified opacities, in f32 (rendering) and f64 (checking).
//!
//! `alphas[0]` is the entry-face sample; `l` is the cell's length in unit
//! steps (1 for axis-aligned views).

use std::fmt;
use std::str::FromStr;

/// A correction mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Correction {
    /// No correction: over-composites at N > 1.
    None,
    /// `1 - (1 - α)^(L/N)` per sample.
    Classic,
    /// Correct-to-first with the paper's second-order (quadratic) fit.
    CtfQuadratic,
    /// Correct-to-first with the exact root.
    Ctf,
}

impl Correction {
    /// Every mode, in SPEC order.
    pub const ALL: [Correction; 4] = [Correction::None, Correction::Classic, Correction::CtfQuadratic, Correction::Ctf];

    /// The CLI / conformance name.
    pub fn name(self) -> &'static str {
        match self {
            Correction::None => "none",
            Correction::Classic => "classic",
            Correction::CtfQuadratic => "ctf-quadratic",
            Correction::Ctf => "ctf",
        }
    }

    /// True for the modes that scale the whole cell by one factor `p`.
    pub fn is_ctf(self) -> bool {
        matches!(self, Correction::Ctf | Correction::CtfQuadratic)
    }
}

impl fmt::Display for Correction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Correction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Correction::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| format!("unknown correction '{s}': use none, classic, ctf-quadratic or ctf"))
    }
}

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
fn exp_parts(x: f32) -> (f32, f32, i32) {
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
fn classic_fast_parts(alpha: f32, exponent: f32) -> (f32, f32) {
    classic_fast_from_log(alpha, ln_transmittance(alpha), exponent)
}

/// `ln(1 - α)` of the clamped opacity, as [`classic_fast`] takes it.
#[inline(always)]
fn ln_transmittance(alpha: f32) -> f32 {
    log1p_fast(-alpha.clamp(0.0, 1.0))
}

/// [`classic_fast_parts`] from `ln(1 - α)` ([`ln_transmittance`]), so that
/// one logarithm serves several exponents.
#[inline(always)]
fn classic_fast_from_log(alpha: f32, ln_t: f32, exponent: f32) -> (f32, f32) {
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

/// Newton steps the batched exact CTF solver takes from its start.
const BATCH_STEPS: usize = 3;

/// Scratch values [`ctf_p_f32_batch`] needs per cell.
pub const BATCH_SCRATCH: usize = 3;

/// The exact CTF factor (cell length `l` in units) of many cells at once,
/// f32: `alphas` holds the cells' opacities sample-major (`alphas[j·rays +
/// i]` is sample j of cell i), `out[i]` receives cell i's `p`. `p` solves
/// `1 - Π(1 - p·α_j) = A` with `A = 1 - (1 - α_1)^l` (the log form's
/// equation, [`ctf_p_f32`], exponentiated): Newton from the root the cell
/// would have if its opacities all equalled their mean (exact for a
/// homogeneous cell), a fixed number of steps across all cells so the
/// loops vectorise. The product and its slope come from one pass over the
/// samples, without a log or a division per sample; `1 - Π` is
/// accumulated as the over operator accumulates opacity, so that small
/// opacities keep their precision. A cell that has not converged to f32
/// resolution by then (or left its bracket) is solved again by the
/// safeguarded [`ctf_p_f32`]. A cell whose entry sample is transparent
/// gets `p = 0` (SPEC 4). `scratch` needs [`BATCH_SCRATCH`]`·rays` values.
#[inline(always)]
pub fn ctf_p_f32_batch(alphas: &[f32], n: usize, l: f32, out: &mut [f32], scratch: &mut [f32]) {
    ctf_p_f32_batch_steps(alphas, n, l, out, scratch, BATCH_STEPS);
}

/// Cells [`newton_step`] takes together.
const NEWTON_LANES: usize = 16;

/// One Newton step of [`ctf_p_f32_batch_steps`] on the cells `range`
/// (a multiple of `W` long), `W` at a time: `out` holds their `p`, a NaN
/// where the step fails or (the `last` step) has not converged.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn newton_step<const W: usize>(
    a: &[f32],
    rays: usize,
    n: usize,
    range: std::ops::Range<usize>,
    out: &mut [f32],
    target: &[f32],
    upper: &[f32],
    last: bool,
) {
    let start = range.start;
    let (outs, _) = out[range.clone()].as_chunks_mut::<W>();
    let (targets, _) = target[range.clone()].as_chunks::<W>();
    let (uppers, _) = upper[range.clone()].as_chunks::<W>();
    for (k, ((p, target), upper)) in outs.iter_mut().zip(targets).zip(uppers).enumerate() {
        let (mut prod, mut slope, mut dev) = ([1f32; W], [0f32; W], [0f32; W]);
        let i = start + k * W;
        for j in 0..n {
            // One chunk: the slice is W long.
            let (aj, _) = a[j * rays + i..j * rays + i + W].as_chunks::<W>();
            let Some(aj) = aj.first() else {
                return;
            };
            for l in 0..W {
                let x = p[l] * aj[l];
                let g = 1.0 - x;
                // d/dp of Π(1 - p·α_j), then Π itself and 1 - Π.
                slope[l] = slope[l] * g - prod[l] * aj[l];
                prod[l] *= g;
                dev[l] += x * (1.0 - dev[l]);
            }
        }
        for l in 0..W {
            // p - (D - A) / D' with D = 1 - Π, D' = -slope; where the
            // target holds -T (A ≥ 1/2), D - A = T - Π.
            let residual = if target[l] >= 0.0 { dev[l] - target[l] } else { -target[l] - prod[l] };
            let next = p[l] + residual / slope[l];
            // The last step's size says whether the cell has converged:
            // mark the ones that have not with a NaN for the fallback.
            let ok = next.is_finite() && next > 0.0 && next <= upper[l];
            let converged = (next - p[l]).abs() <= 4e-7 * next;
            p[l] = if !ok || (last && !converged) { f32::NAN } else { next };
        }
    }
}

/// [`ctf_p_f32_batch`] with `steps` vectorised Newton steps before the
/// scalar fallback (more steps leave fewer cells to it).
#[inline(always)]
pub fn ctf_p_f32_batch_steps(alphas: &[f32], n: usize, l: f32, out: &mut [f32], scratch: &mut [f32], steps: usize) {
    let rays = out.len();
    let a = &alphas[..n * rays];
    // Per cell: the sum of its opacities, the residual's target, the
    // bracket's upper end.
    let (e1, rest) = scratch.split_at_mut(rays);
    let (target, upper) = rest.split_at_mut(rays);
    let upper = &mut upper[..rays];
    // Start: the homogeneous cell's root `(1 - (1 - α_1)^(l/N)) / mean α`;
    // bracket [0, 1/max α].
    {
        e1.fill(0.0);
        upper.fill(0.0);
        for j in 0..n {
            let aj = &a[j * rays..(j + 1) * rays];
            for i in 0..rays {
                e1[i] += aj[i];
                upper[i] = upper[i].max(aj[i]);
            }
        }
        let a1 = &a[..rays];
        let (count, per_sample) = (n as f32, l / n as f32);
        for i in 0..rays {
            upper[i] = 1.0 / upper[i];
            // A = 1 - (1 - α_1)^L (α_1 itself for L = 1, bit for bit) and
            // the transmittance T = (1 - α_1)^L (1 - α_1 is exact in f32
            // where α_1 ≥ 1/2).
            // One logarithm for both exponents.
            let ln_t = ln_transmittance(a1[i]);
            let (big_a, t) =
                if l == 1.0 { (a1[i], 1.0 - a1[i].clamp(0.0, 1.0)) } else { classic_fast_from_log(a1[i], ln_t, l) };
            // The residual D - A where A < 1/2; where it is larger, the
            // same residual as T - Π with T taken directly: A rounds to 1
            // once T < 3e-8, while T and Π keep their relative precision
            // there. (A T below f32's normals counts as the smallest one,
            // so that the sign still tells the two forms apart.)
            target[i] = if big_a < 0.5 { big_a } else { -t.max(f32::MIN_POSITIVE) };
            let q = classic_fast_from_log(a1[i], ln_t, per_sample).0 * count / e1[i];
            let first = (big_a / e1[i]).min(upper[i]);
            out[i] = if q > 0.0 && q < upper[i] { q } else { first };
        }
    }
    // Sixteen cells at a time with their products in registers across the
    // N samples (the passes over arrays per sample were loads and stores
    // for every sample); the last few one at a time, the same arithmetic.
    let whole = rays / NEWTON_LANES * NEWTON_LANES;
    for step in 0..steps {
        let last = step + 1 == steps;
        newton_step::<NEWTON_LANES>(a, rays, n, 0..whole, out, target, upper, last);
        newton_step::<1>(a, rays, n, whole..rays, out, target, upper, last);
    }
    // A transparent entry sample: p = 0 (a select, so the loop vectorises).
    // Then the cells opaque at entry or not converged, which are rare, go
    // to the safeguarded solver.
    let (a1, out) = (&a[..rays], &mut out[..rays]);
    for (p, &a0) in out.iter_mut().zip(a1) {
        *p = if a0 <= 0.0 { 0.0 } else { *p };
    }
    let retry = |a0: f32, p: f32| a0 >= 1.0 || p.is_nan();
    if a1.iter().zip(out.iter()).fold(false, |any, (&a0, &p)| any | retry(a0, p)) {
        let mut cell = vec![0.0f32; n];
        for i in 0..rays {
            if retry(a1[i], out[i]) {
                for j in 0..n {
                    cell[j] = a[j * rays + i];
                }
                out[i] = ctf_p_f32(&cell, l);
            }
        }
    }
}

/// The two precisions the correction runs in: f32 to render, f64 to check.
trait Precision: Copy + PartialEq + std::ops::Mul<Output = Self> + std::ops::Div<Output = Self> {
    const ONE: Self;
    fn count(n: usize) -> Self;
    fn unit(self) -> Self;
    fn classic(a: Self, exponent: Self) -> Self;
    fn ctf(a: &[Self], l: Self) -> Self;
    fn quadratic(a: &[Self], l: Self) -> Self;
}

impl Precision for f32 {
    const ONE: f32 = 1.0;
    fn count(n: usize) -> f32 {
        n as f32
    }
    fn unit(self) -> f32 {
        self.clamp(0.0, 1.0)
    }
    fn classic(a: f32, e: f32) -> f32 {
        classic_f32(a, e)
    }
    fn ctf(a: &[f32], l: f32) -> f32 {
        ctf_p_f32(a, l)
    }
    fn quadratic(a: &[f32], l: f32) -> f32 {
        ctf_quadratic_p_f32(a, l)
    }
}

impl Precision for f64 {
    const ONE: f64 = 1.0;
    fn count(n: usize) -> f64 {
        n as f64
    }
    fn unit(self) -> f64 {
        self.clamp(0.0, 1.0)
    }
    fn classic(a: f64, e: f64) -> f64 {
        classic_f64(a, e)
    }
    fn ctf(a: &[f64], l: f64) -> f64 {
        ctf_p_f64(a, l)
    }
    fn quadratic(a: &[f64], l: f64) -> f64 {
        ctf_quadratic_p_f64(a, l)
    }
}

/// [`correct_cell_f32`] and [`correct_cell_f64`] in one.
fn correct_cell<P: Precision>(mode: Correction, alphas: &mut [P], l: P) {
    let n = alphas.len();
    if n == 0 || (n == 1 && l == P::ONE) {
        return;
    }
    match mode {
        Correction::None => {}
        Correction::Classic => {
            let e = l / P::count(n);
            for a in alphas.iter_mut() {
                *a = P::classic(*a, e);
            }
        }
        Correction::CtfQuadratic | Correction::Ctf => {
            let p = if mode == Correction::Ctf { P::ctf(alphas, l) } else { P::quadratic(alphas, l) };
            for a in alphas.iter_mut() {
                *a = (p * *a).unit();
            }
        }
    }
}

/// Corrects one cell's opacities in place, f32 (the rendering path).
/// `alphas.len()` is N.
pub fn correct_cell_f32(mode: Correction, alphas: &mut [f32], l: f32) {
    correct_cell(mode, alphas, l);
}

/// Corrects one cell's opacities in place, f64 (the checking path).
pub fn correct_cell_f64(mode: Correction, alphas: &mut [f64], l: f64) {
    correct_cell(mode, alphas, l);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (no dependency needed).
    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    fn cells(n: usize, count: usize) -> Vec<Vec<f64>> {
        let mut st = 42u64 + n as u64;
        let mut out = vec![];
        for i in 0..count {
            let scale = [1.0, 0.1, 0.01, 0.999][i % 4];
            out.push((0..n).map(|_| lcg(&mut st) * scale).collect());
        }
        // Edge cases: homogeneous, opaque entry, tiny, zero entry.
        out.push(vec![0.5; n]);
        out.push(vec![1e-6; n]);
        let mut v = vec![0.3; n];
        v[0] = 1.0;
        out.push(v);
        let mut v = vec![0.7; n];
        v[0] = 0.0;
        out.push(v);
        out
    }

    #[test]
    fn n1_is_identity_in_every_mode() {
        for mode in Correction::ALL {
            for a in [0.0f32, 1e-7, 0.1, 0.5, 0.999, 1.0] {
                let mut v = [a];
                correct_cell_f32(mode, &mut v, 1.0);
                assert_eq!(v[0], a, "{mode} f32 at {a}");
                let mut w = [a as f64];
                correct_cell_f64(mode, &mut w, 1.0);
                assert_eq!(w[0], a as f64, "{mode} f64 at {a}");
            }
        }
    }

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

    #[test]
    fn classic_reproduces_unit_opacity_on_homogeneous_cells() {
        for n in [2usize, 3, 5, 10] {
            for a in [0.01, 0.1, 0.5, 0.9, 0.999] {
                let mut v = vec![a; n];
                correct_cell_f64(Correction::Classic, &mut v, 1.0);
                let t: f64 = v.iter().map(|x| 1.0 - x).product();
                assert!((t - (1.0 - a)).abs() < 1e-12, "n={n} a={a}");
                let mut w = vec![a as f32; n];
                correct_cell_f32(Correction::Classic, &mut w, 1.0);
                let t: f64 = w.iter().map(|&x| 1.0 - x as f64).product();
                assert!((t - (1.0 - a)).abs() < 1e-6, "f32 n={n} a={a}");
            }
        }
    }

    #[test]
    fn ctf_equals_classic_on_homogeneous_cells() {
        for a in [0.05, 0.3, 0.8] {
            let mut c = vec![a; 5];
            let mut k = c.clone();
            correct_cell_f64(Correction::Ctf, &mut c, 1.0);
            correct_cell_f64(Correction::Classic, &mut k, 1.0);
            for (x, y) in c.iter().zip(&k) {
                assert!((x - y).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn transparent_entry_sample_kills_the_cell() {
        let mut v = [0.0f32, 0.9, 0.9];
        correct_cell_f32(Correction::Ctf, &mut v, 1.0);
        assert_eq!(v, [0.0; 3]);
        let mut v = [0.0f32, 0.9, 0.9];
        correct_cell_f32(Correction::CtfQuadratic, &mut v, 1.0);
        assert_eq!(v, [0.0; 3]);
    }

    #[test]
    fn opaque_entry_sample_stays_opaque() {
        let mut v = [1.0f64, 0.2, 0.4];
        correct_cell_f64(Correction::Ctf, &mut v, 1.0);
        let t: f64 = v.iter().map(|x| 1.0 - x).product();
        assert!(t.abs() < 1e-12);
    }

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

    #[test]
    fn batched_ctf_matches_the_f64_root() {
        for n in [2usize, 3, 5, 8, 16] {
            let mut cells: Vec<Vec<f64>> = cells(n, 400);
            // Nearly opaque cells, whose transmittance at long paths is
            // below what `1 - T` can hold in f32.
            let mut st = 7u64;
            cells.extend((0..100).map(|_| (0..n).map(|_| 0.9 + 0.0999 * lcg(&mut st)).collect::<Vec<f64>>()));
            let rays = cells.len();
            let mut a = vec![0.0f32; n * rays];
            for (i, c) in cells.iter().enumerate() {
                for j in 0..n {
                    a[j * rays + i] = c[j] as f32;
                }
            }
            // Axis cells (l = 1) and the path lengths of oblique ones.
            for l in [1.0f32, 0.45, 1.3, 1.73, 3.2, 5.0, 12.0] {
                let mut out = vec![0.0f32; rays];
                let mut scratch = vec![0.0f32; BATCH_SCRATCH * rays];
                ctf_p_f32_batch(&a, n, l, &mut out, &mut scratch);
                for (i, c) in cells.iter().enumerate() {
                    let c64: Vec<f64> = (0..n).map(|j| a[j * rays + i] as f64).collect();
                    let p64 = ctf_p_f64(&c64, l as f64);
                    let got = out[i] as f64;
                    assert!((got - p64).abs() <= 2e-6 * p64.max(1e-30) + 1e-12, "n={n} l={l} {c:?}: {got} vs {p64}");
                }
            }
        }
    }

    #[test]
    fn names_round_trip() {
        for m in Correction::ALL {
            assert_eq!(m.name().parse::<Correction>().unwrap(), m);
        }
        assert!("ctf2".parse::<Correction>().is_err());
    }
}
