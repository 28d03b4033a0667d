//! Classification of float samples for the CPU renderer: a TF as segments
//! evaluated per sample in f32, segment by segment (SPEC 2 exactly, no
//! lookup-table approximation), small TFs looked up within registers.
//! Integer volumes use the exact tables of [`crate::tables`] instead.

use super::gather::gather_rgba;
use super::scalar::ScalarMap;
use crate::tf::TransferFunction;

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
                Some(regs) => eval_in_registers(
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
                gather_rgba(&self.base, q, [&mut *r, &mut *g, &mut *b, &mut *a]);
                let (kr, kg, kb, ka, st) =
                    (&mut kr[..len], &mut kg[..len], &mut kb[..len], &mut ka[..len], &mut st[..len]);
                gather_rgba(&self.slope, q, [&mut *kr, &mut *kg, &mut *kb, &mut *ka]);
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

    /// SPEC 12's pixel of a projection mode's value `v`: `TF(v)` with its
    /// colour weighted by its own opacity, `(a·r, a·g, a·b, a)` (over the
    /// background it is `a·rgb + (1 - a)·background`).
    #[inline]
    pub fn projection_pixel(&self, v: f32) -> [f32; 4] {
        let c = self.eval(v.clamp(0.0, 1.0));
        [c[3] * c[0], c[3] * c[1], c[3] * c[2], c[3]]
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

/// `out[c][i] = slope[q][c]·(s[i] - start[q]) + base[q][c]` (fused), `q`
/// the segment of `s[i]` (how many `breaks` are at or below it, at most
/// `count - 1`), for the segment tables `regs`
/// ([`TfSegments`]): the segment counted in registers,
/// each table one register of eight lanes (two, blended by the index's
/// bit 3, above eight segments) looked up by a lane permutation. Returns
/// how many values it did (whole groups of eight; the caller does the
/// rest), the same bits as the scalar evaluation.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
fn eval_in_registers(regs: &SegmentRegs, count: usize, breaks: &[f32], s: &[f32], out: [&mut [f32]; 4]) -> usize {
    use safe_arch::{
        blend_varying_m256, cast_to_m256_from_m256i, cast_to_m256i_from_m256, cmp_op, cmp_op_mask_m256,
        fused_mul_add_m256, load_unaligned_m256, m256, min_i32_m256i, set_splat_i32_m256i, set_splat_m256,
        shl_imm_u32_m256i, shuffle_av_f32_all_m256, store_unaligned_m256, sub_i32_m256i, sub_m256, zeroed_m256i,
    };
    // Segments past the tables (count - 1 breaks at most) are not ours.
    if breaks.len() >= REG_SEGMENTS || count == 0 {
        return 0;
    }
    let nb = breaks.len();
    let bv: [m256; REG_SEGMENTS] = std::array::from_fn(|k| set_splat_m256(breaks.get(k).copied().unwrap_or(0.0)));
    let top = set_splat_i32_m256i(count as i32 - 1);
    let half = |k: usize, h: usize| {
        let row: &[f32; 8] = regs[k][8 * h..8 * h + 8].try_into().unwrap_or(&[0.0; 8]);
        load_unaligned_m256(row)
    };
    let (lo, hi): ([m256; 9], [m256; 9]) = (std::array::from_fn(|k| half(k, 0)), std::array::from_fn(|k| half(k, 1)));
    let two = count > 8;
    let [r, g, b, a] = out;
    let (ss, _) = s.as_chunks::<8>();
    let (rs, _) = r.as_chunks_mut::<8>();
    let (gs, _) = g.as_chunks_mut::<8>();
    let (bs, _) = b.as_chunks_mut::<8>();
    let (as_, _) = a.as_chunks_mut::<8>();
    let mut done = 0;
    for ((((s, r), g), b), a) in ss.iter().zip(rs).zip(gs).zip(bs).zip(as_) {
        let s = load_unaligned_m256(s);
        // Each break at or below s adds one (its mask is -1).
        let mut i = zeroed_m256i();
        for b in &bv[..nb] {
            i = sub_i32_m256i(i, cast_to_m256i_from_m256(cmp_op_mask_m256::<{ cmp_op!(GreaterEqualOrdered) }>(s, *b)));
        }
        let i = min_i32_m256i(i, top);
        // The permutation reads an index's low three bits; bit 3, moved to
        // the sign, picks the upper register.
        let upper = cast_to_m256_from_m256i(shl_imm_u32_m256i::<28>(i));
        let at = |k: usize| {
            let x = shuffle_av_f32_all_m256(lo[k], i);
            if two {
                blend_varying_m256(x, shuffle_av_f32_all_m256(hi[k], i), upper)
            } else {
                x
            }
        };
        let d = sub_m256(s, at(8));
        let ch = |c: usize| fused_mul_add_m256(at(4 + c), d, at(c));
        store_unaligned_m256(r, ch(0));
        store_unaligned_m256(g, ch(1));
        store_unaligned_m256(b, ch(2));
        store_unaligned_m256(a, ch(3));
        done += 8;
    }
    done
}

/// Without AVX2 and FMA the portable loops do everything.
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma")))]
fn eval_in_registers(_: &SegmentRegs, _: usize, _: &[f32], _: &[f32], _: [&mut [f32]; 4]) -> usize {
    0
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

    #[test]
    fn segments_in_registers_give_the_scalar_evaluation_bit_for_bit() {
        for count in [1, 2, 7, 8, 9, 15, 16] {
            let mut regs = [[f32::NAN; REG_SEGMENTS]; 9];
            for (k, row) in regs.iter_mut().enumerate() {
                for (l, x) in row.iter_mut().enumerate().take(count) {
                    *x = ((k * 13 + l * 7) % 11) as f32 / 7.0 - 0.6;
                }
            }
            // count - 1 rising breaks in (-1, 1), one of them hit exactly.
            let breaks: Vec<f32> = (1..count).map(|k| (k as f32 / count as f32) * 1.8 - 0.9).collect();
            let len = 37;
            let mut s: Vec<f32> = (0..len).map(|i| (i as f32 * 0.37).sin()).collect();
            if let Some(&b) = breaks.first() {
                s[3] = b;
            }
            let mut ch = [vec![f32::NAN; len], vec![f32::NAN; len], vec![f32::NAN; len], vec![f32::NAN; len]];
            let [r, g, b, a] = &mut ch;
            let done = eval_in_registers(&regs, count, &breaks, &s, [r, g, b, a]);
            // Whole groups of eight where the target has AVX2 and FMA.
            assert!(done == 0 || done == len / 8 * 8, "{count} segments: did {done}");
            for i in 0..done {
                let k = breaks.iter().filter(|&&b| s[i] >= b).count();
                let d = s[i] - regs[8][k];
                for c in 0..4 {
                    let want = regs[4 + c][k].mul_add(d, regs[c][k]);
                    assert_eq!(ch[c][i].to_bits(), want.to_bits(), "{count} segments: value {i} channel {c}");
                }
            }
            assert!(ch[0][done..].iter().all(|x| x.is_nan()), "wrote past the whole groups");
        }
    }
}
