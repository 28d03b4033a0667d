//! The axis march's cells: their N samples classified (through the exact
//! tables or the TF's segments), corrected (classic baked into the table,
//! CTF solved per cell) and composited, or looked up whole in the cell
//! table.

use super::{Classifier, TileJob};
use crate::correction::{classic_fast, ctf_cell_factor_f32, ctf_p_f32_batch, Correction, NEWTON_LANES as LANES};
use crate::cpu::gather::gather_rgba;
use crate::cpu::kernels::Accum;
use crate::cpu::scratch::CtfScratch;
use crate::render::ERT_THRESHOLD;
use crate::tables::{CellTable, IntTable};

/// Every ray's N samples classified through the table, sample-major into
/// the four channel arrays: the indices in a vectorised pass, then the
/// gather ([`gather_rgba`]) of the rays in `spans`. (`min` never changes
/// an index.)
#[allow(clippy::too_many_arguments)]
pub(super) fn classify_soa(
    table: &IntTable,
    n: usize,
    v0i: &[i32],
    v1i: &[i32],
    rays: usize,
    spans: &[(usize, usize)],
    qi: &mut [u32],
    out: [&mut [f32]; 4],
) {
    let tab = &table.rgba[..];
    let last = tab.len().saturating_sub(1) as u32;
    let qi = &mut qi[..rays];
    let [sr, sg, sb, sa] = out;
    for j in 0..n {
        let (wa, wb) = ((n - j) as i32, j as i32);
        for ((q, &x0), &x1) in qi.iter_mut().zip(&v0i[..rays]).zip(&v1i[..rays]) {
            *q = ((wa * x0 + wb * x1 - table.qmin) as u32).min(last);
        }
        let o = j * rays;
        for &(a, b) in spans {
            let r = o + a..o + b;
            gather_rgba(tab, &qi[a..b], [&mut sr[r.clone()], &mut sg[r.clone()], &mut sb[r.clone()], &mut sa[r]]);
        }
    }
}

impl<'a> TileJob<'a> {
    /// Composites one pre-composited cell per ray. Where early ray
    /// termination falls inside the cell, that ray's cell is composited
    /// sample by sample instead, so termination is still checked before
    /// every sample (SPEC 6).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn composite_cells(
        &self,
        cells: &CellTable,
        v0i: &[i32],
        v1i: &[i32],
        acc: Accum,
        cross: &mut [bool],
        qi: &mut [u32],
        gathered: [&mut [f32]; 4],
    ) {
        let Accum { ir, ig, ib, tt } = acc;
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        let table = &cells.rgba[..];
        let last = table.len().saturating_sub(1) as u32;
        let smin = self.smin;
        // The index's weights of (v0, v1): (span, 1), or (1, 0) at N = 1.
        let (ka, kb) = if cells.by_entry { (1, 0) } else { (self.span as i32, 1) };
        let rays = tt.len();
        let (v0i, v1i, ir, ig, ib) = (&v0i[..rays], &v1i[..rays], &mut ir[..rays], &mut ig[..rays], &mut ib[..rays]);
        let cross = &mut cross[..rays];
        // Gather first (the cells' entries into four channel arrays), then
        // composite branch-free so that loop vectorises; rays whose
        // termination falls inside this cell are marked and composited
        // sample by sample after.
        let qi = &mut qi[..rays];
        for ((q, &a), &b) in qi.iter_mut().zip(v0i).zip(v1i) {
            // `min` never changes k (values lie in the table's range).
            *q = (((a - smin) * ka + (b - smin) * kb) as u32).min(last);
        }
        let [cr, cg, cb, ca] = gathered;
        let (cr, cg, cb, ca) = (&mut cr[..rays], &mut cg[..rays], &mut cb[..rays], &mut ca[..rays]);
        gather_rgba(table, qi, [&mut *cr, &mut *cg, &mut *cb, &mut *ca]);
        let (cr, cg, cb, ca, tt) = (&cr[..rays], &cg[..rays], &cb[..rays], &ca[..rays], &mut tt[..rays]);
        let mut any_cross = false;
        for i in 0..rays {
            let t = tt[i];
            // T - T·a in one rounding: repeated (1 - a) roundings of equal
            // cells would otherwise bias T.
            let after = (-t).mul_add(ca[i], t);
            let live = t >= thr;
            let crosses = live & (after < thr);
            let update = live & !crosses;
            cross[i] = crosses;
            any_cross |= crosses;
            // t·1 or t·0 (+0: t is finite and non-negative), not a
            // select: LLVM split a select here into two predicated FMAs
            // with masked loads and stores, whose store-to-load forwarding
            // stalled the loop (38 % of its time on one FMA).
            let w = t * f32::from(u8::from(update));
            ir[i] = w.mul_add(cr[i], ir[i]);
            ig[i] = w.mul_add(cg[i], ig[i]);
            ib[i] = w.mul_add(cb[i], ib[i]);
            tt[i] = if update { after } else { t };
        }
        if any_cross {
            for i in (0..rays).filter(|&i| cross[i]) {
                let mut px = [ir[i], ig[i], ib[i], tt[i]];
                self.samples_of_cell(v0i[i], v1i[i], thr, &mut px);
                [ir[i], ig[i], ib[i], tt[i]] = px;
            }
        }
    }

    /// One ray's cell sample by sample (`px` = I and T), with termination
    /// checked before every sample.
    fn samples_of_cell(&self, v0: i32, v1: i32, thr: f32, px: &mut [f32; 4]) {
        let Classifier::Cells { table, pairs, .. } = &self.classifier else {
            return;
        };
        let n = self.n;
        let q = |j: usize| ((n - j) as i32 * v0 + j as i32 * v1 - table.qmin) as usize;
        let p = if self.mode.is_ctf() && n > 1 {
            match pairs {
                Some(tab) => tab[(v0 - self.smin) as usize * self.span + (v1 - self.smin) as usize],
                None => {
                    let cell: Vec<f32> = (0..n).map(|j| table.rgba[q(j)][3]).collect();
                    if cell[0] <= 0.0 {
                        0.0
                    } else {
                        ctf_cell_factor_f32(self.mode, &cell)
                    }
                }
            }
        } else {
            1.0
        };
        for j in 0..n {
            if px[3] < thr {
                break;
            }
            let c = table.rgba[q(j)];
            let a = if p == 1.0 { c[3] } else { (p * c[3]).clamp(0.0, 1.0) };
            let w = px[3] * a;
            px[0] = w.mul_add(c[0], px[0]);
            px[1] = w.mul_add(c[1], px[1]);
            px[2] = w.mul_add(c[2], px[2]);
            px[3] = (-px[3]).mul_add(a, px[3]);
        }
    }

    /// Classifies the N samples of every ray of the cell.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn classify(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        v0f: &[f32],
        v1f: &[f32],
        rays: usize,
        sr: &mut [f32],
        sg: &mut [f32],
        sb: &mut [f32],
        sa: &mut [f32],
        fs: &mut [f32],
        fidx: &mut [u32],
    ) {
        let n = self.n;
        match &self.classifier {
            Classifier::Table { table, .. } => {
                classify_soa(table, n, v0i, v1i, rays, &[(0, rays)], fidx, [sr, sg, sb, sa])
            }
            Classifier::Cells { .. } => unreachable!("cells are composited whole"),
            Classifier::Float { seg } => {
                seg.classify(
                    &self.map,
                    n,
                    &v0f[..rays],
                    &v1f[..rays],
                    &mut fs[..rays],
                    &mut fidx[..rays],
                    [sr, sg, sb, sa],
                );
                if self.mode == Correction::Classic && n > 1 {
                    let e = 1.0 / n as f32;
                    for x in sa[..n * rays].iter_mut() {
                        *x = classic_fast(*x, e);
                    }
                }
            }
        }
    }

    /// Scales every ray's N opacities by its CTF factor.
    pub(super) fn ctf(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        rays: usize,
        sa: &mut [f32],
        p: &mut [f32],
        scratch: &mut CtfScratch,
    ) {
        self.ctf_factors(v0i, v1i, rays, &[(0, rays)], sa, p, scratch);
        let p = &p[..rays];
        for j in 0..self.n {
            let a = &mut sa[j * rays..(j + 1) * rays];
            for i in 0..rays {
                a[i] = (p[i] * a[i]).clamp(0.0, 1.0);
            }
        }
    }

    /// Every ray's CTF factor from its cell's N opacities `sa`
    /// (sample-major; only the entry samples' are read with a pair table).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn ctf_factors(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        rays: usize,
        spans: &[(usize, usize)],
        sa: &[f32],
        p: &mut [f32],
        scratch: &mut CtfScratch,
    ) {
        let n = self.n;
        let p = &mut p[..rays];
        match &self.classifier {
            Classifier::Table { pairs: Some(tab), .. } => {
                let tab = &tab[..];
                let last = tab.len().saturating_sub(1);
                let (smin, span) = (self.smin, self.span as i32);
                for &(a, b) in spans {
                    let (x0, x1, p) = (&v0i[a..b], &v1i[a..b], &mut p[a..b]);
                    for ((p, &x0), &x1) in p.iter_mut().zip(x0).zip(x1) {
                        // `min` never changes the index; it drops the check.
                        *p = tab[(((x0 - smin) * span + (x1 - smin)) as usize).min(last)];
                    }
                }
            }
            _ if self.mode == Correction::Ctf => {
                // Only the cells whose entry sample is visible are solved
                // (the rest get p = 0 below), packed, and padded with
                // copies of the first to whole groups of the solve's lanes
                // (a partial group goes one cell at a time). Each cell's
                // solve is its own lane's arithmetic, so packing never
                // changes a bit.
                let CtfScratch { solve, alphas, cells, p: packed } = scratch;
                // Branch-free: each ray's index is written, and kept where
                // its entry sample is visible (which rays are is data, and
                // a branch on it mispredicted half the time).
                cells.resize(rays, 0);
                let mut k = 0;
                for &(a, b) in spans {
                    for (i, &a0) in sa.iter().enumerate().take(b).skip(a) {
                        cells[k] = i as u32;
                        k += usize::from(a0 > 0.0);
                    }
                }
                cells.truncate(k);
                if k == rays {
                    ctf_p_f32_batch(&sa[..n * rays], n, 1.0, p, solve);
                } else if k > 0 {
                    let kp = k.next_multiple_of(LANES);
                    for j in 0..n {
                        let (from, to) = (&sa[j * rays..(j + 1) * rays], &mut alphas[j * kp..(j + 1) * kp]);
                        for (o, &i) in to.iter_mut().zip(cells.iter()) {
                            *o = from[i as usize];
                        }
                        let first = to[0];
                        to[k..].fill(first);
                    }
                    ctf_p_f32_batch(&alphas[..n * kp], n, 1.0, &mut packed[..kp], solve);
                    for (&i, &v) in cells.iter().zip(packed.iter()) {
                        p[i as usize] = v;
                    }
                }
            }
            _ => {
                let mut cell = vec![0.0f32; n];
                for &(a, b) in spans {
                    for i in a..b {
                        for j in 0..n {
                            cell[j] = sa[j * rays + i];
                        }
                        p[i] = ctf_cell_factor_f32(self.mode, &cell);
                    }
                }
            }
        }
        for &(a, b) in spans {
            // A transparent entry sample: p = 0 (SPEC 4). Branch-free, so
            // the loop vectorises.
            for (p, &a0) in p[a..b].iter_mut().zip(&sa[a..b]) {
                *p = if a0 <= 0.0 { 0.0 } else { *p };
            }
        }
    }
}
