//! A plain float64 evaluation of SPEC 3–7, one ray at a time: slow,
//! simple, and the yardstick the fast backends are tested against where no
//! conformance image exists (real volumes, random inputs). Oblique rays are
//! evaluated from the camera in float64 (crossings, bilinear taps, lattice
//! gradients), apart from the fast renderers' float32 slice maps.

use crate::correction::correct_cell_f64;
use crate::image::Image;
use crate::render::camera::{prepare_general, SLICE_EPS};
use crate::render::{
    Backend, Frame, LatticePart, Normalise, Oblique, Region, RenderError, RenderParams, Setup, Stats, ViewGeometry,
};
use crate::shading::{gradient_component_f64, shade_f64};
use crate::tf::TransferFunction;
use crate::volume::Volume;

mod rays;

/// Renders the whole image (the region is ignored) in f64.
pub fn render_f64(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Image, RenderError> {
    let mut full = p.clone();
    full.region = None;
    render_f64_region(vol, tf, &full)
}

/// Renders `p.region` (or the whole image) in f64; oblique views evaluate
/// only the region's rays.
pub fn render_f64_region(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Image, RenderError> {
    render_f64_with_bounds(vol, tf, p, SLICE_EPS)
}

/// [`render_f64_region`] with an oblique crossing taken as inside its
/// slice within `eps` index units of it (SPEC 7's is [`SLICE_EPS`]): with
/// `eps` moved by ±1e-4, an image that does not change has no cell a hair
/// from being dropped or kept, so float32 renderers must agree on it
/// (SPEC 9). Axis views have no such bounds.
pub fn render_f64_with_bounds(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    eps: f64,
) -> Result<Image, RenderError> {
    let setup = prepare_general(vol, p)?;
    p.validate_setup(&setup)?;
    let w = setup.image_size().0;
    let region = p.region_in(&setup);
    match setup {
        Setup::Axis(geo) => {
            let full = axis_f64(vol, tf, p, &geo);
            let mut image = Image::new(region.width, region.height);
            for row in 0..region.height {
                let src = (region.y + row) * w + region.x;
                image.pixels[row * region.width..(row + 1) * region.width]
                    .copy_from_slice(&full.pixels[src..src + region.width]);
            }
            Ok(image)
        }
        Setup::Oblique(o) => Ok(oblique_f64(vol, tf, p, &o, p.oblique_part(vol, &o)?, region, eps)),
        Setup::Rays(r) => Ok(rays::rays_f64(vol, tf, p, &r, p.rays_part(vol, &r)?, region, eps)),
    }
}

/// One cell of a ray in f64 (SPEC 4–6): its N samples between the entry
/// and exit values and gradients, corrected with the cell length `l`,
/// shaded along `light` and composited.
struct Cell<'a> {
    tf: &'a TransferFunction,
    norm: Normalise,
    alphas: Vec<f64>,
    cols: Vec<[f64; 3]>,
    /// Per sample: kept by the cuts (SPEC 11); a removed one is transparent
    /// before the correction.
    kept: Vec<bool>,
}

impl<'a> Cell<'a> {
    fn new(tf: &'a TransferFunction, norm: Normalise, n: usize) -> Cell<'a> {
        Cell { tf, norm, alphas: vec![0.0; n], cols: vec![[0.0; 3]; n], kept: vec![true; n] }
    }

    /// Composites the cell from `(value, gradient)` at its entry and exit
    /// into `acc`, `t`; true when the ray terminated (ERT) inside it.
    #[allow(clippy::too_many_arguments)]
    fn composite(
        &mut self,
        p: &RenderParams,
        (v0, g0): (f64, [f64; 3]),
        (v1, g1): (f64, [f64; 3]),
        light: [f64; 3],
        l: f64,
        acc: &mut [f64; 3],
        t: &mut f64,
    ) -> bool {
        let n = self.alphas.len();
        for j in 0..n {
            let w = j as f64 / n as f64;
            // v0 + w·(v1 - v0), not (1 - w)·v0 + w·v1: equal ends give
            // exactly their value (which decides a `hi == lo` step).
            let rgba = self.tf.eval(self.norm.s_f64(lerp(v0, v1, w)));
            self.alphas[j] = if self.kept[j] { rgba[3] } else { 0.0 };
            let rgb = [rgba[0], rgba[1], rgba[2]];
            self.cols[j] = if p.shading {
                let g = [0, 1, 2].map(|c| lerp(g0[c], g1[c], w));
                shade_f64(rgb, g, light, &p.phong)
            } else {
                rgb
            };
        }
        correct_cell_f64(p.correction, &mut self.alphas, l);
        for j in 0..n {
            if p.ert && *t < 1e-4 {
                return true;
            }
            for (a, c) in acc.iter_mut().zip(self.cols[j]) {
                *a += *t * self.alphas[j] * c;
            }
            *t *= 1.0 - self.alphas[j];
        }
        false
    }
}

/// SPEC 3–6 along an axis.
fn axis_f64(vol: &Volume, tf: &TransferFunction, p: &RenderParams, geo: &ViewGeometry) -> Image {
    let (w, h) = geo.image_size();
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
    let mut cell = Cell::new(tf, norm, n);
    for r in 0..h {
        for c in 0..w {
            let (mut i, mut t) = ([0.0f64; 3], 1.0f64);
            let (c0, c1) = p.cell_range(d.saturating_sub(1));
            'cells: for m in c0..c1 {
                let (v0, v1) = (val(c, r, m), val(c, r, m + 1));
                let (g0, g1) = if p.shading { (grad(c, r, m), grad(c, r, m + 1)) } else { ([0.0; 3], [0.0; 3]) };
                if cell.composite(p, (v0, g0), (v1, g1), [0.0, 0.0, 1.0], 1.0, &mut i, &mut t) {
                    break 'cells;
                }
            }
            img.pixels[r * w + c] = [i[0] as f32, i[1] as f32, i[2] as f32, (1.0 - t) as f32];
        }
    }
    img
}

/// SPEC 7: per ray, the crossings of every slice, bilinear taps, samples
/// between consecutive slices, `L` and the light along `d`.
///
/// `vol` is the part `(plane0, cells)` of `o`'s lattice
/// ([`RenderParams::oblique_part`]): points are the whole lattice's (its
/// faces bound the gradients), read at their plane minus `plane0`.
fn oblique_f64(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    o: &Oblique,
    (plane0, (k0, k1)): LatticePart,
    region: Region,
    eps: f64,
) -> Image {
    let (lo, hi) = p.lo_hi(vol);
    let norm = Normalise { lo, hi };
    let lattice = Lattice { vol, o, norm, plane0, eps, shading: p.shading };
    let n = p.oversample;
    let resample = |m: usize, uv: (f64, f64)| lattice.resample(m, uv);
    let light = o.dir.to_array();
    let mut img = Image::new(region.width, region.height);
    let mut cell = Cell::new(tf, norm, n);
    for j in region.y..region.y + region.height {
        for i in region.x..region.x + region.width {
            let (mut acc, mut t) = ([0.0f64; 3], 1.0f64);
            'cells: for k in k0..k1 {
                let (m0, m1) = (o.plane(k), o.plane(k + 1));
                let (Some((b0, g0)), Some((b1, g1))) =
                    (resample(m0, o.crossing_f64(m0, i, j)), resample(m1, o.crossing_f64(m1, i, j)))
                else {
                    continue;
                };
                if cell.composite(p, (b0, g0), (b1, g1), light, o.l, &mut acc, &mut t) {
                    break 'cells;
                }
            }
            img.pixels[(j - region.y) * region.width + (i - region.x)] =
                [acc[0] as f32, acc[1] as f32, acc[2] as f32, (1.0 - t) as f32];
        }
    }
    img
}

/// The f64 lattice of a view: values, SPEC 5 gradients and the bilinear
/// resampling of a slice at a crossing.
///
/// `vol` is the part of `o`'s lattice from plane `plane0` along the
/// principal axis ([`RenderParams::oblique_part`]): points are the whole
/// lattice's (its faces bound the gradients), read at their plane minus
/// `plane0`.
struct Lattice<'a> {
    vol: &'a Volume,
    o: &'a Oblique,
    norm: Normalise,
    plane0: usize,
    /// How far off a slice a crossing still counts as on it.
    eps: f64,
    shading: bool,
}

impl Lattice<'_> {
    fn val(&self, mut q: [usize; 3]) -> f64 {
        q[self.o.axis] -= self.plane0;
        self.vol.value_at(self.vol.index(q[0], q[1], q[2])) as f32 as f64
    }

    fn s_at(&self, q: [usize; 3]) -> f64 {
        self.norm.s_f64(self.val(q))
    }

    fn grad(&self, q: [usize; 3]) -> [f64; 3] {
        let here = self.s_at(q);
        let (dims, sp) = (self.o.dims, self.vol.spacing());
        std::array::from_fn(|a| {
            let moved = |delta: isize| {
                let mut r = q;
                r[a] = (q[a] as isize + delta) as usize;
                self.s_at(r)
            };
            gradient_component_f64((q[a] > 0).then(|| moved(-1)), here, (q[a] + 1 < dims[a]).then(|| moved(1)), sp[a])
        })
    }

    /// Value and gradient at a crossing `(u, v)` of plane `m`, or `None`
    /// off the slice.
    fn resample(&self, m: usize, (u, v): (f64, f64)) -> Option<(f64, [f64; 3])> {
        // A crossing within 1e-9 of a lattice line is on it (the views
        // oracle's reading): `j·0.8 / 0.8` is `j` only up to an ulp, and a
        // weight of 1 - 1e-16 would put a sample a hair off a value the TF
        // may step at.
        let snap = |x: f64| if (x - x.round()).abs() <= 1e-9 { x.round() } else { x };
        let (u, v) = (snap(u), snap(v));
        let o = self.o;
        let (au, av) = o.plane_axes;
        let (nu, nv) = o.plane_dims();
        let eps = self.eps;
        let on = |x: f64, len: usize| x >= -eps && x <= (len - 1) as f64 + eps;
        if !(on(u, nu) && on(v, nv)) {
            return None;
        }
        let split = |x: f64, len: usize| {
            let x = x.clamp(0.0, (len - 1) as f64);
            let i0 = (x.floor() as usize).min(len.saturating_sub(2));
            (i0, (i0 + 1).min(len - 1), x - i0 as f64)
        };
        let (u0, u1, fu) = split(u, nu);
        let (v0, v1, fv) = split(v, nv);
        let at = |a: usize, b: usize| {
            let mut q = [0usize; 3];
            q[o.axis] = m;
            q[au] = a;
            q[av] = b;
            q
        };
        // Along u, then v, as lerps: four equal taps give exactly their
        // value.
        let taps = [at(u0, v0), at(u1, v0), at(u0, v1), at(u1, v1)];
        let bilinear = |x: [f64; 4]| lerp(lerp(x[0], x[1], fu), lerp(x[2], x[3], fu), fv);
        let value = bilinear(taps.map(|q| self.val(q)));
        let mut g = [0.0; 3];
        if self.shading {
            let gs = taps.map(|q| self.grad(q));
            for (c, gc) in g.iter_mut().enumerate() {
                *gc = bilinear(gs.map(|gq| gq[c]));
            }
        }
        Some((value, g))
    }
}

/// The f64 evaluation as a backend (`--backend reference`): slow, for
/// checking the fast backends and the suites themselves.
#[derive(Debug, Default)]
pub struct ReferenceBackend;

impl Backend for ReferenceBackend {
    fn name(&self) -> &str {
        "reference"
    }

    fn render(&mut self, vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Frame, RenderError> {
        let start = std::time::Instant::now();
        let setup = p.setup(vol)?;
        let (w, h) = setup.image_size();
        let image = render_f64_region(vol, tf, p)?;
        let region = p.region_in(&setup);
        let stats = Stats {
            seconds: start.elapsed().as_secs_f64(),
            samples: (setup.cells() * p.oversample * region.width * region.height) as u64,
            cells_skipped: 0,
            setup_seconds: 0.0,
        };
        Ok(Frame { image, region, full_width: w, full_height: h, stats, profile: None })
    }
}

/// `a + w·(b - a)`: exact at `w = 0` and where `a == b`.
fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + w * (b - a)
}
