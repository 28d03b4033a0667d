//! A plain float64 evaluation of SPEC 3–6 for the axis views, one ray at a
//! time: slow, simple, and the yardstick the fast backends are tested
//! against where no conformance image exists (real volumes, random inputs).

use crate::correction::correct_cell_f64;
use crate::image::Image;
use crate::render::{Normalise, RenderError, RenderParams, ViewGeometry};
use crate::shading::{gradient_component_f64, shade_f64};
use crate::tf::TransferFunction;
use crate::volume::Volume;

/// Renders the whole image (the region is ignored) in f64.
pub fn render_f64(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Image, RenderError> {
    let (w, h) = p.validate(vol)?;
    let geo = ViewGeometry::new(p.view, vol.dims(), vol.spacing());
    let (lo, hi) = p.lo_hi(vol);
    let norm = Normalise { lo, hi };
    let n = p.oversample;
    let d = geo.depth.len;
    let val = |c: usize, r: usize, m: usize| vol.value_at(geo.voxel(c, r, m)) as f32 as f64;
    let s = |c: usize, r: usize, m: usize| norm.s_f64(val(c, r, m));
    let grad = |c: usize, r: usize, m: usize| -> [f64; 3] {
        let here = s(c, r, m);
        [
            gradient_component_f64(
                (c > 0).then(|| s(c - 1, r, m)),
                here,
                (c + 1 < w).then(|| s(c + 1, r, m)),
                geo.col.spacing,
            ),
            gradient_component_f64(
                (r > 0).then(|| s(c, r - 1, m)),
                here,
                (r + 1 < h).then(|| s(c, r + 1, m)),
                geo.row.spacing,
            ),
            gradient_component_f64(
                (m > 0).then(|| s(c, r, m - 1)),
                here,
                (m + 1 < d).then(|| s(c, r, m + 1)),
                geo.depth.spacing,
            ),
        ]
    };
    let mut img = Image::new(w, h);
    let mut alphas = vec![0.0f64; n];
    let mut cols = vec![[0.0f64; 3]; n];
    for r in 0..h {
        for c in 0..w {
            let (mut i, mut t) = ([0.0f64; 3], 1.0f64);
            'cells: for m in 0..d.saturating_sub(1) {
                let (v0, v1) = (val(c, r, m), val(c, r, m + 1));
                let (g0, g1) = if p.shading { (grad(c, r, m), grad(c, r, m + 1)) } else { ([0.0; 3], [0.0; 3]) };
                for j in 0..n {
                    let wj = j as f64 / n as f64;
                    let v = (1.0 - wj) * v0 + wj * v1;
                    let rgba = tf.eval(norm.s_f64(v));
                    alphas[j] = rgba[3];
                    let rgb = [rgba[0], rgba[1], rgba[2]];
                    cols[j] = if p.shading {
                        let g = [0, 1, 2].map(|k| (1.0 - wj) * g0[k] + wj * g1[k]);
                        shade_f64(rgb, g, [0.0, 0.0, 1.0], &p.phong)
                    } else {
                        rgb
                    };
                }
                correct_cell_f64(p.correction, &mut alphas, 1.0);
                for j in 0..n {
                    if p.ert && t < 1e-4 {
                        break 'cells;
                    }
                    for k in 0..3 {
                        i[k] += t * alphas[j] * cols[j][k];
                    }
                    t *= 1.0 - alphas[j];
                }
            }
            img.pixels[r * w + c] = [i[0] as f32, i[1] as f32, i[2] as f32, (1.0 - t) as f32];
        }
    }
    Ok(img)
}
