//! A stored value to its normalised scalar (SPEC 1) in f32: the one map
//! the CPU marches share, with its branches taken once per run.

use crate::render::Normalise;
use crate::volume::{Scaling, Voxel};

/// What runs with [`ScalarMap::with_stored`]'s map.
pub(super) trait StoredUser<T> {
    /// What it returns.
    type Out;
    /// Runs with `s_of`, a stored value's scalar.
    fn run(self, s_of: impl Fn(T) -> f32 + Copy) -> Self::Out;
}

/// A stored value to its normalised scalar in f32 (SPEC 1), the one map the
/// tile marches share: `scaled = slope·stored + inter`, then
/// `s = clamp((scaled - lo)·(1 / (hi - lo)), 0, 1)`, or the step at `lo`
/// where `hi == lo`.
#[derive(Clone, Copy, Debug)]
pub struct ScalarMap {
    lo: f32,
    inv: f32,
    step: bool,
    scaling: Option<Scaling>,
}

impl ScalarMap {
    /// The map for `norm` and a volume's `scaling`.
    pub fn new(norm: Normalise, scaling: Option<Scaling>) -> ScalarMap {
        ScalarMap { lo: norm.lo_f32(), inv: norm.inv_f32(), step: norm.hi == norm.lo, scaling }
    }

    /// True when values are scaled (NIfTI / DICOM slope and intercept).
    #[inline(always)]
    pub fn scaled(&self) -> bool {
        self.scaling.is_some()
    }

    /// The scaled value of a stored one.
    #[inline(always)]
    pub fn value(&self, x: f32) -> f32 {
        match self.scaling {
            Some(s) => s.apply(x),
            None => x,
        }
    }

    /// The linear part of [`ScalarMap::s`] (no step): `(v - lo)·inv`, clamped.
    #[inline(always)]
    fn ramp(&self, v: f32) -> f32 {
        ((v - self.lo) * self.inv).clamp(0.0, 1.0)
    }

    /// `dst[i] = s(value(src[i]))` for a run of stored voxels, the
    /// branches on the map taken once so that the loop vectorises.
    #[inline]
    pub fn s_of_stored<T: Voxel>(&self, src: &[T], dst: &mut [f32]) {
        struct Fill<'a, T>(&'a [T], &'a mut [f32]);
        impl<T: Voxel> StoredUser<T> for Fill<'_, T> {
            type Out = ();
            #[inline(always)]
            fn run(self, s_of: impl Fn(T) -> f32 + Copy) {
                for (o, &x) in self.1.iter_mut().zip(self.0) {
                    *o = s_of(x);
                }
            }
        }
        self.with_stored(Fill(src, dst))
    }

    /// Runs `user` with the map from a stored value to its scalar as a
    /// function without branches (they are taken here, once), so that the
    /// loops it runs vectorise.
    #[inline(always)]
    pub(super) fn with_stored<T: Voxel, U: StoredUser<T>>(&self, user: U) -> U::Out {
        match (self.step, self.scaling) {
            (false, None) => user.run(move |x: T| self.ramp(x.to_f32())),
            (false, Some(sc)) => user.run(move |x: T| self.ramp(sc.apply(x.to_f32()))),
            (true, _) => user.run(move |x: T| self.s(self.value(x.to_f32()))),
        }
    }

    /// The normalised, clamped scalar of a (scaled) value.
    #[inline(always)]
    pub fn s(&self, v: f32) -> f32 {
        if self.step {
            if v > self.lo {
                1.0
            } else {
                0.0
            }
        } else {
            self.ramp(v)
        }
    }
}
