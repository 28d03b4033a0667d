//! The vectorised per-sample loops of the tile march: shading and
//! front-to-back composition over structure-of-arrays buffers.

use crate::render::ERT_THRESHOLD;
use crate::shading::{specular_cut, specular_power, Phong, FLAT_GRADIENT};

/// Blinn-Phong on every sample with the headlight along the unit vector
/// `l` (gradients in the same components as `l`): oblique views.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn shade_light(
    n: usize,
    rays: usize,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    l: [f32; 3],
    ph: &Phong,
    sr: &mut [f32],
    sg: &mut [f32],
    sb: &mut [f32],
) {
    let dot = move |_: usize, gx: f32, gy: f32, gz: f32| gx.mul_add(l[0], gy.mul_add(l[1], gz * l[2])).abs();
    shade_dot(n, rays, g0, g1, ph, sr, sg, sb, dot);
}

/// [`shade_light`] with each ray's own light and view direction
/// (`lights[c][i]`, component `c` of ray `i`'s unit vector): perspective.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn shade_lights(
    n: usize,
    rays: usize,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    lights: [&[f32]; 3],
    ph: &Phong,
    sr: &mut [f32],
    sg: &mut [f32],
    sb: &mut [f32],
) {
    let [lx, ly, lz] = lights.map(|l| &l[..rays]);
    let dot = move |i: usize, gx: f32, gy: f32, gz: f32| gx.mul_add(lx[i], gy.mul_add(ly[i], gz * lz[i])).abs();
    shade_dot(n, rays, g0, g1, ph, sr, sg, sb, dot);
}

/// Blinn-Phong on every sample with `dot(i, g)` = `|n·l|·|g|` of ray `i`,
/// the specular power specialised for the default shininess.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shade_dot(
    n: usize,
    rays: usize,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    sr: &mut [f32],
    sg: &mut [f32],
    sb: &mut [f32],
    dot: impl Fn(usize, f32, f32, f32) -> f32,
) {
    if ph.shininess == 20.0 {
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| specular_power(d, 20.0, specular_cut(20.0)), dot);
    } else {
        let (e, cut) = (ph.shininess, specular_cut(ph.shininess));
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| specular_power(d, e, cut), dot);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shade_with(
    n: usize,
    rays: usize,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    sr: &mut [f32],
    sg: &mut [f32],
    sb: &mut [f32],
    pow: impl Fn(f32) -> f32,
    dot: impl Fn(usize, f32, f32, f32) -> f32,
) {
    let flat = ph.ka + ph.kd;
    let (g0x, g0y, g0z) = (&g0[0][..rays], &g0[1][..rays], &g0[2][..rays]);
    let (g1x, g1y, g1z) = (&g1[0][..rays], &g1[1][..rays], &g1[2][..rays]);
    for j in 0..n {
        let w = j as f32 / n as f32;
        let o = j * rays;
        let (r, g, b) = (&mut sr[o..o + rays], &mut sg[o..o + rays], &mut sb[o..o + rays]);
        for i in 0..rays {
            let gx = w.mul_add(g1x[i] - g0x[i], g0x[i]);
            let gy = w.mul_add(g1y[i] - g0y[i], g0y[i]);
            let gz = w.mul_add(g1z[i] - g0z[i], g0z[i]);
            let len = (gx * gx + gy * gy + gz * gz).sqrt();
            let d = (dot(i, gx, gy, gz) / len).min(1.0);
            let (diff, spec) =
                if len < FLAT_GRADIENT { (flat, 0.0) } else { (ph.kd.mul_add(d, ph.ka), ph.ks * pow(d)) };
            r[i] = r[i].mul_add(diff, spec);
            g[i] = g[i].mul_add(diff, spec);
            b[i] = b[i].mul_add(diff, spec);
        }
    }
}

/// Shading, the CTF factor (where `p` is given) and front-to-back
/// composition of a cell's N samples (`samples`: R, G, B, A, each
/// sample-major) in one pass, over the rays of `spans` only (the others
/// take nothing from this cell): the same f32 operations in the same order
/// as scaling the opacities, [`shade`] and [`composite`] one after the
/// other, without writing the samples out three times in between.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn shade_composite(
    n: usize,
    rays: usize,
    spans: &[(usize, usize)],
    samples: [&[f32]; 4],
    p: Option<&[f32]>,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    ert: bool,
    acc: Accum,
    dg: &mut [Vec<f32>; 3],
) {
    let cell = Cell { n, rays, spans, samples, p, g0, g1 };
    let thr = if ert { ERT_THRESHOLD } else { 0.0 };
    let flat = ph.ka + ph.kd;
    // The headlight is the depth axis: |n·l| = |g_depth| / |g|.
    let dot = |_: f32, _: f32, gz: f32| gz.abs();
    let e = ph.shininess;
    // The power function is picked outside the loops: inside, a vectorised
    // loop would evaluate both and call powf for every sample.
    if e == 20.0 {
        let k = Light { ph: *ph, thr, flat, pow: |d| specular_power(d, 20.0, specular_cut(20.0)), dot };
        shade_cells(&cell, &k, acc, dg);
    } else {
        let cut = specular_cut(e);
        let k = Light { ph: *ph, thr, flat, pow: |d: f32| specular_power(d, e, cut), dot };
        shade_cells(&cell, &k, acc, dg);
    }
}

/// The cell's samples and gradients, as [`shade_composite`] takes them.
struct Cell<'a> {
    n: usize,
    rays: usize,
    spans: &'a [(usize, usize)],
    samples: [&'a [f32]; 4],
    p: Option<&'a [f32]>,
    g0: &'a [Vec<f32>; 3],
    g1: &'a [Vec<f32>; 3],
}

/// The shading constants and the two functions picked per frame.
struct Light<P, D> {
    ph: Phong,
    thr: f32,
    flat: f32,
    pow: P,
    dot: D,
}

#[inline(always)]
fn shade_cells<P: Fn(f32) -> f32, D: Fn(f32, f32, f32) -> f32>(
    c: &Cell,
    k: &Light<P, D>,
    acc: Accum,
    dg: &mut [Vec<f32>; 3],
) {
    let (n, rays) = (c.n, c.rays);
    let (g0x, g0y, g0z) = (&c.g0[0][..rays], &c.g0[1][..rays], &c.g0[2][..rays]);
    let (g1x, g1y, g1z) = (&c.g1[0][..rays], &c.g1[1][..rays], &c.g1[2][..rays]);
    let (ir, ig, ib, tt) = (&mut acc.ir[..rays], &mut acc.ig[..rays], &mut acc.ib[..rays], &mut acc.tt[..rays]);
    let [sr, sg, sb, sa] = c.samples;
    // The gradient's step between the faces, once per ray (the same value
    // the per-sample subtraction gives).
    let [dx, dy, dz] = dg;
    let (dx, dy, dz) = (&mut dx[..rays], &mut dy[..rays], &mut dz[..rays]);
    if n > 1 {
        for &(a, b) in c.spans {
            for i in a..b {
                (dx[i], dy[i], dz[i]) = (g1x[i] - g0x[i], g1y[i] - g0y[i], g1z[i] - g0z[i]);
            }
        }
    }
    for j in 0..n {
        let w = j as f32 / n as f32;
        let o = j * rays;
        for &(a, b) in c.spans {
            let (cr, cg, cb, ca) = (&sr[o + a..o + b], &sg[o + a..o + b], &sb[o + a..o + b], &sa[o + a..o + b]);
            let g0 = (&g0x[a..b], &g0y[a..b], &g0z[a..b]);
            let d = (&dx[a..b], &dy[a..b], &dz[a..b]);
            let (ir, ig, ib, tt) = (&mut ir[a..b], &mut ig[a..b], &mut ib[a..b], &mut tt[a..b]);
            // w = 0 at the cell's first sample: the lerp gives the face's
            // gradient itself.
            match (c.p, j == 0) {
                (Some(p), true) => {
                    shade_span::<true, true, _, _>(k, w, &p[a..b], ca, cr, cg, cb, g0, d, ir, ig, ib, tt)
                }
                (Some(p), false) => {
                    shade_span::<true, false, _, _>(k, w, &p[a..b], ca, cr, cg, cb, g0, d, ir, ig, ib, tt)
                }
                (None, true) => shade_span::<false, true, _, _>(k, w, ca, ca, cr, cg, cb, g0, d, ir, ig, ib, tt),
                (None, false) => shade_span::<false, false, _, _>(k, w, ca, ca, cr, cg, cb, g0, d, ir, ig, ib, tt),
            }
        }
    }
}

/// One sample of every ray of a span. Every slice is its own argument:
/// LLVM knows that references passed directly do not alias (not those
/// inside an array or struct), and vectorises the loop.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shade_span<const CTF: bool, const FIRST: bool, P: Fn(f32) -> f32, D: Fn(f32, f32, f32) -> f32>(
    k: &Light<P, D>,
    w: f32,
    p: &[f32],
    ca: &[f32],
    cr: &[f32],
    cg: &[f32],
    cb: &[f32],
    (g0x, g0y, g0z): (&[f32], &[f32], &[f32]),
    (dx, dy, dz): (&[f32], &[f32], &[f32]),
    ir: &mut [f32],
    ig: &mut [f32],
    ib: &mut [f32],
    tt: &mut [f32],
) {
    let m = tt.len();
    let (p, ca, cr, cg, cb) = (&p[..m], &ca[..m], &cr[..m], &cg[..m], &cb[..m]);
    let (g0x, g0y, g0z, dx, dy, dz) = (&g0x[..m], &g0y[..m], &g0z[..m], &dx[..m], &dy[..m], &dz[..m]);
    let (ir, ig, ib) = (&mut ir[..m], &mut ig[..m], &mut ib[..m]);
    let ph = &k.ph;
    for i in 0..m {
        let a = if CTF { (p[i] * ca[i]).clamp(0.0, 1.0) } else { ca[i] };
        let (gx, gy, gz) = if FIRST {
            (g0x[i], g0y[i], g0z[i])
        } else {
            (w.mul_add(dx[i], g0x[i]), w.mul_add(dy[i], g0y[i]), w.mul_add(dz[i], g0z[i]))
        };
        let len = (gx * gx + gy * gy + gz * gz).sqrt();
        let d = ((k.dot)(gx, gy, gz) / len).min(1.0);
        let (diff, spec) =
            if len < FLAT_GRADIENT { (k.flat, 0.0) } else { (ph.kd.mul_add(d, ph.ka), ph.ks * (k.pow)(d)) };
        let t = tt[i];
        // A stopped ray takes α' = 0, which leaves I and T bit for bit.
        let al = if t < k.thr { 0.0 } else { a };
        let wt = t * al;
        ir[i] = wt.mul_add(cr[i].mul_add(diff, spec), ir[i]);
        ig[i] = wt.mul_add(cg[i].mul_add(diff, spec), ig[i]);
        ib[i] = wt.mul_add(cb[i].mul_add(diff, spec), ib[i]);
        tt[i] = (-t).mul_add(al, t);
    }
}

/// The tile's accumulators: colour `I` per channel and transparency `T`.
pub(super) struct Accum<'a> {
    pub ir: &'a mut [f32],
    pub ig: &'a mut [f32],
    pub ib: &'a mut [f32],
    pub tt: &'a mut [f32],
}

/// Front-to-back composition of the cell's N samples, early ray
/// termination checked before every sample.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn composite(
    n: usize,
    rays: usize,
    ert: bool,
    sr: &[f32],
    sg: &[f32],
    sb: &[f32],
    sa: &[f32],
    ir: &mut [f32],
    ig: &mut [f32],
    ib: &mut [f32],
    tt: &mut [f32],
) {
    let thr = if ert { ERT_THRESHOLD } else { 0.0 };
    for j in 0..n {
        let o = j * rays;
        let (r, g, b, a) = (&sr[o..o + rays], &sg[o..o + rays], &sb[o..o + rays], &sa[o..o + rays]);
        let (ir, ig, ib, tt) = (&mut ir[..rays], &mut ig[..rays], &mut ib[..rays], &mut tt[..rays]);
        for i in 0..rays {
            let t = tt[i];
            // A stopped ray takes α' = 0, which leaves I and T bit for bit.
            let al = if t < thr { 0.0 } else { a[i] };
            let w = t * al;
            ir[i] = w.mul_add(r[i], ir[i]);
            ig[i] = w.mul_add(g[i], ig[i]);
            ib[i] = w.mul_add(b[i], ib[i]);
            // T - T·α' in one rounding (see composite_cells).
            tt[i] = (-t).mul_add(al, t);
        }
    }
}
