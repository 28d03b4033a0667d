//! Classification for the CPU renderer: the exact value → RGBA maps used by
//! the tile march.
//!
//! Integer volumes use a table: the N samples of a cell between stored
//! values `v0` and `v1` have the values `((N-j)·v0 + j·v1)/N`, so the
//! integer `q = (N-j)·v0 + j·v1` indexes a table of RGBA evaluated once in
//! f64 (exactly SPEC 2's TF, no lookup-table approximation). Float volumes
//! evaluate the TF per sample, segment by segment.

use crate::correction::{classic_f64, Correction};
use crate::render::Normalise;
use crate::tf::TransferFunction;
use crate::volume::{Scaling, Voxel};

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
fn sample_value(scaling: Option<Scaling>, x: f64) -> f64 {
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

/// A TF as segments for per-sample evaluation in f32: segment `i` starts at
/// `start[i]` with value `base[i]` and slope `slope[i]` per channel.
#[derive(Debug)]
pub struct TfSegments {
    /// Breakpoints; the segment index of `s` is the number of them `<= s`.
    pub breaks: Vec<f32>,
    /// Segment start positions.
    pub start: Vec<f32>,
    /// Value at the start, per channel.
    pub base: Vec<[f32; 4]>,
    /// Slope per channel.
    pub slope: Vec<[f32; 4]>,
    /// For at most [`REG_SEGMENTS`] segments, the tables as rows of lanes
    /// (base R, G, B, A, slope R, G, B, A, start; padded with the last
    /// segment), looked up by permutations within registers instead of a
    /// gather.
    regs: Option<Box<SegmentRegs>>,
}

/// The most segments [`TfSegments`] looks up in registers: two registers
/// of eight lanes per table (a TF of up to 15 points).
pub(super) const REG_SEGMENTS: usize = 16;

/// [`TfSegments`]'s tables as rows of [`REG_SEGMENTS`] lanes.
pub(super) type SegmentRegs = [[f32; REG_SEGMENTS]; 9];

impl TfSegments {
    /// Segments of `tf`: one constant segment before the first point, one
    /// per pair of points, one constant after the last.
    pub fn new(tf: &TransferFunction) -> TfSegments {
        let pts = tf.points();
        let mut seg = TfSegments { breaks: vec![], start: vec![], base: vec![], slope: vec![], regs: None };
        let to32 = |c: [f64; 4]| [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32];
        // Slope 0, so any finite start gives the first point's value.
        seg.start.push(0.0);
        seg.base.push(to32(pts[0].rgba));
        seg.slope.push([0.0; 4]);
        for i in 0..pts.len() {
            seg.breaks.push(pts[i].s as f32);
            seg.start.push(pts[i].s as f32);
            seg.base.push(to32(pts[i].rgba));
            let mut sl = [0.0f32; 4];
            if i + 1 < pts.len() && pts[i + 1].s > pts[i].s {
                let w = pts[i + 1].s - pts[i].s;
                sl = std::array::from_fn(|c| ((pts[i + 1].rgba[c] - pts[i].rgba[c]) / w) as f32);
            }
            seg.slope.push(sl);
        }
        if seg.base.len() <= REG_SEGMENTS {
            let last = seg.base.len() - 1;
            let entry = |k: usize, i: usize| match k {
                0..4 => seg.base[i][k],
                4..8 => seg.slope[i][k - 4],
                _ => seg.start[i],
            };
            seg.regs = Some(Box::new(std::array::from_fn(|k| std::array::from_fn(|l| entry(k, l.min(last))))));
        }
        seg
    }

    /// RGBA of the N samples of `rays` cells between the scaled values
    /// `v0` (entry) and `v1` (exit), sample-major into `out` (channel `c`
    /// of sample `j` of cell `i` at `out[c][j·rays + i]`); `s` and `idx`
    /// are scratch of `rays` values. Passes that vectorise: the scalars,
    /// their segments (the number of breakpoints at or below), the
    /// segments' bases and slopes gathered eight at a time
    /// ([`super::gather::gather_rgba`]), the evaluation.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn classify(
        &self,
        map: &ScalarMap,
        n: usize,
        v0: &[f32],
        v1: &[f32],
        s: &mut [f32],
        idx: &mut [u32],
        out: [&mut [f32]; 4],
    ) {
        const CHUNK: usize = 64;
        let rays = v0.len();
        let last = (self.base.len() - 1) as u32;
        let [sr, sg, sb, sa] = out;
        let (mut kr, mut kg, mut kb, mut ka) = ([0f32; CHUNK], [0f32; CHUNK], [0f32; CHUNK], [0f32; CHUNK]);
        let mut st = [0f32; CHUNK];
        for j in 0..n {
            let w = j as f32 / n as f32;
            let o = j * rays;
            let (s, idx) = (&mut s[..rays], &mut idx[..rays]);
            for i in 0..rays {
                s[i] = map.s(w.mul_add(v1[i] - v0[i], v0[i]));
            }
            // Small tables: the whole groups of eight in registers, their
            // segments counted there too; the rest through the index pass
            // and the gathers.
            let done = match &self.regs {
                Some(regs) => super::gather::eval_in_registers(
                    regs,
                    self.base.len(),
                    &self.breaks,
                    s,
                    [&mut sr[o..o + rays], &mut sg[o..o + rays], &mut sb[o..o + rays], &mut sa[o..o + rays]],
                ),
                None => 0,
            };
            let (s, idx) = (&s[done..], &mut idx[done..]);
            idx.fill(0);
            for &b in &self.breaks {
                for (i, &s) in idx.iter_mut().zip(s) {
                    *i += (s >= b) as u32;
                }
            }
            for i in idx.iter_mut() {
                *i = (*i).min(last);
            }
            for c0 in (0..rays - done).step_by(CHUNK) {
                let len = CHUNK.min(rays - done - c0);
                let (q, s) = (&idx[c0..c0 + len], &s[c0..c0 + len]);
                let at = o + done + c0;
                let (r, g, b, a) =
                    (&mut sr[at..at + len], &mut sg[at..at + len], &mut sb[at..at + len], &mut sa[at..at + len]);
                super::gather::gather_rgba(&self.base, q, [&mut *r, &mut *g, &mut *b, &mut *a]);
                let (kr, kg, kb, ka, st) =
                    (&mut kr[..len], &mut kg[..len], &mut kb[..len], &mut ka[..len], &mut st[..len]);
                super::gather::gather_rgba(&self.slope, q, [&mut *kr, &mut *kg, &mut *kb, &mut *ka]);
                for i in 0..len {
                    st[i] = self.start[q[i] as usize];
                }
                for i in 0..len {
                    let d = s[i] - st[i];
                    r[i] = kr[i].mul_add(d, r[i]);
                    g[i] = kg[i].mul_add(d, g[i]);
                    b[i] = kb[i].mul_add(d, b[i]);
                    a[i] = ka[i].mul_add(d, a[i]);
                }
            }
        }
    }

    /// RGBA at `s` (already clamped to `[0, 1]`).
    #[inline]
    pub fn eval(&self, s: f32) -> [f32; 4] {
        let i = self.breaks.partition_point(|&b| b <= s);
        let (b, sl) = (self.base[i], self.slope[i]);
        if i == 0 {
            return b;
        }
        let d = s - self.start[i];
        [sl[0].mul_add(d, b[0]), sl[1].mul_add(d, b[1]), sl[2].mul_add(d, b[2]), sl[3].mul_add(d, b[3])]
    }
}

/// Whole cells pre-composited, for unshaded integer volumes whose stored
/// range spans at most 256 values: the N samples of a cell depend only on
/// its two stored values, so a table indexed by the pair holds the cell's
/// colour `I` and transparency `T`, composited and corrected in f64. A ray
/// then does one lookup and one composite per cell instead of N. At N = 1
/// a cell is its entry sample alone, so the table has one entry per `v0`.
#[derive(Debug)]
pub struct CellTable {
    /// Number of stored values (`smax - smin + 1`); the index of a cell is
    /// `(v0 - smin)·span + (v1 - smin)`, or `v0 - smin` where
    /// [`CellTable::by_entry`].
    pub span: usize,
    /// N = 1: one entry per entry value (every `v1` gives the same cell).
    pub by_entry: bool,
    /// Composited colour and opacity `1 - T` of each cell, together so a
    /// lookup touches one cache line. Opacity rather than `T` so that
    /// `T - T·a` rounds once.
    pub rgba: Vec<[f32; 4]>,
}

/// Largest stored range (values) the cell table covers.
pub const MAX_CELL_SPAN: usize = 256;

impl CellTable {
    /// Builds the table, or `None` for ranges wider than [`MAX_CELL_SPAN`].
    /// `pairs`, where given, is [`super::tile::ctf_pair_table`] of the same
    /// range: the CTF modes take their per-cell factor from it.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        smin: i32,
        smax: i32,
        n: usize,
        scaling: Option<Scaling>,
        norm: Normalise,
        tf: &TransferFunction,
        mode: Correction,
        pairs: Option<&[f32]>,
    ) -> Option<CellTable> {
        use rayon::prelude::*;
        let span = (smax as i64 - smin as i64 + 1) as usize;
        if span > MAX_CELL_SPAN {
            return None;
        }
        let value = |stored: f64| sample_value(scaling, stored);
        // Sample j of the cell (v0, v1) lies at the numerator
        // q = (n - j)·(v0 - smin) + j·(v1 - smin), value smin + q / n (the
        // q-table's samples): classify each q once, with the per-sample
        // classic correction baked in, instead of once per pair and sample.
        let len = (span - 1) * n + 1;
        let bake_classic = mode == Correction::Classic && n > 1;
        let samples: Vec<[f64; 4]> = (0..len)
            .into_par_iter()
            .map(|q| {
                let c = tf.eval(norm.s_f64(value(smin as f64 + q as f64 / n as f64)));
                let a = if bake_classic { crate::correction::classic_f64(c[3], 1.0 / n as f64) } else { c[3] };
                [c[0], c[1], c[2], a]
            })
            .collect();
        // Channel-major, so a row's cells load their samples as strided
        // vectors.
        let channel = |k: usize| samples.iter().map(|c| c[k]).collect::<Vec<f64>>();
        let (sr, sg, sb, sa) = (channel(0), channel(1), channel(2), channel(3));
        // decimated[j][r][c][k] = channel c of sample r + j·k (j ≥ 1,
        // r < j): n²·span values in all, so that each (row, sample) reads
        // its cells' samples contiguously.
        let decimated: Vec<Vec<[Vec<f64>; 4]>> = (0..n)
            .map(|j| {
                (0..j)
                    .map(|r| {
                        let take = |c: &Vec<f64>| c.iter().skip(r).step_by(j).copied().collect::<Vec<f64>>();
                        [take(&sr), take(&sg), take(&sb), take(&sa)]
                    })
                    .collect()
            })
            .collect();
        let per_cell = mode.is_ctf() && n > 1;
        let ones = vec![1.0f32; span];
        // At N = 1 sample 0 alone (q = v0 - smin) makes the cell: one
        // column, b = 0, stands for every v1.
        let (by_entry, cols) = (n == 1, if n == 1 { 1 } else { span });
        let mut rgba = vec![[0.0f32; 4]; span * cols];
        // A job per row: rows differ widely in cost (CTF's transparent
        // entries cost nothing), which rayon's default runs leave uneven.
        rgba.par_chunks_mut(cols).with_max_len(1).enumerate().for_each(|(a, row)| {
            let span = cols;
            // The per-pair CTF factor the per-sample path uses (one
            // root per pair for both tables); 1 where nothing corrects
            // per cell (multiplying by it changes no bit).
            // CTF with a transparent entry sample corrects the whole cell
            // to 0: the row stays as made, all zero.
            if per_cell && sa[n * a] <= 0.0 {
                return;
            }
            let factor = match pairs {
                Some(p) if per_cell => &p[a * span..(a + 1) * span],
                None if per_cell => {
                    row.copy_from_slice(&cell_row_solved(&samples, a, span, n, mode));
                    return;
                }
                _ => &ones[..],
            };
            let (mut ir, mut ig, mut ib, mut t) =
                (vec![0.0f64; span], vec![0.0; span], vec![0.0; span], vec![1.0; span]);
            let factor = &factor[..span];
            for j in 0..n {
                let base = (n - j) * a;
                if j == 0 {
                    // Every cell of the row enters at the same sample.
                    let (cr, cg, cb, ca) = (sr[base], sg[base], sb[base], sa[base]);
                    for b in 0..span {
                        let alpha = (f64::from(factor[b]) * ca).clamp(0.0, 1.0);
                        let w = t[b] * alpha;
                        ir[b] += w * cr;
                        ig[b] += w * cg;
                        ib[b] += w * cb;
                        t[b] *= 1.0 - alpha;
                    }
                    continue;
                }
                // Sample j of cell b is q = base + j·b: the decimated
                // channels of stride j and residue base mod j hold the
                // row's samples contiguously, so this loop vectorises.
                let d = &decimated[j][base % j];
                let k0 = base / j;
                let (cr, cg, cb, ca) =
                    (&d[0][k0..k0 + span], &d[1][k0..k0 + span], &d[2][k0..k0 + span], &d[3][k0..k0 + span]);
                composite_row(factor, [cr, cg, cb, ca], &mut ir, &mut ig, &mut ib, &mut t);
            }
            for (b, out) in row.iter_mut().enumerate() {
                *out = [ir[b] as f32, ig[b] as f32, ib[b] as f32, (1.0 - t[b]) as f32];
            }
        });
        let out = CellTable { span, by_entry, rgba };
        Some(out)
    }
}

impl CellTable {
    /// The table as `span × span` cells indexed `(v0 - smin)·span + (v1 -
    /// smin)` (what the GPU's shaders index at every N).
    pub fn pairs_layout(self) -> Vec<[f32; 4]> {
        if !self.by_entry {
            return self.rgba;
        }
        let span = self.span;
        (0..span * span).map(|i| self.rgba[i / span]).collect()
    }
}

/// Composites one sample of every cell of a cell-table row (sample `b` of
/// `samples` for cell `b`, its opacity scaled by `factor[b]`), in f64. Its
/// own function, so that the accumulators are arguments LLVM knows apart
/// from the samples and the loop vectorises.
#[inline]
fn composite_row(factor: &[f32], samples: [&[f64]; 4], ir: &mut [f64], ig: &mut [f64], ib: &mut [f64], t: &mut [f64]) {
    let [cr, cg, cb, ca] = samples;
    let span = factor.len();
    let (cr, cg, cb, ca) = (&cr[..span], &cg[..span], &cb[..span], &ca[..span]);
    let (ir, ig, ib, t) = (&mut ir[..span], &mut ig[..span], &mut ib[..span], &mut t[..span]);
    for b in 0..span {
        let alpha = (f64::from(factor[b]) * ca[b]).clamp(0.0, 1.0);
        let w = t[b] * alpha;
        ir[b] += w * cr[b];
        ig[b] += w * cg[b];
        ib[b] += w * cb[b];
        t[b] *= 1.0 - alpha;
    }
}

/// One row (`v0 = smin + a`) of the cell table, each cell's correction
/// solved in f64 (where no pair table gives the CTF factor).
fn cell_row_solved(samples: &[[f64; 4]], a: usize, span: usize, n: usize, mode: Correction) -> Vec<[f32; 4]> {
    let mut alphas = vec![0.0f64; n];
    (0..span)
        .map(|b| {
            for (j, alpha) in alphas.iter_mut().enumerate() {
                *alpha = samples[(n - j) * a + j * b][3];
            }
            crate::correction::correct_cell_f64(mode, &mut alphas, 1.0);
            let (mut i, mut t) = ([0.0f64; 3], 1.0f64);
            for (j, alpha) in alphas.iter().enumerate() {
                let c = &samples[(n - j) * a + j * b];
                for k in 0..3 {
                    i[k] += t * alpha * c[k];
                }
                t *= 1.0 - alpha;
            }
            [i[0] as f32, i[1] as f32, i[2] as f32, (1.0 - t) as f32]
        })
        .collect()
}

/// Per stored value `v` in `lo..=hi`, the largest `h` such that the TF is
/// transparent over all of `[v, h]` (`v - 1` where it is not even at `v`),
/// given `empty(a, b)` for the stored range `[a, b]`. Transparency over
/// `[v, h]` implies it over `[v + 1, h]`, so one pointer sweeps the range:
/// O(range) evaluations. The empty test per cell is then one lookup.
pub fn transparent_runs(lo: i32, hi: i32, empty: impl Fn(f32, f32) -> bool) -> Vec<i32> {
    let mut runs = Vec::with_capacity((hi - lo + 1) as usize);
    let mut h = lo - 1;
    for v in lo..=hi {
        h = h.max(v - 1);
        while h < hi && empty(v as f32, (h + 1) as f32) {
            h += 1;
        }
        runs.push(h);
    }
    runs
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::Normalise;
    use crate::tf::ControlPoint;

    /// A TF of `points` points with uneven spacing and values.
    fn tf_of(points: usize) -> TransferFunction {
        let pts = (0..points)
            .map(|i| {
                let s = if points == 1 { 0.5 } else { (i as f64 / (points - 1) as f64).powf(1.3) };
                let c = |k: usize| ((i * 7 + k * 3) % 10) as f64 / 9.0;
                ControlPoint { s, rgba: [c(0), c(1), c(2), c(3)] }
            })
            .collect();
        TransferFunction::from_points(pts).expect("a valid TF")
    }

    #[test]
    fn classify_gives_eval_bit_for_bit_for_any_number_of_segments() {
        // 7 and 15 points fill the one- and two-register tables; 20 points
        // take the gathers.
        for points in [1, 2, 6, 7, 8, 12, 15, 16, 20] {
            let seg = TfSegments::new(&tf_of(points));
            let map = ScalarMap::new(Normalise { lo: 0.0, hi: 100.0 }, None);
            let rays = 53;
            let v0: Vec<f32> = (0..rays).map(|i| (i as f32 * 1.93) % 107.0 - 3.0).collect();
            let v1: Vec<f32> = (0..rays).map(|i| (i as f32 * 3.17) % 104.0).collect();
            for n in [1, 3] {
                let (mut s, mut idx) = (vec![0.0; rays], vec![0u32; rays]);
                let mut out = [
                    vec![f32::NAN; n * rays],
                    vec![f32::NAN; n * rays],
                    vec![f32::NAN; n * rays],
                    vec![f32::NAN; n * rays],
                ];
                let [r, g, b, a] = &mut out;
                seg.classify(&map, n, &v0, &v1, &mut s, &mut idx, [r, g, b, a]);
                for j in 0..n {
                    let w = j as f32 / n as f32;
                    for i in 0..rays {
                        let want = seg.eval(map.s(w.mul_add(v1[i] - v0[i], v0[i])));
                        for c in 0..4 {
                            let got = out[c][j * rays + i];
                            assert_eq!(
                                got.to_bits(),
                                want[c].to_bits(),
                                "{points} points, N {n}, sample {j} of ray {i}, channel {c}"
                            );
                        }
                    }
                }
            }
        }
    }
}
