//! SPEC 10–12 in float64, one ray at a time: each ray's crossings straight
//! from its origin and direction, the cuts tested at every sample's
//! position, and the projection modes.

use super::{lerp, Cell, Lattice};
use crate::image::Image;
use crate::render::rays::{IndexCuts, RaySetup};
use crate::render::{Blend, LatticePart, Normalise, Region, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use glam::DVec3;

/// True when the index-space point `q` survives the cuts (SPEC 11).
fn kept(cuts: &IndexCuts, q: DVec3) -> bool {
    let in_box = cuts.crop.is_none_or(|b| (0..3).all(|a| q[a] >= b[a][0] && q[a] <= b[a][1]));
    in_box && cuts.planes.iter().all(|(n, off)| DVec3::from_array(*n).dot(q) - off >= 0.0)
}

/// Renders `region` of the per-ray view `r`; `vol` is the part `(plane0,
/// cells)` of its lattice ([`RenderParams::rays_part`]): the cells between
/// lattice planes `c` and `c + 1` for `c` in `cells`.
pub(super) fn rays_f64(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    r: &RaySetup,
    (plane0, (c0, c1)): LatticePart,
    region: Region,
    eps: f64,
) -> Image {
    let (lo, hi) = p.lo_hi(vol);
    let norm = Normalise { lo, hi };
    let o = &r.o;
    let lattice = Lattice { vol, o, norm, plane0, eps, shading: p.shading && r.blend == Blend::Composite };
    let n = p.oversample;
    let s = DVec3::from_array(o.spacing);
    let a = o.axis;
    let (au, av) = o.plane_axes;
    let mut img = Image::new(region.width, region.height);
    let mut cell = Cell::new(tf, norm, n);
    for j in region.y..region.y + region.height {
        for i in region.x..region.x + region.width {
            let plan = r.plan(i, j);
            let dir = r.direction(i, j);
            let origin = r.pinhole.map_or_else(|| o.ray_point(i, j), |ph| ph.eye);
            // The crossing of plane m, index units, from the ray itself.
            let cross = |m: usize| (origin + (m as f64 * s[a] - origin[a]) / dir[a] * dir) / s;
            let (mut acc, mut t) = ([0.0f64; 3], 1.0f64);
            let (mut best, mut sum, mut count) = (None::<f64>, 0.0f64, 0usize);
            'cells: for k in 0..plan.cells {
                let (m0, m1) = (plan.plane(k), plan.plane(k + 1));
                if !(c0..c1).contains(&m0.min(m1)) {
                    continue;
                }
                let (q0, q1) = (cross(m0), cross(m1));
                let (Some((b0, g0)), Some((b1, g1))) =
                    (lattice.resample(m0, (q0[au], q0[av])), lattice.resample(m1, (q1[au], q1[av])))
                else {
                    continue;
                };
                for jj in 0..n {
                    let w = jj as f64 / n as f64;
                    cell.kept[jj] = r.cuts.is_empty() || kept(&r.cuts, q0 + w * (q1 - q0));
                }
                if r.blend == Blend::Composite {
                    if cell.composite(p, (b0, g0), (b1, g1), dir.to_array(), plan.l, &mut acc, &mut t) {
                        break 'cells;
                    }
                    continue;
                }
                for jj in (0..n).filter(|&jj| cell.kept[jj]) {
                    let v = norm.s_f64(lerp(b0, b1, jj as f64 / n as f64));
                    sum += v;
                    count += 1;
                    best = Some(match (best, r.blend) {
                        (None, _) => v,
                        (Some(b), Blend::Minip) => b.min(v),
                        (Some(b), _) => b.max(v),
                    });
                }
            }
            let px = &mut img.pixels[(j - region.y) * region.width + (i - region.x)];
            *px = match r.blend {
                Blend::Composite => [acc[0] as f32, acc[1] as f32, acc[2] as f32, (1.0 - t) as f32],
                Blend::Average if p.partial => [sum as f32, count as f32, 0.0, 0.0],
                _ if p.partial => [best.unwrap_or(0.0) as f32, count as f32, 0.0, 0.0],
                _ if count == 0 => [0.0; 4],
                blend => {
                    let v = if blend == Blend::Average { sum / count as f64 } else { best.unwrap_or(0.0) };
                    let c = tf.eval(v);
                    // Stored as I with T = 1 - a: over the background it is
                    // a·rgb + (1 - a)·background (SPEC 12).
                    [(c[3] * c[0]) as f32, (c[3] * c[1]) as f32, (c[3] * c[2]) as f32, c[3] as f32]
                }
            };
        }
    }
    img
}
