//! Opacity correction (SPEC 4): the four modes as pure functions on one
//! cell's classified opacities, in f32 (rendering) and f64 (checking).
//! [`solve`] holds each mode's per-cell solution, [`fast`] the f32 kernels
//! that vectorise, [`batch`] the exact CTF solve of many cells at once.
//!
//! `alphas[0]` is the entry-face sample; `l` is the cell's length in unit
//! steps (1 for axis-aligned views).

mod batch;
mod fast;
mod solve;
#[cfg(test)]
mod test_cells;

pub use batch::{ctf_p_f32_batch, ctf_p_f32_batch_each, ctf_p_f32_batch_steps, BATCH_SCRATCH, NEWTON_LANES};
pub use fast::{classic_fast, exp_fast, expm1_fast, log1p_fast};
pub use solve::{
    classic_f32, classic_f64, ctf_cell_factor_f32, ctf_p_f32, ctf_p_f64, ctf_quadratic_p_f32, ctf_quadratic_p_f64,
};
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
    fn names_round_trip() {
        for m in Correction::ALL {
            assert_eq!(m.name().parse::<Correction>().unwrap(), m);
        }
        assert!("ctf2".parse::<Correction>().is_err());
    }
}
