//! SPEC 7's orthographic camera and the one view set-up every backend and
//! the reference share: the principal axis, the pixel grid, the per-slice
//! affine map from pixel to slice coordinates, `L` and the light direction.
//!
//! The camera and the pixel grid are computed in float64 (SPEC 7). The fast
//! backends locate a ray's crossing with a slice from a per-slice base and
//! two per-pixel steps, with the one formula of [`Oblique::crossing`]
//! (mirrored in `glsl/lib/camera.glsl`), in float64 too: a float32
//! crossing of a 256-voxel slice is off by ~1e-5 index units, which moves a
//! sample across an edge of the data by more than SPEC 9 allows. Only the
//! bilinear weights then go to float32, exact to ~1e-8. The CPU and the GPU
//! sample the same points whatever the tiling or region.

use super::view::{View, ViewGeometry};
use super::{RenderError, RenderParams};
use crate::volume::Volume;
use glam::DVec3;

/// Crossings may lie this far (index units) outside a slice and still
/// count as inside (then clamped onto it), SPEC 7.
pub const SLICE_EPS: f64 = 1e-5;

/// Relative tolerance of SPEC 7's ties (principal axis, pixel spacings).
const TIE: f64 = 1e-9;

/// A user's orthographic camera (SPEC 7); `None` fields take SPEC 7's
/// defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// View direction in physical space (need not be unit).
    pub dir: [f64; 3],
    /// Image up vector (the image's down is `-up`, made orthogonal to the
    /// direction); `None`: SPEC 7's default down.
    pub up: Option<[f64; 3]>,
    /// Image size `W × H` (keeps the spacing and the centre).
    pub size: Option<(usize, usize)>,
    /// Pixel spacing (both directions), physical units.
    pub pixel_spacing: Option<f64>,
    /// Opacity unit distance `u`, physical units; `None`: the principal
    /// axis's spacing.
    pub unit_distance: Option<f64>,
}

impl Camera {
    /// A camera looking along `dir`, every other setting at its default.
    pub fn new(dir: [f64; 3]) -> Camera {
        Camera { dir, up: None, size: None, pixel_spacing: None, unit_distance: None }
    }

    /// The camera of an axis view: exactly `±e_a` (SPEC 7 then gives SPEC
    /// 3's table).
    pub fn of_view(view: View) -> Camera {
        let mut dir = [0.0; 3];
        dir[view.axis()] = if view.positive() { 1.0 } else { -1.0 };
        Camera::new(dir)
    }

    /// The direction of azimuth `a` and elevation `e` (degrees):
    /// `(cos e cos a, cos e sin a, sin e)`, `a` from +x toward +y.
    /// Exact at multiples of 90° (so `--azimuth 90` looks exactly along +y).
    pub fn direction_of_angles(azimuth: f64, elevation: f64) -> [f64; 3] {
        let (ca, sa) = cos_sin_degrees(azimuth);
        let (ce, se) = cos_sin_degrees(elevation);
        [ce * ca, ce * sa, se]
    }
}

/// `(cos x, sin x)` of `x` degrees, exactly 0 and ±1 at multiples of 90°.
pub fn cos_sin_degrees(x: f64) -> (f64, f64) {
    let r = x.rem_euclid(360.0);
    if r % 90.0 == 0.0 {
        return match (r / 90.0) as u32 % 4 {
            0 => (1.0, 0.0),
            1 => (0.0, 1.0),
            2 => (-1.0, 0.0),
            _ => (0.0, -1.0),
        };
    }
    let t = r.to_radians();
    (t.cos(), t.sin())
}

/// What a frame looks at: one of the six axis views (SPEC 3) or a camera
/// (SPEC 7).
#[derive(Clone, Debug, PartialEq)]
pub enum ViewSpec {
    /// An axis view.
    Axis(View),
    /// Any direction.
    Oblique(Camera),
    /// A view of the patient (the file's orientation maps it into the
    /// lattice; [`super::anatomy::resolve`]); the camera holds the size,
    /// pixel spacing and unit distance (its direction and up are unused).
    Anatomical(super::anatomy::Anatomical, Camera),
}

impl From<View> for ViewSpec {
    fn from(v: View) -> ViewSpec {
        ViewSpec::Axis(v)
    }
}

impl From<Camera> for ViewSpec {
    fn from(c: Camera) -> ViewSpec {
        ViewSpec::Oblique(c)
    }
}

impl std::fmt::Display for ViewSpec {
    /// `+z`, or `1,0.6,2` (the direction as given).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ViewSpec::Axis(v) => f.write_str(v.name()),
            ViewSpec::Oblique(c) => write!(f, "{},{},{}", c.dir[0], c.dir[1], c.dir[2]),
            ViewSpec::Anatomical(a, _) => f.write_str(a.name()),
        }
    }
}

/// The set-up of an oblique view (SPEC 7), in float64, plus the float32
/// per-slice affine map the fast backends use.
#[derive(Clone, Debug, PartialEq)]
pub struct Oblique {
    /// Lattice dimensions.
    pub dims: [usize; 3],
    /// Physical spacing.
    pub spacing: [f64; 3],
    /// Principal axis `a` (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// The two lattice axes of a slice `(u, v)`, in increasing order (so `u`
    /// is the faster in memory).
    pub plane_axes: (usize, usize),
    /// True when the viewer looks along `+a` (view-order slice 0 is plane 0).
    pub positive: bool,
    /// Unit view direction `d` (physical).
    pub dir: DVec3,
    /// Unit image down vector.
    pub down: DVec3,
    /// Unit image column vector `down × d`.
    pub col: DVec3,
    /// Column and row pixel spacings `(Δc, Δr)`.
    pub pixel: (f64, f64),
    /// SPEC 7's default image size.
    pub default_size: (usize, usize),
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Projection of the image's pixel (0, 0) on `col` and on `down`
    /// (SPEC 7's `c_min`, `r_min`, moved by a user's size).
    pub origin: (f64, f64),
    /// Opacity unit distance `u`.
    pub unit: f64,
    /// Cell length in units, the same for every cell and ray:
    /// `s_a / (|d_a| · u)`.
    pub l: f64,
    /// Per view-order slice `k`: `(u, v)` of pixel (0, 0)'s crossing.
    pub base: Vec<[f64; 2]>,
    /// Steps of `(u, v)` per image column.
    pub step_col: [f64; 2],
    /// Steps of `(u, v)` per image row.
    pub step_row: [f64; 2],
}

impl Oblique {
    /// Lattice slices along the principal axis, `n_a`.
    pub fn slices(&self) -> usize {
        self.dims[self.axis]
    }

    /// Lattice plane index of view-order slice `k` (0 nearest the viewer).
    pub fn plane(&self, k: usize) -> usize {
        if self.positive {
            k
        } else {
            self.slices() - 1 - k
        }
    }

    /// Lengths of a slice along `(u, v)`.
    pub fn plane_dims(&self) -> (usize, usize) {
        (self.dims[self.plane_axes.0], self.dims[self.plane_axes.1])
    }

    /// The crossing of pixel `(i, j)`'s ray with view-order slice `k`, in
    /// the slice's index coordinates `(u, v)`: the formula the fast
    /// backends share (`glsl/lib/camera.glsl` mirrors it).
    #[inline]
    pub fn crossing(&self, k: usize, i: usize, j: usize) -> (f64, f64) {
        crossing(self.base[k], self.step_col, self.step_row, i as f64, j as f64)
    }

    /// The crossing of pixel `(i, j)`'s ray with lattice plane `m`, float64,
    /// straight from the camera (for the reference).
    pub fn crossing_f64(&self, m: usize, i: usize, j: usize) -> (f64, f64) {
        let p0 = self.ray_point(i, j);
        let s = DVec3::from_array(self.spacing);
        let a = self.axis;
        let t = (m as f64 * s[a] - p0[a]) / self.dir[a];
        let q = p0 + t * self.dir;
        let (u, v) = self.plane_axes;
        (q[u] / s[u], q[v] / s[v])
    }

    /// A point of pixel `(i, j)`'s ray (physical), on the plane through the
    /// origin orthogonal to `d`.
    pub fn ray_point(&self, i: usize, j: usize) -> DVec3 {
        (self.origin.0 + i as f64 * self.pixel.0) * self.col + (self.origin.1 + j as f64 * self.pixel.1) * self.down
    }
}

/// `(u, v) = base + i·step_col + j·step_row`, the shared formula.
#[inline]
pub fn crossing(base: [f64; 2], step_col: [f64; 2], step_row: [f64; 2], i: f64, j: f64) -> (f64, f64) {
    (i.mul_add(step_col[0], j.mul_add(step_row[0], base[0])), i.mul_add(step_col[1], j.mul_add(step_row[1], base[1])))
}

/// True when a crossing coordinate lies on a slice of `n` points, up to
/// [`SLICE_EPS`] (SPEC 7).
#[inline(always)]
pub fn inside(x: f64, n: usize) -> bool {
    x >= -SLICE_EPS && x <= (n - 1) as f64 + SLICE_EPS
}

/// The lower lattice index (an integer-valued f64, so loops over rays
/// vectorise) and the float32 weight of a clamped coordinate on an axis of
/// `n ≥ 1` points: `x = i0 + f`, `i0 ≤ n - 2` (so `i0 + 1` exists) where
/// `n ≥ 2`. `glsl/lib/camera.glsl` mirrors it.
#[inline(always)]
pub fn tap(x: f64, n: usize) -> (f64, f32) {
    let x = x.clamp(0.0, (n - 1) as f64);
    let i0 = x.floor().min(n.saturating_sub(2) as f64);
    (i0, (x - i0) as f32)
}

/// Bilinear interpolation of four lattice values with weights `(fu, fv)`
/// (`v10` one step along u, `v01` one along v), the shared float32 order.
#[inline]
pub fn bilinear(v00: f32, v10: f32, v01: f32, v11: f32, fu: f32, fv: f32) -> f32 {
    let a = fu.mul_add(v10 - v00, v00);
    let b = fu.mul_add(v11 - v01, v01);
    fv.mul_add(b - a, a)
}

/// What a backend renders: an axis view through the integer-stride fast
/// path, or an oblique view.
#[derive(Clone, Debug, PartialEq)]
pub enum Setup {
    /// SPEC 3 (also a camera that is exactly an axis view).
    Axis(ViewGeometry),
    /// SPEC 7.
    Oblique(Oblique),
    /// SPEC 10–12: a perspective view, or any view with cuts or a
    /// projection mode, marched ray by ray.
    Rays(Box<super::rays::RaySetup>),
}

impl Setup {
    /// Image width × height.
    pub fn image_size(&self) -> (usize, usize) {
        match self {
            Setup::Axis(g) => g.image_size(),
            Setup::Oblique(o) => (o.width, o.height),
            Setup::Rays(r) => r.image_size(),
        }
    }

    /// Cells per ray (`n_a - 1`).
    pub fn cells(&self) -> usize {
        match self {
            Setup::Axis(g) => g.depth.len.saturating_sub(1),
            Setup::Oblique(o) => o.slices().saturating_sub(1),
            Setup::Rays(r) => r.o.slices().saturating_sub(1),
        }
    }

    /// Ray-cells of the whole image (every region of it has the same).
    pub fn ray_cells(&self) -> u64 {
        let (w, h) = self.image_size();
        w as u64 * h as u64 * self.cells() as u64
    }
}

/// The set-up of `p.view` for `vol`; a camera that is exactly an axis view
/// (direction `±e_a`, default down, pixel spacing, size and unit distance)
/// takes the axis fast path.
pub fn prepare(vol: &Volume, p: &RenderParams) -> Result<Setup, RenderError> {
    if p.per_ray() {
        return prepare_rays(vol, p);
    }
    match &p.view {
        ViewSpec::Anatomical(..) => prepare(vol, &resolved_unmirrored(vol, p)?),
        ViewSpec::Axis(v) => Ok(Setup::Axis(ViewGeometry::new(*v, vol.dims(), vol.spacing()))),
        // A slab's view is the whole lattice's, always by the general path
        // (the axis path's set-up is the slab's own).
        ViewSpec::Oblique(_) if p.slab.is_some() => prepare_general(vol, p),
        ViewSpec::Oblique(cam) => {
            let o = oblique(cam, vol.dims(), vol.spacing())?;
            Ok(match axis_equivalent(&o) {
                Some(v) => Setup::Axis(ViewGeometry::new(v, vol.dims(), vol.spacing())),
                None => Setup::Oblique(o),
            })
        }
    }
}

/// Like [`prepare`], but a camera always gets the oblique set-up (to test
/// the general path against the axis one).
pub fn prepare_general(vol: &Volume, p: &RenderParams) -> Result<Setup, RenderError> {
    if p.per_ray() {
        return prepare_rays(vol, p);
    }
    match &p.view {
        ViewSpec::Anatomical(..) => prepare_general(vol, &resolved_unmirrored(vol, p)?),
        ViewSpec::Axis(v) => Ok(Setup::Axis(ViewGeometry::new(*v, vol.dims(), vol.spacing()))),
        ViewSpec::Oblique(cam) => {
            let dims = p.slab.map_or(vol.dims(), |s| s.lattice);
            Ok(Setup::Oblique(oblique(cam, dims, vol.spacing())?))
        }
    }
}

/// SPEC 10–12's set-up of `p`'s view (an axis view as its SPEC 7 camera).
fn prepare_rays(vol: &Volume, p: &RenderParams) -> Result<Setup, RenderError> {
    let cam = match &p.view {
        ViewSpec::Anatomical(..) => return prepare_rays(vol, &resolved_unmirrored(vol, p)?),
        ViewSpec::Axis(v) => Camera::of_view(*v),
        ViewSpec::Oblique(c) => c.clone(),
    };
    // A slab's rays are the whole lattice's.
    let dims = p.slab.map_or(vol.dims(), |s| s.lattice);
    let mut r = super::rays::ray_setup(&cam, &p.projection, &p.cuts, p.blend, dims, vol.spacing())?;
    if let Some(b) = p.cuts.crop_ras {
        let t = vol.transform().ok_or_else(|| {
            RenderError::Params(
                "--crop-ras: the volume's file states no orientation in the patient (raw files have none); use --crop"
                    .into(),
            )
        })?;
        // A slab's transform is of its own indices: shift its planes to the
        // lattice's.
        let (a, plane0) = (r.o.axis, p.slab.map_or(0, |s| s.plane0) as f64);
        r.cuts.planes.extend(super::rays::ras_box_planes(t.m, b).into_iter().map(|(n, off)| (n, off + n[a] * plane0)));
    }
    Ok(Setup::Rays(Box::new(r)))
}

/// An anatomical view's parameters, where its picture needs no mirror (a
/// backend cannot flip columns; [`super::anatomy::render_frame`] does).
fn resolved_unmirrored(vol: &Volume, p: &RenderParams) -> Result<RenderParams, RenderError> {
    match super::anatomy::resolve(vol, p)? {
        (q, false) => Ok(q),
        (_, true) => Err(RenderError::Params(format!(
            "--view {}: this volume's index space is left-handed, so the picture is mirrored: render it \
             through ocray::render::render_frame",
            p.view
        ))),
    }
}

/// The axis view a camera's set-up reproduces exactly, if any (where
/// [`prepare`] takes the axis fast path).
pub fn axis_equivalent(o: &Oblique) -> Option<View> {
    let a = o.axis;
    let d = o.dir.to_array();
    if (0..3).any(|i| i != a && d[i] != 0.0) {
        return None;
    }
    let view = match (a, d[a] > 0.0) {
        (0, true) => View::PosX,
        (0, false) => View::NegX,
        (1, true) => View::PosY,
        (1, false) => View::NegY,
        (_, true) => View::PosZ,
        (_, false) => View::NegZ,
    };
    let reference = oblique(&Camera::of_view(view), o.dims, o.spacing).ok()?;
    let same = o.down == reference.down
        && o.pixel == reference.pixel
        && (o.width, o.height) == (reference.width, reference.height)
        && o.origin == reference.origin
        && o.unit == reference.unit;
    same.then_some(view)
}

/// The index of the largest of `w` (x, y, z), ties within [`TIE`] going to
/// z, then y, then x.
fn largest(w: [f64; 3]) -> usize {
    let max = w[0].max(w[1]).max(w[2]);
    [2, 1, 0].into_iter().find(|&i| w[i] >= max * (1.0 - TIE)).unwrap_or(2)
}

fn bad(msg: String) -> RenderError {
    RenderError::Params(msg)
}

/// SPEC 7's set-up of `cam` for a lattice of `dims` and `spacing`.
pub fn oblique(cam: &Camera, dims: [usize; 3], spacing: [f64; 3]) -> Result<Oblique, RenderError> {
    let raw = DVec3::from_array(cam.dir);
    if !raw.is_finite() || raw.length_squared() == 0.0 || !raw.length().is_finite() {
        return Err(bad(format!(
            "view direction {},{},{} must be finite and non-zero",
            cam.dir[0], cam.dir[1], cam.dir[2]
        )));
    }
    let d = raw / raw.length();
    let s = DVec3::from_array(spacing);
    let a = largest([0, 1, 2].map(|i| (d[i] / s[i]).abs()));
    let down0 = match cam.up {
        Some(up) => {
            let up = DVec3::from_array(up);
            if !up.is_finite() || up.length_squared() == 0.0 {
                return Err(bad(format!("--up {},{},{} must be finite and non-zero", up.x, up.y, up.z)));
            }
            -up
        }
        None => {
            let mut e = DVec3::ZERO;
            e[(a + 2) % 3] = 1.0;
            e
        }
    };
    let ortho = down0 - down0.dot(d) * d;
    if ortho.length() <= 1e-9 * down0.length() {
        return Err(bad(format!("--up {},{},{} is parallel to the view direction", -down0.x, -down0.y, -down0.z)));
    }
    let down = ortho / ortho.length();
    let col = down.cross(d);
    let pick = |v: DVec3| s[largest([0, 1, 2].map(|i| (v[i] / s[i]).abs()))];
    let (dc, dr) = match cam.pixel_spacing {
        Some(ps) if !(ps.is_finite() && ps > 0.0) => {
            return Err(bad(format!("pixel spacing must be positive and finite, got {ps:?}")))
        }
        Some(ps) => (ps, ps),
        None => (pick(col), pick(down)),
    };
    let unit = match cam.unit_distance {
        Some(u) if !(u.is_finite() && u > 0.0) => {
            return Err(bad(format!("opacity unit distance must be positive and finite, got {u:?}")))
        }
        Some(u) => u,
        None => s[a],
    };
    // The box's corners projected on the image axes.
    let (mut cmin, mut cmax, mut rmin, mut rmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for corner in 0..8 {
        let p = DVec3::new(
            if corner & 1 != 0 { (dims[0] - 1) as f64 * s.x } else { 0.0 },
            if corner & 2 != 0 { (dims[1] - 1) as f64 * s.y } else { 0.0 },
            if corner & 4 != 0 { (dims[2] - 1) as f64 * s.z } else { 0.0 },
        );
        let (c, r) = (p.dot(col), p.dot(down));
        cmin = cmin.min(c);
        cmax = cmax.max(c);
        rmin = rmin.min(r);
        rmax = rmax.max(r);
    }
    let count = |span: f64, step: f64| -> Result<usize, RenderError> {
        let n = (span / step + 1e-9).floor() + 1.0;
        if !(n.is_finite() && n <= (1u64 << 31) as f64) {
            return Err(bad(format!("pixel spacing {step:?} gives an image of {n:.3e} pixels across")));
        }
        Ok(n as usize)
    };
    let w0 = count(cmax - cmin, dc)?;
    let h0 = count(rmax - rmin, dr)?;
    let (width, height) = match cam.size {
        Some((w, h)) if w == 0 || h == 0 => return Err(bad(format!("image size {w}x{h} must be positive"))),
        Some(sz) => sz,
        None => (w0, h0),
    };
    let oi = (w0 as i64 - width as i64) / 2;
    let oj = (h0 as i64 - height as i64) / 2;
    let origin = (cmin + oi as f64 * dc, rmin + oj as f64 * dr);
    let l = s[a] / (d[a].abs() * unit);

    // The per-slice affine map: a ray point P0 moves by t·d to plane m,
    // t = (m·s_a - P0_a) / d_a, so each slice coordinate is affine in
    // (i, j) with the same steps on every slice.
    let (pu, pv) = match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let along = |v: DVec3, b: usize| (v[b] - v[a] * d[b] / d[a]) / s[b];
    let step_col = [dc * along(col, pu), dc * along(col, pv)];
    let step_row = [dr * along(down, pu), dr * along(down, pv)];
    let p00 = origin.0 * col + origin.1 * down;
    let positive = d[a] > 0.0;
    let n_a = dims[a];
    let base = (0..n_a)
        .map(|k| {
            let m = if positive { k } else { n_a - 1 - k };
            let t = (m as f64 * s[a] - p00[a]) / d[a];
            let q = p00 + t * d;
            [q[pu] / s[pu], q[pv] / s[pv]]
        })
        .collect();
    Ok(Oblique {
        dims,
        spacing,
        axis: a,
        plane_axes: (pu, pv),
        positive,
        dir: d,
        down,
        col,
        pixel: (dc, dr),
        default_size: (w0, h0),
        width,
        height,
        origin,
        unit,
        l,
        base,
        step_col,
        step_row,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_cameras_reproduce_spec_3() {
        let dims = [4, 3, 2];
        for v in View::ALL {
            let o = oblique(&Camera::of_view(v), dims, [1.0; 3]).unwrap();
            let g = ViewGeometry::new(v, dims, [1.0; 3]);
            assert_eq!((o.width, o.height), g.image_size(), "{v}");
            assert_eq!(o.axis, v.axis());
            assert_eq!(axis_equivalent(&o), Some(v));
            // Pixel (i, j)'s crossing of view slice k is the voxel the axis
            // geometry names.
            for k in 0..g.depth.len {
                for j in 0..o.height {
                    for i in 0..o.width {
                        let (u, w) = o.crossing(k, i, j);
                        let mut idx = [0usize; 3];
                        idx[o.axis] = o.plane(k);
                        idx[o.plane_axes.0] = u.round() as usize;
                        idx[o.plane_axes.1] = w.round() as usize;
                        assert!((u - u.round()).abs() < 1e-6 && (w - w.round()).abs() < 1e-6);
                        let lin = idx[0] + dims[0] * (idx[1] + dims[1] * idx[2]);
                        assert_eq!(lin, g.voxel(i, j, k), "{v} k {k} ({i}, {j})");
                    }
                }
            }
        }
    }

    #[test]
    fn ties_go_to_z_then_y() {
        let o = oblique(&Camera::new([-1.0, -1.0, -1.0]), [8, 8, 8], [1.0; 3]).unwrap();
        assert_eq!(o.axis, 2);
        let o = oblique(&Camera::new([1.0, 1.0, 0.0]), [8, 8, 8], [1.0; 3]).unwrap();
        assert_eq!(o.axis, 1);
    }

    #[test]
    fn f32_crossings_match_f64() {
        let o = oblique(&Camera::new([1.0, 0.6, 2.0]), [40, 36, 32], [1.0, 1.0, 1.5]).unwrap();
        for k in [0, 7, 31] {
            for (i, j) in [(0, 0), (10, 20), (o.width - 1, o.height - 1)] {
                let (u, v) = o.crossing(k, i, j);
                let (uf, vf) = o.crossing_f64(o.plane(k), i, j);
                assert!((u - uf).abs() < 1e-9 && (v - vf).abs() < 1e-9);
            }
        }
        assert!((o.l - 1.5 / (o.dir.z * 1.5)).abs() < 1e-12);
    }

    #[test]
    fn bad_cameras_are_errors() {
        let dims = [4, 4, 4];
        assert!(oblique(&Camera::new([0.0; 3]), dims, [1.0; 3]).is_err());
        assert!(oblique(&Camera::new([f64::NAN, 0.0, 1.0]), dims, [1.0; 3]).is_err());
        let mut c = Camera::new([0.0, 0.0, 1.0]);
        c.up = Some([0.0, 0.0, 2.0]);
        assert!(oblique(&c, dims, [1.0; 3]).is_err());
        let mut c = Camera::new([0.0, 0.0, 1.0]);
        c.pixel_spacing = Some(0.0);
        assert!(oblique(&c, dims, [1.0; 3]).is_err());
        let mut c = Camera::new([0.0, 0.0, 1.0]);
        c.unit_distance = Some(-1.0);
        assert!(oblique(&c, dims, [1.0; 3]).is_err());
        let mut c = Camera::new([0.0, 0.0, 1.0]);
        c.size = Some((0, 3));
        assert!(oblique(&c, dims, [1.0; 3]).is_err());
    }
}
