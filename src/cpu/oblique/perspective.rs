//! The oblique march on a per-ray view whose rays all cross the planes in
//! the central direction's order from the first plane on (orthographic
//! with cuts; perspective with the eye before the lattice along the
//! principal axis): the same slice-by-slice march, with each ray's own
//! crossings (`u = u0 + k·du`, float64, from its plan), cell length `L`,
//! light direction and kept interval of the cuts in per-ray arrays.

use super::lanes::fill;
use super::ObliqueJob;
use crate::render::rays::RaySetup;
use crate::render::Region;

/// A tile's per-ray geometry (padded like the march's lanes).
#[derive(Default)]
pub(super) struct PerRay {
    /// Crossing of view-order slice k: `(k·du + u0, k·dv + v0)`.
    pub(super) u0: Vec<f64>,
    pub(super) du: Vec<f64>,
    pub(super) v0: Vec<f64>,
    pub(super) dv: Vec<f64>,
    /// Cell length in units.
    pub(super) l: Vec<f32>,
    /// Light and view direction, per component.
    pub(super) light: [Vec<f32>; 3],
    /// The cuts' kept interval of `k + j/N` (SPEC 11), where there are cuts.
    pub(super) keep: [Vec<f64>; 2],
    /// The view has cuts.
    pub(super) cut: bool,
}

impl PerRay {
    /// The plans of tile `t`'s rays (`padded` lanes: the padding rays far
    /// off every slice, `L = 1`, no light).
    pub(super) fn fill(&mut self, r: &RaySetup, t: Region, padded: usize) {
        for v in [&mut self.u0, &mut self.v0] {
            fill(v, padded, -1e9);
        }
        for v in [&mut self.du, &mut self.dv] {
            fill(v, padded, 0.0);
        }
        fill(&mut self.l, padded, 1.0);
        for v in self.light.iter_mut() {
            fill(v, padded, 0.0);
        }
        self.cut = !r.cuts.is_empty();
        // Padding rays keep nothing.
        fill(&mut self.keep[0], padded, f64::INFINITY);
        fill(&mut self.keep[1], padded, f64::NEG_INFINITY);
        let (au, av) = r.o.plane_axes;
        for row in 0..t.height {
            for col in 0..t.width {
                let q = row * t.width + col;
                let p = r.plan(t.x + col, t.y + row);
                (self.u0[q], self.du[q], self.v0[q], self.dv[q]) = (p.q0[au], p.dq[au], p.q0[av], p.dq[av]);
                self.l[q] = p.l as f32;
                (self.keep[0][q], self.keep[1][q]) = p.keep;
                for c in 0..3 {
                    self.light[c][q] = p.light[c] as f32;
                }
            }
        }
    }

    /// False where ray `q` keeps no sample of cell `k` for sure (a
    /// conservative test: a cell it lets through may still keep none, and
    /// then its samples are made transparent one by one).
    #[inline(always)]
    pub(super) fn may_keep(&self, q: usize, k: usize) -> bool {
        let k = k as f64;
        k <= self.keep[1][q] && k + 1.0 >= self.keep[0][q]
    }

    /// Ray `q`'s crossing of view-order slice `k`.
    #[inline(always)]
    pub(super) fn crossing(&self, q: usize, k: usize) -> (f64, f64) {
        let k = k as f64;
        (k.mul_add(self.du[q], self.u0[q]), k.mul_add(self.dv[q], self.v0[q]))
    }
}

/// True when every ray of `r` crosses the planes in its central direction's
/// order from its first view-order plane on, with every cell, and the view
/// composites: the oblique march can take it. Orthographic rays always do;
/// perspective rays' components along the principal axis are affine in the
/// pixel before normalising, so the image's corners decide their sign, and
/// the eye must not be past the first plane.
pub fn marches_in_order(r: &RaySetup) -> bool {
    if r.blend != crate::render::Blend::Composite {
        return false;
    }
    let Some(ph) = r.pinhole else { return true };
    let o = &r.o;
    let (a, sa) = (o.axis, o.spacing[o.axis]);
    let (w, h) = (o.width, o.height);
    let corners = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)];
    let same = corners.iter().all(|&(i, j)| {
        let d = r.direction(i, j)[a];
        if o.positive {
            d > 1e-6
        } else {
            d < -1e-6
        }
    });
    let before = if o.positive { ph.eye[a] <= 0.0 } else { ph.eye[a] >= (o.slices() - 1) as f64 * sa };
    same && before
}

impl ObliqueJob<'_> {
    /// The per-ray geometry of a per-ray job, if it is one.
    #[inline(always)]
    pub(super) fn pinhole(&self) -> Option<&RaySetup> {
        self.rays
    }
}
