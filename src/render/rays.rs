//! SPEC 10–12's per-ray views: the pinhole camera, the crop box and clip
//! planes, and the projection modes, set up once per frame in float64, and
//! the plan of one ray that every backend marches ([`RaySetup::plan`],
//! mirrored in `glsl/lib/rays.glsl`).
//!
//! A ray's crossings with the slice planes are affine in the plane index,
//! in perspective too (each ray is a straight line), so a ray is planned
//! as its first crossing `q0` and the step `dq` to the next one, both in
//! index units and float64. A cut (crop box, clip planes) is convex, so
//! the samples it keeps on a ray are those whose cell coordinate
//! `c = k + j/N` lies in one interval, found once per ray.

use super::camera::{oblique, Camera, Oblique};
use super::RenderError;
use glam::DVec3;

/// The default vertical field of view, degrees (SPEC 10).
pub const DEFAULT_FOV: f64 = 30.0;

/// Rays more nearly parallel to the slices than this are the background
/// (SPEC 10).
const PARALLEL: f64 = 1e-9;

/// Most clip planes (SPEC 11).
pub const MAX_PLANES: usize = 6;

/// The projection of a view.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Projection {
    /// SPEC 7 (and SPEC 3 for the axis views).
    #[default]
    Orthographic,
    /// SPEC 10.
    Perspective(Pinhole),
}

impl Projection {
    /// `orthographic` or `perspective`.
    pub fn name(&self) -> &'static str {
        match self {
            Projection::Orthographic => "orthographic",
            Projection::Perspective(_) => "perspective",
        }
    }
}

/// A pinhole camera's own settings (SPEC 10); the view direction, `up`,
/// size and unit distance come from the view.
#[derive(Clone, Debug, PartialEq)]
pub struct Pinhole {
    /// Vertical field of view, degrees.
    pub fov: f64,
    /// The eye (physical); `None`: SPEC 10's default eye for the view's
    /// direction.
    pub eye: Option<[f64; 3]>,
    /// The point looked at (with an eye; `None`: the box centre).
    pub look_at: Option<[f64; 3]>,
}

impl Default for Pinhole {
    fn default() -> Pinhole {
        Pinhole { fov: DEFAULT_FOV, eye: None, look_at: None }
    }
}

/// SPEC 12's projection modes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Blend {
    /// Sections 4–6.
    #[default]
    Composite,
    /// The largest normalised value along the ray.
    Mip,
    /// The smallest.
    Minip,
    /// The mean over the ray's samples.
    Average,
}

impl Blend {
    /// Every mode.
    pub const ALL: [Blend; 4] = [Blend::Composite, Blend::Mip, Blend::Minip, Blend::Average];

    /// The name `--blend` takes.
    pub fn name(self) -> &'static str {
        match self {
            Blend::Composite => "composite",
            Blend::Mip => "mip",
            Blend::Minip => "minip",
            Blend::Average => "average",
        }
    }

    /// The number the shaders take (0 composite, 1 mip, 2 minip, 3 average).
    pub fn code(self) -> i32 {
        match self {
            Blend::Composite => 0,
            Blend::Mip => 1,
            Blend::Minip => 2,
            Blend::Average => 3,
        }
    }
}

impl std::fmt::Display for Blend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Blend {
    type Err = String;
    fn from_str(s: &str) -> Result<Blend, String> {
        Blend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("unknown blend mode '{s}' (composite, mip, minip or average)"))
    }
}

/// What a view cuts away (SPEC 11): a crop box in lattice index units and
/// clip planes in physical space. Empty: no test at all.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cuts {
    /// `[x0, x1, y0, y1, z0, z1]`, bounds inclusive.
    pub crop: Option<[f64; 6]>,
    /// `[px, py, pz, nx, ny, nz]`: a point and a normal; the kept side is
    /// `(P - p)·n ≥ 0`.
    pub planes: Vec<[f64; 6]>,
    /// A slab of this physical thickness centred on the look-at point
    /// (perspective with one) or the box centre, perpendicular to the view
    /// direction: two more planes, made when the view is set up.
    pub slab: Option<f64>,
    /// A box in the file's RAS millimetres `[r0, r1, a0, a1, s0, s1]`: six
    /// planes through the volume's index-to-RAS transform, made when the
    /// view is set up.
    pub crop_ras: Option<[f64; 6]>,
}

impl Cuts {
    /// True when nothing is cut.
    pub fn is_empty(&self) -> bool {
        self.crop.is_none() && self.planes.is_empty() && self.slab.is_none() && self.crop_ras.is_none()
    }

    /// SPEC 11's errors: an empty or non-finite box, a zero or non-finite
    /// normal, more than six planes (a slab counts two).
    pub fn validate(&self) -> Result<(), String> {
        if let Some(c) = self.crop {
            if c.iter().any(|x| !x.is_finite()) {
                return Err("--crop bounds must be finite".into());
            }
            for (axis, b) in ["x", "y", "z"].iter().zip(c.chunks(2)) {
                if b[0] > b[1] {
                    return Err(format!("--crop: the box is empty along {axis} ({} > {})", b[0], b[1]));
                }
            }
        }
        if let Some(c) = self.crop_ras {
            if c.iter().any(|x| !x.is_finite()) {
                return Err("--crop-ras bounds must be finite".into());
            }
            for (axis, b) in ["R", "A", "S"].iter().zip(c.chunks(2)) {
                if b[0] > b[1] {
                    return Err(format!("--crop-ras: the box is empty along {axis} ({} > {})", b[0], b[1]));
                }
            }
        }
        let count =
            self.planes.len() + if self.slab.is_some() { 2 } else { 0 } + if self.crop_ras.is_some() { 6 } else { 0 };
        if count > MAX_PLANES {
            return Err(format!("at most {MAX_PLANES} clip planes, got {count} (--clip, --crop-ras and --slab count)"));
        }
        for p in &self.planes {
            if p.iter().any(|x| !x.is_finite()) {
                return Err(format!("clip plane {}: point and normal must be finite", join(p)));
            }
            if p[3..].iter().all(|&x| x == 0.0) {
                return Err(format!("clip plane {}: the normal is zero", join(p)));
            }
        }
        if let Some(t) = self.slab {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("--slab must be a positive thickness, got {t}"));
            }
        }
        Ok(())
    }
}

/// The six index-space planes of a RAS box `[r0, r1, a0, a1, s0, s1]`
/// through the index-to-RAS transform `m` (rows: R, A, S): `R ≥ r0` is
/// `row_R·(q, 1) - r0 ≥ 0`, and so on.
pub fn ras_box_planes(m: glam::DMat4, b: [f64; 6]) -> Vec<([f64; 3], f64)> {
    let mut out = vec![];
    for c in 0..3 {
        let row = m.row(c);
        let n = DVec3::new(row.x, row.y, row.z);
        out.push((n.to_array(), b[2 * c] - row.w));
        out.push(((-n).to_array(), row.w - b[2 * c + 1]));
    }
    out
}

fn join(v: &[f64]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")
}

/// The cuts in index space: the box, and each plane as `(n∘s, p·n)` so that
/// a point `q` (index units) is kept where `(n∘s)·q - p·n ≥ 0`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexCuts {
    /// `[[x0, x1], [y0, y1], [z0, z1]]`.
    pub crop: Option<[[f64; 2]; 3]>,
    /// Per plane: the index-space normal and the offset.
    pub planes: Vec<([f64; 3], f64)>,
}

impl IndexCuts {
    /// True when nothing is cut (no test at all).
    pub fn is_empty(&self) -> bool {
        self.crop.is_none() && self.planes.is_empty()
    }

    /// The interval of `c` whose points `q0 + c·dq` are kept, or `None`
    /// when none is (an interval with `lo > hi`).
    pub fn interval(&self, q0: DVec3, dq: DVec3) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        // g0 + c·slope ≥ 0.
        let mut half = |g0: f64, slope: f64| {
            if slope > 0.0 {
                lo = lo.max(-g0 / slope);
            } else if slope < 0.0 {
                hi = hi.min(-g0 / slope);
            } else if g0 < 0.0 {
                lo = f64::INFINITY;
            }
        };
        if let Some(b) = self.crop {
            for a in 0..3 {
                half(q0[a] - b[a][0], dq[a]);
                half(b[a][1] - q0[a], -dq[a]);
            }
        }
        for (n, off) in &self.planes {
            let n = DVec3::from_array(*n);
            half(n.dot(q0) - off, n.dot(dq));
        }
        (lo, hi)
    }
}

/// The view set-up of SPEC 10–12 (and SPEC 7 with cuts or a projection
/// mode): the orthographic grid of the central direction (principal axis,
/// `down`, column, sizes, unit distance) and, in perspective, the eye.
#[derive(Clone, Debug, PartialEq)]
pub struct RaySetup {
    /// SPEC 7's set-up of the central direction `d` (its `width × height`
    /// is the image's; in perspective its pixel grid is unused).
    pub o: Oblique,
    /// Perspective: the eye, `τ` and the field of view.
    pub pinhole: Option<PinholeSetup>,
    /// The cuts in index space.
    pub cuts: IndexCuts,
    /// The projection mode.
    pub blend: super::Blend,
}

/// A pinhole camera as set up (SPEC 10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeSetup {
    /// The eye (physical).
    pub eye: DVec3,
    /// `2·tan(φ/2) / H`.
    pub tau: f64,
    /// Vertical field of view, degrees.
    pub fov: f64,
    /// The point looked at (the box centre unless the user gave one).
    pub look_at: DVec3,
}

/// One ray as every backend marches it: cell `k` (0 nearest the eye) lies
/// between lattice planes `m0 + k·step` and `m0 + (k + 1)·step`, its entry
/// crossing at `q0 + k·dq` (index units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayPlan {
    /// The lattice plane of the first cell's entry face.
    pub m0: usize,
    /// +1 or -1: the direction the ray crosses the planes in.
    pub step: isize,
    /// How many cells the ray has (0: the background).
    pub cells: usize,
    /// The crossing of plane `m0`, index units.
    pub q0: DVec3,
    /// From one crossing to the next, index units.
    pub dq: DVec3,
    /// The cell length in opacity units (SPEC 7, 10).
    pub l: f64,
    /// The light and view direction (unit, physical).
    pub light: DVec3,
    /// Samples with `lo ≤ k + j/N ≤ hi` are kept (SPEC 11; infinite
    /// without cuts).
    pub keep: (f64, f64),
}

impl RayPlan {
    /// The entry crossing of cell `k` (index units), the one formula the
    /// backends share.
    #[inline]
    pub fn crossing(&self, k: usize) -> DVec3 {
        let k = k as f64;
        DVec3::new(k.mul_add(self.dq.x, self.q0.x), k.mul_add(self.dq.y, self.q0.y), k.mul_add(self.dq.z, self.q0.z))
    }

    /// The lattice plane of cell `k`'s entry face.
    #[inline]
    pub fn plane(&self, k: usize) -> usize {
        (self.m0 as isize + k as isize * self.step) as usize
    }

    /// True when sample `j` of cell `k` (N samples a cell) is kept.
    #[inline]
    pub fn keeps(&self, k: usize, j: usize, n: usize) -> bool {
        let c = k as f64 + j as f64 / n as f64;
        c >= self.keep.0 && c <= self.keep.1
    }

    /// The cells `[k0, k1)` that can hold a kept sample (all of them
    /// without cuts).
    pub fn kept_cells(&self) -> (usize, usize) {
        let (lo, hi) = self.keep;
        if lo > hi {
            return (0, 0);
        }
        let k0 = if lo > 0.0 { (lo.floor() as usize).min(self.cells) } else { 0 };
        let k1 =
            if hi < self.cells as f64 { ((hi.floor() + 1.0).max(0.0) as usize).min(self.cells) } else { self.cells };
        (k0, k1.max(k0))
    }
}

impl RaySetup {
    /// Image width × height.
    pub fn image_size(&self) -> (usize, usize) {
        (self.o.width, self.o.height)
    }

    /// True in perspective.
    pub fn is_perspective(&self) -> bool {
        self.pinhole.is_some()
    }

    /// The unit direction of pixel `(i, j)`'s ray (physical).
    pub fn direction(&self, i: usize, j: usize) -> DVec3 {
        match &self.pinhole {
            None => self.o.dir,
            Some(p) => {
                let (w, h) = (self.o.width as f64, self.o.height as f64);
                let x = (i as f64 + 0.5 - w / 2.0) * p.tau;
                let y = (j as f64 + 0.5 - h / 2.0) * p.tau;
                (self.o.dir + x * self.o.col + y * self.o.down).normalize()
            }
        }
    }

    /// +1 or -1: the way pixel `(i, j)`'s ray crosses the planes (its
    /// plan's `step`, without the rest of the plan).
    pub fn step(&self, i: usize, j: usize) -> isize {
        if self.direction(i, j)[self.o.axis] < 0.0 {
            -1
        } else {
            1
        }
    }

    /// The plan of pixel `(i, j)`'s ray.
    pub fn plan(&self, i: usize, j: usize) -> RayPlan {
        let o = &self.o;
        let s = DVec3::from_array(o.spacing);
        let a = o.axis;
        let n_a = o.slices();
        let r = self.direction(i, j);
        let mut plan = RayPlan {
            m0: 0,
            step: 1,
            cells: 0,
            q0: DVec3::ZERO,
            dq: DVec3::ZERO,
            l: o.l,
            light: r,
            keep: (f64::NEG_INFINITY, f64::INFINITY),
        };
        let (origin, m0, step, cells) = match &self.pinhole {
            None => (o.ray_point(i, j), o.plane(0), if o.positive { 1 } else { -1 }, n_a.saturating_sub(1)),
            Some(p) => {
                if r[a].abs() < PARALLEL {
                    return plan;
                }
                let e = p.eye;
                // The planes in front (t ≥ 0): m·s_a - E_a has r_a's sign.
                let front = |m: i64| {
                    let num = m as f64 * s[a] - e[a];
                    if r[a] > 0.0 {
                        num >= 0.0
                    } else {
                        num <= 0.0
                    }
                };
                let last = n_a as i64 - 1;
                let guess = (e[a] / s[a]).clamp(-1.0, last as f64 + 1.0);
                if r[a] > 0.0 {
                    let mut m = guess.ceil() as i64;
                    while m > 0 && front(m - 1) {
                        m -= 1;
                    }
                    while m <= last && !front(m) {
                        m += 1;
                    }
                    let m = m.max(0);
                    (e, m.min(last.max(0)) as usize, 1, (last - m).max(0) as usize)
                } else {
                    let mut m = guess.floor() as i64;
                    while m < last && front(m + 1) {
                        m += 1;
                    }
                    while m >= 0 && !front(m) {
                        m -= 1;
                    }
                    let m = m.min(last);
                    (e, m.max(0) as usize, -1, m.max(0) as usize)
                }
            }
        };
        plan.m0 = m0;
        plan.step = step;
        plan.cells = cells;
        let t0 = (m0 as f64 * s[a] - origin[a]) / r[a];
        plan.q0 = (origin + t0 * r) / s;
        // One plane on: t grows by s_a / |r_a|.
        let dt = s[a] / r[a].abs();
        plan.dq = dt * r / s;
        plan.l = dt / o.unit;
        if !self.cuts.is_empty() {
            plan.keep = self.cuts.interval(plan.q0, plan.dq);
        }
        plan
    }
}

/// SPEC 10–12's set-up of a view whose SPEC 7 camera is `cam` (a
/// perspective view with an eye ignores its direction), for a lattice of
/// `dims` and `spacing`.
pub fn ray_setup(
    cam: &Camera,
    projection: &Projection,
    cuts: &Cuts,
    blend: super::Blend,
    dims: [usize; 3],
    spacing: [f64; 3],
) -> Result<RaySetup, RenderError> {
    let bad = |m: String| RenderError::Params(m);
    cuts.validate().map_err(bad)?;
    let s = DVec3::from_array(spacing);
    let extent = DVec3::new((dims[0] - 1) as f64, (dims[1] - 1) as f64, (dims[2] - 1) as f64) * s;
    let centre = extent / 2.0;
    let (o, pinhole) = match projection {
        Projection::Orthographic => (oblique(cam, dims, spacing)?, None),
        Projection::Perspective(pin) => {
            if !(pin.fov.is_finite() && pin.fov > 0.0 && pin.fov < 160.0) {
                return Err(bad(format!("--fov must lie in (0, 160) degrees, got {}", pin.fov)));
            }
            if cam.pixel_spacing.is_some() {
                return Err(bad("--pixel-spacing is for orthographic views; a perspective view takes --fov".into()));
            }
            let finite = |v: [f64; 3], what: &str| {
                if v.iter().all(|x| x.is_finite()) {
                    Ok(DVec3::from_array(v))
                } else {
                    Err(bad(format!("{what} {} must be finite", join(&v))))
                }
            };
            let look = match pin.look_at {
                Some(l) => finite(l, "--look-at")?,
                None => centre,
            };
            let mut c = cam.clone();
            let eye = match pin.eye {
                Some(e) => {
                    let e = finite(e, "--eye")?;
                    let d = look - e;
                    if d.length_squared() == 0.0 {
                        return Err(bad(format!("--eye {} lies on its look-at point", join(&e.to_array()))));
                    }
                    c.dir = d.to_array();
                    Some(e)
                }
                None if pin.look_at.is_some() => {
                    return Err(bad("--look-at needs --eye (without an eye, give a view direction)".into()))
                }
                None => None,
            };
            let o = oblique(&c, dims, spacing)?;
            let (w, h) = (o.width as f64, o.height as f64);
            let half = (pin.fov / 2.0).to_radians();
            let tau = 2.0 * half.tan() / h;
            let eye = eye.unwrap_or_else(|| {
                let horizontal = (half.tan() * w / h).atan();
                let d = extent.length() / 2.0 / half.min(horizontal).sin();
                centre - d * o.dir
            });
            (o, Some(PinholeSetup { eye, tau, fov: pin.fov, look_at: look }))
        }
    };
    let mut planes = cuts.planes.clone();
    if let Some(t) = cuts.slab {
        let c = pinhole.map_or(centre, |p| p.look_at);
        let d = o.dir;
        for sign in [1.0, -1.0] {
            let p = c - sign * (t / 2.0) * d;
            let n = sign * d;
            planes.push([p.x, p.y, p.z, n.x, n.y, n.z]);
        }
    }
    let index = IndexCuts {
        crop: cuts.crop.map(|c| [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]]]),
        planes: planes
            .iter()
            .map(|p| {
                let (pt, n) = (DVec3::new(p[0], p[1], p[2]), DVec3::new(p[3], p[4], p[5]));
                ((n * s).to_array(), pt.dot(n))
            })
            .collect(),
    };
    Ok(RaySetup { o, pinhole, cuts: index, blend })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn persp(dir: [f64; 3], dims: [usize; 3]) -> RaySetup {
        let pin = Projection::Perspective(Pinhole::default());
        ray_setup(&Camera::new(dir), &pin, &Cuts::default(), Blend::Composite, dims, [1.0; 3]).unwrap()
    }

    #[test]
    fn plans_cross_their_planes() {
        let r = persp([0.3, 0.2, 1.0], [20, 18, 16]);
        for (i, j) in [(0, 0), (5, 7), (r.o.width - 1, r.o.height - 1)] {
            let p = r.plan(i, j);
            assert_eq!(p.cells, 15);
            let e = r.pinhole.unwrap().eye;
            let dir = r.direction(i, j);
            for k in [0, 7, 15] {
                let q = p.crossing(k);
                assert!((q.z - p.plane(k) as f64).abs() < 1e-9);
                // On the ray from the eye.
                let off = q - e;
                assert!(off.normalize().dot(dir) > 1.0 - 1e-12);
            }
            assert!((p.l - 1.0 / dir.z).abs() < 1e-12);
        }
    }

    #[test]
    fn an_eye_inside_marches_only_the_planes_in_front() {
        let mut c = Camera::new([0.0, 0.0, 1.0]);
        c.size = Some((8, 8));
        let at = |eye: [f64; 3], look_at: Option<[f64; 3]>| {
            let pin = Projection::Perspective(Pinhole { fov: 60.0, eye: Some(eye), look_at });
            let r = ray_setup(&c, &pin, &Cuts::default(), Blend::Composite, [20, 18, 16], [1.0; 3]).unwrap();
            assert_eq!(r.o.axis, 0);
            let p = r.plan(4, 4);
            (p.m0, p.step, p.cells)
        };
        // Toward the centre (9.5, 8.5, 7.5): along -x, planes 10 .. 0.
        assert_eq!(at([10.3, 8.5, 7.5], None), (10, -1, 10));
        // Along +x from plane 10: an eye on a plane counts it as in front.
        assert_eq!(at([10.0, 8.5, 7.5], Some([15.0, 8.5, 7.5])), (10, 1, 9));
        assert_eq!(at([10.0001, 8.5, 7.5], Some([15.0, 8.5, 7.5])), (11, 1, 8));
        // Beyond the last plane, looking away: nothing in front.
        assert_eq!(at([25.0, 8.5, 7.5], Some([30.0, 8.5, 7.5])).2, 0);
    }

    #[test]
    fn a_wide_field_along_a_diagonal_crosses_the_planes_both_ways() {
        // The cluster tests' per-ray MIP scene.
        let pin = Projection::Perspective(Pinhole {
            fov: 120.0,
            eye: Some([5.0, 5.0, 16.0]),
            look_at: Some([30.0, 31.0, 17.0]),
        });
        let r = ray_setup(&Camera::new([0.0, 0.0, 1.0]), &pin, &Cuts::default(), Blend::Mip, [40, 36, 32], [1.0; 3])
            .unwrap();
        let (w, h) = r.image_size();
        let steps: Vec<isize> =
            (0..h).flat_map(|j| (0..w).map(move |i| (i, j))).map(|(i, j)| r.plan(i, j).step).collect();
        assert!(steps.contains(&1) && steps.contains(&-1));
        for j in 0..h {
            for i in 0..w {
                assert_eq!(r.step(i, j), r.plan(i, j).step);
            }
        }
    }

    #[test]
    fn the_default_eye_sees_the_whole_box() {
        let r = persp([1.0, 0.6, 2.0], [40, 30, 20]);
        let p = r.pinhole.unwrap();
        let centre = DVec3::new(19.5, 14.5, 9.5);
        assert!(((p.eye - centre).normalize() + r.o.dir).length() < 1e-12);
        let half = centre.length();
        assert!((p.eye - centre).length() * (15f64).to_radians().sin() >= half * (1.0 - 1e-12));
    }

    #[test]
    fn cut_intervals_keep_the_convex_part() {
        let cuts = IndexCuts { crop: Some([[2.0, 6.0], [0.0, 9.0], [0.0, 9.0]]), planes: vec![([1.0, 0.0, 0.0], 3.0)] };
        let (lo, hi) = cuts.interval(DVec3::new(0.0, 1.0, 1.0), DVec3::new(1.0, 0.0, 0.0));
        assert_eq!((lo, hi), (3.0, 6.0));
        let none = cuts.interval(DVec3::new(0.0, 10.0, 1.0), DVec3::new(1.0, 0.0, 0.0));
        assert!(none.0 > none.1);
    }

    #[test]
    fn bad_views_are_errors() {
        let dims = [8, 8, 8];
        let c = Camera::new([0.0, 0.0, 1.0]);
        let p = |fov| Projection::Perspective(Pinhole { fov, eye: None, look_at: None });
        for fov in [0.0, 160.0, f64::NAN] {
            assert!(ray_setup(&c, &p(fov), &Cuts::default(), Blend::Composite, dims, [1.0; 3]).is_err());
        }
        let on = Projection::Perspective(Pinhole { fov: 30.0, eye: Some([1.0; 3]), look_at: Some([1.0; 3]) });
        assert!(ray_setup(&c, &on, &Cuts::default(), Blend::Composite, dims, [1.0; 3]).is_err());
        let empty = Cuts { crop: Some([3.0, 2.0, 0.0, 1.0, 0.0, 1.0]), ..Cuts::default() };
        assert!(ray_setup(&c, &Projection::Orthographic, &empty, Blend::Mip, dims, [1.0; 3]).is_err());
        let zero = Cuts { planes: vec![[0.0; 6]], ..Cuts::default() };
        assert!(ray_setup(&c, &Projection::Orthographic, &zero, Blend::Mip, dims, [1.0; 3]).is_err());
        let many = Cuts { planes: vec![[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]; 7], ..Cuts::default() };
        assert!(ray_setup(&c, &Projection::Orthographic, &many, Blend::Mip, dims, [1.0; 3]).is_err());
    }
}
