//! Random small scenes for the differential tests (tests/random.rs, and
//! CPU against Vulkan in tests/vulkan.rs): a volume of any stored type and
//! content, a TF, a camera and settings, all drawn from one seed so that a
//! failing case reproduces by its number.

use ocray::correction::Correction;
use ocray::reference::render_f64_with_bounds;
use ocray::render::camera::SLICE_EPS;
use ocray::render::{Camera, Region, RenderParams, View, ViewSpec, ERT_THRESHOLD};
use ocray::shading::Phong;
use ocray::tf::{ControlPoint, TransferFunction};
use ocray::volume::{Scaling, Volume, Voxels};

/// The scenes are well conditioned for float32, as SPEC 9's absolute
/// tolerances presume: the window's ends are at most `WELL` times its width
/// from 0 (an f32 value interpolated among raw values of magnitude `|v|`
/// carries an error of a few `2^-24·|v|`, which normalising divides by the
/// width and a TF's slope multiplies)...
pub const WELL: f64 = 2.0;

/// ... and TF points at least this far apart in `s` (slopes up to 25).
pub const MIN_TF_GAP: f64 = 0.04;

/// SplitMix64: small, and good enough to spread test cases.
pub struct Rng(u64);

impl Rng {
    /// The generator of case `i` of `seed`.
    pub fn new(seed: u64, i: usize) -> Rng {
        let mut r = Rng(seed ^ (i as u64).wrapping_mul(0xA24B_AED4_963E_E407));
        r.next();
        r
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next() % (hi - lo + 1) as u64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// One of `items`.
    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.int(0, items.len() - 1)]
    }
}

/// One random scene.
pub struct Case {
    /// The volume.
    pub vol: Volume,
    /// The transfer function.
    pub tf: TransferFunction,
    /// Every setting, the view and region included.
    pub params: RenderParams,
}

impl Case {
    /// What the case is, for failure messages.
    pub fn describe(&self) -> String {
        let p = &self.params;
        format!(
            "{:?} {} spacing {:?} scaling {:?}, {} TF points, N={} {} shading {} ert {} skipping {} threads {:?}, \
             window {:?}..{:?}, region {:?}, cells {:?}, view {:?}",
            self.vol.dims(),
            self.vol.dtype(),
            self.vol.spacing(),
            self.vol.scaling().map(|s| (s.slope, s.inter)),
            self.tf.points().len(),
            p.oversample,
            p.correction,
            p.shading,
            p.ert,
            p.skipping,
            p.threads,
            p.lo,
            p.hi,
            p.region,
            p.cells,
            p.view
        )
    }

    /// SPEC 9's tolerance against the f64 reference, and between backends:
    /// 1e-5 (2e-5 for CTF against f64), plus `1e-4 · max|C|` with early ray
    /// termination (a float32 and a float64 ray may stop a sample apart).
    pub fn tolerance(&self) -> f32 {
        let p = &self.params;
        let base = if p.correction == Correction::Ctf { 2e-5 } else { 1e-5 };
        if !p.ert {
            return base;
        }
        let rgb = self.tf.points().iter().flat_map(|c| c.rgba[..3].iter().copied()).fold(0.0, f64::max) as f32;
        let ph = p.phong;
        let c = if p.shading { rgb * (ph.ka + ph.kd) + ph.ks } else { rgb };
        base + ERT_THRESHOLD * c.max(1.0)
    }
}

/// The seed and the case numbers to run: `OCRAY_RANDOM_SEED`,
/// `OCRAY_RANDOM_CASES` (default `default_cases`), or `OCRAY_RANDOM_CASE`
/// alone.
pub fn schedule(default_cases: usize) -> (u64, Vec<usize>) {
    let var = |k: &str| std::env::var(k).ok().map(|v| v.parse::<u64>().unwrap_or_else(|_| panic!("{k}={v}")));
    let seed = var("OCRAY_RANDOM_SEED").unwrap_or(20_261_217);
    if let Some(i) = var("OCRAY_RANDOM_CASE") {
        return (seed, vec![i as usize]);
    }
    let n = var("OCRAY_RANDOM_CASES").map_or(default_cases, |n| n as usize);
    (seed, (0..n).collect())
}

/// Case `i` of `seed`.
pub fn case(seed: u64, i: usize) -> Case {
    let mut r = Rng::new(seed, i);
    let vol = volume(&mut r);
    let tf = transfer_function(&mut r);
    let params = params(&mut r, &vol);
    Case { vol, tf, params }
}

/// A volume of 1–12 voxels a side (an axis of length 1 included), of any
/// stored type, with blobs, noise and flat, empty stretches, sometimes
/// scaled and anisotropic.
fn volume(r: &mut Rng) -> Volume {
    let mut dims = [0; 3];
    for d in dims.iter_mut() {
        *d = if r.chance(0.06) { 1 } else { r.int(2, 12) };
    }
    // At least two cells' worth somewhere, or most views see nothing.
    if dims.iter().filter(|&&d| d > 1).count() < 2 {
        dims[r.int(0, 2)] = r.int(3, 9);
    }
    let spacing = if r.chance(0.4) {
        [1.0; 3]
    } else if r.chance(0.8) {
        [r.range(0.5, 2.0), r.range(0.5, 2.0), r.range(0.5, 2.0)]
    } else {
        // Strongly anisotropic, as thick-slice scans are.
        [r.range(0.2, 5.0), r.range(0.2, 5.0), r.range(0.2, 5.0)]
    };
    let len = dims.iter().product::<usize>();
    // A field in [0, 1]: a blob or two, noise, and a flat region of 0.
    let centres: Vec<[f64; 4]> = (0..r.int(1, 3))
        .map(|_| [r.unit() * dims[0] as f64, r.unit() * dims[1] as f64, r.unit() * dims[2] as f64, r.range(1.5, 6.0)])
        .collect();
    let (noise, flat_below) = (r.range(0.0, 0.4), if r.chance(0.5) { r.range(0.0, 0.5) } else { -1.0 });
    let mut field = Vec::with_capacity(len);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let blob = centres
                    .iter()
                    .map(|c| {
                        let d2 = (x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2) + (z as f64 - c[2]).powi(2);
                        (-d2 / (c[3] * c[3])).exp()
                    })
                    .fold(0.0, f64::max);
                let v = ((1.0 - noise) * blob + noise * r.unit()).clamp(0.0, 1.0);
                field.push(if (x as f64) < flat_below * dims[0] as f64 { 0.0 } else { v });
            }
        }
    }
    let kind = r.int(0, 5);
    let voxels = match kind {
        0 | 1 => Voxels::U8(field.iter().map(|&v| (v * 255.0).round() as u8).collect()),
        // A small u16 range (the cell table's), then a wide one.
        2 => {
            let top = r.pick(&[300.0, 4095.0, 65535.0]);
            Voxels::U16(field.iter().map(|&v| (v * top).round() as u16).collect())
        }
        3 => {
            let (lo, hi) = r.pick(&[(-1024.0, 3071.0), (-100.0, 100.0), (-32768.0, 32767.0)]);
            Voxels::I16(field.iter().map(|&v| (lo + v * (hi - lo)).round() as i16).collect())
        }
        _ => {
            let b = r.range(0.1, 100.0);
            let a = r.range(-b, b);
            Voxels::F32(field.iter().map(|&v| (a + b * v) as f32).collect())
        }
    };
    let vol = Volume::new(dims, spacing, voxels).expect("a valid random volume");
    if kind <= 3 && r.chance(0.25) {
        // An intercept within the stored range's span (see `WELL`).
        let slope = r.pick(&[0.5f32, 2.0, 1.0, 0.013]);
        let (lo, hi) = vol.stored_range();
        let inter = -(slope as f64 * (lo as f64 + r.unit() * (hi - lo) as f64)) as f32;
        return vol.with_scaling(Some(Scaling { slope, inter }));
    }
    vol
}

/// A TF of 1–6 points at least [`MIN_TF_GAP`] apart (a step would make
/// f32 and f64 see different sides of it), often with a transparent
/// stretch.
fn transfer_function(r: &mut Rng) -> TransferFunction {
    let n = r.int(1, 6);
    let mut s: Vec<f64> = (0..n).map(|_| r.unit()).collect();
    s.sort_by(f64::total_cmp);
    s.dedup_by(|a, b| (*a - *b).abs() < MIN_TF_GAP);
    let points = s
        .into_iter()
        .map(|s| {
            let u = r.unit();
            let a = if r.chance(0.3) { 0.0 } else { r.pick(&[u, u * 0.1, 1.0 - u * 0.05]) };
            ControlPoint { s, rgba: [r.unit(), r.unit(), r.unit(), a] }
        })
        .collect();
    TransferFunction::from_points(points).expect("a valid random TF")
}

/// Settings and a view: an axis view or a camera with any of its options.
fn params(r: &mut Rng, vol: &Volume) -> RenderParams {
    let view = if r.chance(0.3) {
        ViewSpec::Axis(r.pick(&View::ALL))
    } else {
        let mut dir = [r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)];
        // Directions in a coordinate plane, as users type them.
        if r.chance(0.25) {
            dir[r.int(0, 2)] = 0.0;
        }
        if dir.iter().all(|&d| d.abs() < 0.05) {
            dir[2] = 1.0;
        }
        let up = r.chance(0.3).then(|| loop {
            let u = [r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)];
            let c = [dir[1] * u[2] - dir[2] * u[1], dir[2] * u[0] - dir[0] * u[2], dir[0] * u[1] - dir[1] * u[0]];
            let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm(c) > 0.2 * norm(u) * norm(dir) {
                break u;
            }
        });
        let size = r.chance(0.3).then(|| (r.int(1, 24), r.int(1, 24)));
        let pixel_spacing = r.chance(0.3).then(|| r.range(0.4, 1.8));
        let unit_distance = r.chance(0.3).then(|| r.range(0.3, 3.0));
        ViewSpec::Oblique(Camera { dir, up, size, pixel_spacing, unit_distance })
    };
    // A window inside the values, well conditioned (`WELL`), or the default.
    let (vlo, vhi) = vol.value_range();
    let window = if r.chance(0.3) {
        (0..20)
            .map(|_| {
                let (a, b) = (r.range(vlo, vhi), r.range(vlo, vhi));
                if r.chance(0.2) {
                    (a.max(b), a.min(b))
                } else {
                    (a.min(b), a.max(b))
                }
            })
            .find(|&(a, b)| (a - b).abs() > 0.0 && a.abs().max(b.abs()) <= WELL * (a - b).abs())
    } else if vol.scaling().is_none() && r.chance(0.1) {
        // The `hi == lo` step, at a voxel's value or a hair from it (an f64
        // between two f32 values: the backends must compare as f64 does).
        // Not on scaled values: there a sample between two lattice values
        // can equal a third one in exact arithmetic, and the f32 rounding
        // of the three decides its side of the step (a hairline case).
        // N = 1 below: then every axis sample is a lattice value, exact in
        // f32 (at N > 1 a sample j/N between two values can equal a voxel
        // value in exact arithmetic, and its f32 rounding, which the
        // per-sample GPU path has and the CPU's exact tables do not,
        // decides the side).
        let v = vol.value_at(r.int(0, vol.len() - 1));
        let lo = v + r.pick(&[0.0, -1e-9, 1e-9]) * v.abs().max(1e-3);
        Some((lo, lo))
    } else {
        None
    };
    // The default window is the data's range: where that is narrow and far
    // from 0 (a random field can span a sliver of its range, as in case
    // 8005 of seed 8102: f32 values 66.6 .. 71.2), it reaches to 0 instead,
    // as `WELL` asks. No draw of the generator, so no other case changes.
    let window = window.or_else(|| {
        let (a, b) = vol.default_lo_hi();
        (b > a && a.abs().max(b.abs()) > WELL * (b - a)).then_some((a.min(0.0), b.max(0.0)))
    });
    let mut p = RenderParams {
        oversample: if r.chance(0.03) { r.pick(&[32, 64]) } else { r.pick(&[1, 1, 2, 3, 5, 8, 16]) },
        correction: r.pick(&Correction::ALL),
        shading: r.chance(0.5),
        ert: r.chance(0.5),
        skipping: r.chance(0.7),
        view,
        lo: window.map(|w| w.0),
        hi: window.map(|w| w.1),
        threads: Some(r.pick(&[1, 2, 3])),
        ..RenderParams::default()
    };
    // ctf-quadratic is ill-conditioned near its double root, which nearly
    // opaque cells on long paths (L of 3 and more) reach: keep its cells
    // to the default unit distance's lengths there.
    if window.is_some_and(|(a, b)| a == b) {
        p.oversample = 1;
    }
    if let (Correction::CtfQuadratic, ViewSpec::Oblique(cam)) = (p.correction, &mut p.view) {
        let longest = vol.spacing().iter().copied().fold(0.0, f64::max);
        if cam.unit_distance.is_some_and(|u| u < 0.8 * longest) {
            cam.unit_distance = None;
        }
    }
    if r.chance(0.15) {
        p.phong = Phong { ka: r.unit() as f32 * 0.5, kd: r.unit() as f32, ks: r.unit() as f32 * 0.5, shininess: 8.0 };
    }
    // Sort-last: only a range of the view's cells (I and T before the
    // background).
    if r.chance(0.15) {
        if let Ok(setup) = p.setup(vol) {
            let cells = setup.cells();
            if cells > 0 {
                let c0 = r.int(0, cells - 1);
                p.cells = Some((c0, r.int(c0 + 1, cells)));
            }
        }
    }
    if r.chance(0.25) {
        if let Ok(setup) = p.setup(vol) {
            let (w, h) = setup.image_size();
            let (x, y) = (r.int(0, w - 1), r.int(0, h - 1));
            p.region = Some(Region { x, y, width: r.int(1, w - x), height: r.int(1, h - y) });
        }
    }
    p
}

/// The largest difference of any channel of two images.
pub fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    a.iter().zip(b).flat_map(|(x, y)| (0..4).map(move |k| (x[k] - y[k]).abs())).fold(0.0, f32::max)
}

/// True when moving every slice bound by ±1e-4 index units changes the f64
/// image of an oblique case (SPEC 9: a cell a hair from the lattice's edge
/// may switch in or out, so float32 and float64 need not agree there).
pub fn hairline(c: &Case) -> bool {
    if !matches!(c.params.view, ViewSpec::Oblique(_)) {
        return false;
    }
    let mut p = c.params.clone();
    p.ert = false;
    let at = |eps: f64| render_f64_with_bounds(&c.vol, &c.tf, &p, eps).expect("reference render");
    let base = at(SLICE_EPS);
    [SLICE_EPS + 1e-4, SLICE_EPS - 1e-4].iter().any(|&e| max_diff(&base.pixels, &at(e).pixels) > 2.5e-6)
}
