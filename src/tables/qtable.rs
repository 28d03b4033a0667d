//! The q-table of an integer volume: the N samples of a cell between stored
//! values `v0` and `v1` have the values `((N-j)·v0 + j·v1)/N`, so the
//! integer `q = (N-j)·v0 + j·v1` indexes a table of RGBA evaluated once in
//! f64 (exactly SPEC 2's TF, no lookup-table approximation).

use crate::correction::{classic_f64, Correction};
use crate::render::Normalise;
use crate::tf::TransferFunction;
use crate::volume::Scaling;

/// Largest table (entries) the integer path builds; beyond it the float
/// path is used.
pub const MAX_TABLE: usize = 1 << 20;

/// RGBA per integer sample numerator `q`, structure of arrays.
#[derive(Debug)]
pub struct IntTable {
    /// `N · stored_min`: subtracted from `q`.
    pub qmin: i32,
    /// RGBA per numerator, together so a lookup touches one cache line;
    /// the opacity is corrected for `classic`, raw otherwise.
    pub rgba: Vec<[f32; 4]>,
}

/// The value of a tables' sample at stored position `x`: SPEC 1 makes a
/// scaled lattice value the f32 `slope·stored + inter`, so a sample on a
/// stored integer takes exactly that, and one between two takes their f64
/// interpolation (the f64 line `slope·x + inter` differs from the f32
/// values by their rounding, which decides the side of a `hi == lo` step:
/// a volume whose scaled values are all `lo` once rendered transparent).
pub(super) fn sample_value(scaling: Option<Scaling>, x: f64) -> f64 {
    let Some(s) = scaling else {
        return x;
    };
    let a = x.floor();
    let va = s.apply(a as f32) as f64;
    if x == a {
        return va;
    }
    let vb = s.apply((a + 1.0) as f32) as f64;
    va + (vb - va) * (x - a)
}

impl IntTable {
    /// Builds the table for stored values in `[smin, smax]`, or `None`
    /// when it would exceed [`MAX_TABLE`].
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        smin: i32,
        smax: i32,
        n: usize,
        scaling: Option<Scaling>,
        norm: Normalise,
        tf: &TransferFunction,
        mode: Correction,
        l: f64,
    ) -> Option<IntTable> {
        let len = (smax as i64 - smin as i64) * n as i64 + 1;
        if len <= 0 || len as usize > MAX_TABLE {
            return None;
        }
        let len = len as usize;
        let mut t = IntTable { qmin: smin * n as i32, rgba: vec![[0.0; 4]; len] };
        let bake_classic = mode == Correction::Classic && !(n == 1 && l == 1.0);
        for q in 0..len {
            let v = sample_value(scaling, smin as f64 + q as f64 / n as f64);
            let rgba = tf.eval(norm.s_f64(v));
            let a = if bake_classic { classic_f64(rgba[3], l / n as f64) } else { rgba[3] };
            t.rgba[q] = [rgba[0] as f32, rgba[1] as f32, rgba[2] as f32, a as f32];
        }
        Some(t)
    }
}
