//! What every backend renders: the parameters, the view set-up (SPEC 3's
//! table of image axes), image regions, the frame, and the backend trait.

use crate::correction::Correction;
use crate::image::Image;
use crate::shading::Phong;
use crate::tf::TransferFunction;
use crate::volume::Volume;
use std::fmt;
use std::str::FromStr;

/// The six axis-aligned views (SPEC 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    /// Looking along +z.
    PosZ,
    /// Looking along -z.
    NegZ,
    /// Looking along +x.
    PosX,
    /// Looking along -x.
    NegX,
    /// Looking along +y.
    PosY,
    /// Looking along -y.
    NegY,
}

impl View {
    /// Every view.
    pub const ALL: [View; 6] = [View::PosZ, View::NegZ, View::PosX, View::NegX, View::PosY, View::NegY];

    /// The CLI name (`+z`, `-x`, ...).
    pub fn name(self) -> &'static str {
        match self {
            View::PosZ => "+z",
            View::NegZ => "-z",
            View::PosX => "+x",
            View::NegX => "-x",
            View::PosY => "+y",
            View::NegY => "-y",
        }
    }

    /// The principal (depth) axis: 0 = x, 1 = y, 2 = z.
    pub fn axis(self) -> usize {
        match self {
            View::PosX | View::NegX => 0,
            View::PosY | View::NegY => 1,
            View::PosZ | View::NegZ => 2,
        }
    }

    /// True when the view looks along the positive axis.
    pub fn positive(self) -> bool {
        matches!(self, View::PosX | View::PosY | View::PosZ)
    }

    /// Image column and row axes, and whether the column runs backwards
    /// (SPEC 3's table: column × row = view direction).
    fn image_axes(self) -> (usize, bool, usize) {
        match self {
            View::PosZ => (0, false, 1),
            View::NegZ => (0, true, 1),
            View::PosX => (1, false, 2),
            View::NegX => (1, true, 2),
            View::PosY => (2, false, 0),
            View::NegY => (2, true, 0),
        }
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<View, String> {
        View::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| format!("unknown view '{s}': use +z, -z, +x, -x, +y or -y"))
    }
}

/// One image axis or the depth axis mapped onto the volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisMap {
    /// Which volume axis.
    pub axis: usize,
    /// Number of lattice points along it.
    pub len: usize,
    /// Signed stride in voxels per step along the image / depth index.
    pub stride: isize,
    /// Physical spacing of the volume axis.
    pub spacing: f64,
}

/// Index arithmetic mapping (column, row, slice-in-view-order) onto the
/// volume: `voxel = origin + col·col.stride + row·row.stride + m·depth.stride`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewGeometry {
    /// Image columns (left to right).
    pub col: AxisMap,
    /// Image rows (top to bottom).
    pub row: AxisMap,
    /// Slices from the viewer (m = 0 nearest).
    pub depth: AxisMap,
    /// Linear index of (0, 0, 0) in view coordinates.
    pub origin: isize,
}

impl ViewGeometry {
    /// The geometry of `view` for a volume of `dims` and `spacing`.
    pub fn new(view: View, dims: [usize; 3], spacing: [f64; 3]) -> ViewGeometry {
        let strides = [1isize, dims[0] as isize, (dims[0] * dims[1]) as isize];
        let (ca, crev, ra) = view.image_axes();
        let da = view.axis();
        let mut origin = 0isize;
        let mut map = |axis: usize, reverse: bool| {
            let len = dims[axis];
            let mut stride = strides[axis];
            if reverse {
                origin += (len as isize - 1) * stride;
                stride = -stride;
            }
            AxisMap { axis, len, stride, spacing: spacing[axis] }
        };
        let col = map(ca, crev);
        let row = map(ra, false);
        let depth = map(da, !view.positive());
        ViewGeometry { col, row, depth, origin }
    }

    /// Image width × height.
    pub fn image_size(&self) -> (usize, usize) {
        (self.col.len, self.row.len)
    }

    /// Linear voxel index of view coordinates.
    #[inline]
    pub fn voxel(&self, col: usize, row: usize, m: usize) -> usize {
        (self.origin + col as isize * self.col.stride + row as isize * self.row.stride + m as isize * self.depth.stride)
            as usize
    }
}

/// A rectangle of the image (the unit of work for threads and ranks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

/// Everything a backend needs besides the volume and the TF.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Samples per cell, N ≥ 1.
    pub oversample: usize,
    /// Opacity correction mode.
    pub correction: Correction,
    /// Blinn-Phong shading on or off.
    pub shading: bool,
    /// Shading coefficients.
    pub phong: Phong,
    /// Early ray termination (T < 1e-4).
    pub ert: bool,
    /// Empty-space skipping (never changes the image).
    pub skipping: bool,
    /// The view.
    pub view: View,
    /// Background colour.
    pub background: [f32; 3],
    /// Normalisation override: the value mapped to s = 0.
    pub lo: Option<f64>,
    /// Normalisation override: the value mapped to s = 1.
    pub hi: Option<f64>,
    /// The part of the image to render; `None` for all of it.
    pub region: Option<Region>,
    /// Worker threads; `None` for all cores.
    pub threads: Option<usize>,
}

impl Default for RenderParams {
    fn default() -> RenderParams {
        RenderParams {
            oversample: 1,
            correction: Correction::Ctf,
            shading: true,
            phong: Phong::default(),
            ert: true,
            skipping: true,
            view: View::PosZ,
            background: [0.0; 3],
            lo: None,
            hi: None,
            region: None,
            threads: None,
        }
    }
}

/// Early ray termination threshold on the transparency (SPEC 6).
pub const ERT_THRESHOLD: f32 = 1e-4;

/// Render errors (bad parameters; a backend's own failures).
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A parameter is out of range.
    #[error("{0}")]
    Params(String),
    /// A backend failed.
    #[error("{0}")]
    Backend(String),
}

impl RenderParams {
    /// Checks the parameters against the volume; returns the image size.
    pub fn validate(&self, vol: &Volume) -> Result<(usize, usize), RenderError> {
        if self.oversample == 0 {
            return Err(RenderError::Params("oversampling N must be at least 1, got 0".into()));
        }
        if self.oversample > 4096 {
            return Err(RenderError::Params(format!(
                "oversampling N = {} is too large (at most 4096)",
                self.oversample
            )));
        }
        for v in [self.lo, self.hi].into_iter().flatten() {
            if !v.is_finite() {
                return Err(RenderError::Params(format!("--lo/--hi must be finite, got {v}")));
            }
        }
        if self.background.iter().any(|c| !c.is_finite()) {
            return Err(RenderError::Params("background must be finite".into()));
        }
        let g = ViewGeometry::new(self.view, vol.dims(), vol.spacing());
        let (w, h) = g.image_size();
        if let Some(r) = self.region {
            if r.width == 0 || r.height == 0 || r.x + r.width > w || r.y + r.height > h {
                return Err(RenderError::Params(format!(
                    "region {}x{}+{}+{} lies outside the {w}x{h} image",
                    r.width, r.height, r.x, r.y
                )));
            }
        }
        Ok((w, h))
    }

    /// `(lo, hi)` in effect for `vol` (SPEC 1 defaults, user overrides).
    pub fn lo_hi(&self, vol: &Volume) -> (f64, f64) {
        let (dlo, dhi) = vol.default_lo_hi();
        (self.lo.unwrap_or(dlo), self.hi.unwrap_or(dhi))
    }

    /// The region to render (the whole image by default).
    pub fn region_or_full(&self, vol: &Volume) -> Region {
        let g = ViewGeometry::new(self.view, vol.dims(), vol.spacing());
        let (w, h) = g.image_size();
        self.region.unwrap_or(Region { x: 0, y: 0, width: w, height: h })
    }
}

/// SPEC 1's normalisation as an affine map plus the `hi == lo` step:
/// `s = clamp(scale·v + offset, 0, 1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalise {
    /// `lo`.
    pub lo: f64,
    /// `hi`.
    pub hi: f64,
}

impl Normalise {
    /// Unclamped `(v - lo) / (hi - lo)`; for `hi == lo` a step at `lo`
    /// (values above map to +1 or more, the rest to 0 or less).
    #[inline]
    pub fn unclamped_f64(&self, v: f64) -> f64 {
        if self.hi == self.lo {
            if v > self.lo {
                1.0
            } else {
                0.0
            }
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// Clamped normalised scalar, f64.
    #[inline]
    pub fn s_f64(&self, v: f64) -> f64 {
        self.unclamped_f64(v).clamp(0.0, 1.0)
    }
}

/// What a render did and how long it took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    /// Wall-clock seconds of the render call.
    pub seconds: f64,
    /// SPEC samples of the rendered region: `(n_a - 1)·N·pixels`.
    pub samples: u64,
    /// Cells (ray × cell) skipped as empty.
    pub cells_skipped: u64,
}

impl Stats {
    /// SPEC samples per second.
    pub fn samples_per_second(&self) -> f64 {
        if self.seconds > 0.0 {
            self.samples as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// A rendered region.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The pixels of `region` (`region.width × region.height`).
    pub image: Image,
    /// Which part of the full image this is.
    pub region: Region,
    /// Full image width.
    pub full_width: usize,
    /// Full image height.
    pub full_height: usize,
    /// Timing and counts.
    pub stats: Stats,
    /// Per-stage device timings (GPU backends).
    pub profile: Option<crate::profile::Profile>,
}

/// One interface for every backend (CPU, Vulkan, cluster).
pub trait Backend {
    /// A short name (`cpu`, `vulkan`).
    fn name(&self) -> &str;
    /// Renders `params.region` (or the whole image) of `vol` through `tf`.
    fn render(&mut self, vol: &Volume, tf: &TransferFunction, params: &RenderParams) -> Result<Frame, RenderError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_follow_spec_table() {
        let dims = [4, 3, 2];
        let idx = |x: usize, y: usize, z: usize| x + 4 * (y + 3 * z);
        let g = ViewGeometry::new(View::PosZ, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (4, 3));
        assert_eq!(g.voxel(1, 2, 1), idx(1, 2, 1));
        let g = ViewGeometry::new(View::NegZ, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(3, 0, 1));
        let g = ViewGeometry::new(View::PosX, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (3, 2));
        assert_eq!(g.voxel(2, 1, 3), idx(3, 2, 1));
        let g = ViewGeometry::new(View::NegX, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(3, 2, 0));
        let g = ViewGeometry::new(View::PosY, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (2, 4));
        assert_eq!(g.voxel(1, 3, 2), idx(3, 2, 1));
        let g = ViewGeometry::new(View::NegY, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(0, 2, 1));
    }

    #[test]
    fn view_names_round_trip() {
        for v in View::ALL {
            assert_eq!(v.name().parse::<View>().unwrap(), v);
        }
    }
}
