//! The vectorised per-sample loops of the tile march: shading and
//! front-to-back composition over structure-of-arrays buffers.

use crate::render::ERT_THRESHOLD;
use crate::shading::{pow_shininess, Phong, FLAT_GRADIENT};

/// Blinn-Phong on every sample, gradients interpolated between the faces.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn shade(
    n: usize,
    rays: usize,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    sr: &mut [f32],
    sg: &mut [f32],
    sb: &mut [f32],
) {
    // Pick the power function outside the loop: inside, a vectorised loop
    // would evaluate both branches and call powf for every sample.
    // The headlight is the depth axis: |n·l| = |g_depth| / |g|.
    let dot = |_: f32, _: f32, gz: f32| gz.abs();
    if ph.shininess == 20.0 {
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| pow_shininess(d, 20.0), dot);
    } else {
        let e = ph.shininess;
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| d.powf(e), dot);
    }
}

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
    let dot = move |gx: f32, gy: f32, gz: f32| gx.mul_add(l[0], gy.mul_add(l[1], gz * l[2])).abs();
    if ph.shininess == 20.0 {
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| pow_shininess(d, 20.0), dot);
    } else {
        let e = ph.shininess;
        shade_with(n, rays, g0, g1, ph, sr, sg, sb, |d| d.powf(e), dot);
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
    dot: impl Fn(f32, f32, f32) -> f32,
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
            let d = (dot(gx, gy, gz) / len).min(1.0);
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
/// sample-major) in one pass: the same f32 operations in the same order
/// as scaling the opacities, [`shade`] and [`composite`] one after the
/// other, without writing the samples out three times in between.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn shade_composite(
    n: usize,
    rays: usize,
    samples: [&[f32]; 4],
    p: Option<&[f32]>,
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    ert: bool,
    acc: Accum,
    dg: &mut [Vec<f32>; 3],
) {
    // The headlight is the depth axis: |n·l| = |g_depth| / |g|.
    let dot = |_: f32, _: f32, gz: f32| gz.abs();
    let e = ph.shininess;
    match (p, e == 20.0) {
        (Some(p), true) => {
            shade_composite_with(n, rays, samples, p, g0, g1, ph, ert, acc, dg, |d| pow_shininess(d, 20.0), dot, true)
        }
        (Some(p), false) => {
            shade_composite_with(n, rays, samples, p, g0, g1, ph, ert, acc, dg, |d| d.powf(e), dot, true)
        }
        (None, true) => shade_composite_with(
            n,
            rays,
            samples,
            &[],
            g0,
            g1,
            ph,
            ert,
            acc,
            dg,
            |d| pow_shininess(d, 20.0),
            dot,
            false,
        ),
        (None, false) => {
            shade_composite_with(n, rays, samples, &[], g0, g1, ph, ert, acc, dg, |d| d.powf(e), dot, false)
        }
    }
}

/// The tile's accumulators: colour `I` per channel and transparency `T`.
pub(super) struct Accum<'a> {
    pub ir: &'a mut [f32],
    pub ig: &'a mut [f32],
    pub ib: &'a mut [f32],
    pub tt: &'a mut [f32],
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shade_composite_with(
    n: usize,
    rays: usize,
    samples: [&[f32]; 4],
    p: &[f32],
    g0: &[Vec<f32>; 3],
    g1: &[Vec<f32>; 3],
    ph: &Phong,
    ert: bool,
    acc: Accum,
    dg: &mut [Vec<f32>; 3],
    pow: impl Fn(f32) -> f32,
    dot: impl Fn(f32, f32, f32) -> f32,
    ctf: bool,
) {
    let thr = if ert { ERT_THRESHOLD } else { 0.0 };
    let flat = ph.ka + ph.kd;
    let (g0x, g0y, g0z) = (&g0[0][..rays], &g0[1][..rays], &g0[2][..rays]);
    let (g1x, g1y, g1z) = (&g1[0][..rays], &g1[1][..rays], &g1[2][..rays]);
    let (ir, ig, ib, tt) = (&mut acc.ir[..rays], &mut acc.ig[..rays], &mut acc.ib[..rays], &mut acc.tt[..rays]);
    let p = if ctf { &p[..rays] } else { p };
    let [sr, sg, sb, sa] = samples;
    // The gradient's step between the faces, once per ray (the same value
    // the per-sample subtraction gives).
    let [dx, dy, dz] = dg;
    let (dx, dy, dz) = (&mut dx[..rays], &mut dy[..rays], &mut dz[..rays]);
    if n > 1 {
        for i in 0..rays {
            (dx[i], dy[i], dz[i]) = (g1x[i] - g0x[i], g1y[i] - g0y[i], g1z[i] - g0z[i]);
        }
    }
    for j in 0..n {
        let w = j as f32 / n as f32;
        let o = j * rays;
        let (cr, cg, cb, ca) = (&sr[o..o + rays], &sg[o..o + rays], &sb[o..o + rays], &sa[o..o + rays]);
        // One sample of ray i (a macro, not a closure: the loops keep
        // their slices' no-alias facts and vectorise).
        macro_rules! sample {
            ($i:expr, $gx:expr, $gy:expr, $gz:expr) => {{
                let i = $i;
                let (gx, gy, gz) = ($gx, $gy, $gz);
                let a = if ctf { (p[i] * ca[i]).clamp(0.0, 1.0) } else { ca[i] };
                let len = (gx * gx + gy * gy + gz * gz).sqrt();
                let d = (dot(gx, gy, gz) / len).min(1.0);
                let (diff, spec) =
                    if len < FLAT_GRADIENT { (flat, 0.0) } else { (ph.kd.mul_add(d, ph.ka), ph.ks * pow(d)) };
                let t = tt[i];
                // A stopped ray takes α' = 0, which leaves I and T bit for bit.
                let al = if t < thr { 0.0 } else { a };
                let wt = t * al;
                ir[i] = wt.mul_add(cr[i].mul_add(diff, spec), ir[i]);
                ig[i] = wt.mul_add(cg[i].mul_add(diff, spec), ig[i]);
                ib[i] = wt.mul_add(cb[i].mul_add(diff, spec), ib[i]);
                tt[i] = (-t).mul_add(al, t);
            }};
        }
        if j == 0 {
            // w = 0: the lerp gives the face's gradient itself.
            for i in 0..rays {
                sample!(i, g0x[i], g0y[i], g0z[i]);
            }
        } else {
            for i in 0..rays {
                sample!(i, w.mul_add(dx[i], g0x[i]), w.mul_add(dy[i], g0y[i]), w.mul_add(dz[i], g0z[i]));
            }
        }
    }
}

/// Front-to-back composition of the cell's N samples, early ray
/// termination checked before every sample.
#[allow(clippy::too_many_arguments)]
#[inline]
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
