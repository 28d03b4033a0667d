//! What a frame is rendered with: the parameters, regions, normalisation
//! and the render errors.

use super::camera::{prepare, Oblique, Setup, ViewSpec};
use super::rays::{Blend, Cuts, Projection, RaySetup};
use super::view::View;
use crate::correction::Correction;
use crate::shading::Phong;
use crate::volume::Volume;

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
    /// The view: an axis view or a camera.
    pub view: ViewSpec,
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
    /// Only the cells `[c0, c1)` along the view, in the set-up's view order
    /// (cell c lies between the c-th and the (c+1)-th slice from the
    /// viewer), for sort-last rendering of slabs: an axis view counts the
    /// slab volume's own cells, an oblique view with `slab` the whole
    /// lattice's; a per-ray view ([`RenderParams::per_ray`], whose rays
    /// need not share an order) the whole lattice's cells between planes
    /// `c` and `c + 1` along the principal axis; `None` for every cell.
    pub cells: Option<(usize, usize)>,
    /// An oblique view of a slab volume (sort-last rendering): where the
    /// volume lies in the whole lattice, whose set-up the view takes (its
    /// pixel grid, principal axis, crossings and faces); `None`: the
    /// volume is the whole lattice. Axis slabs need none: their set-up
    /// does not depend on the depth.
    pub slab: Option<SlabPlacement>,
    /// Orthographic (SPEC 7) or perspective (SPEC 10).
    pub projection: Projection,
    /// The crop box and clip planes (SPEC 11).
    pub cuts: Cuts,
    /// The projection mode (SPEC 12).
    pub blend: Blend,
    /// Sort-last partials of a projection mode: each pixel holds the raw
    /// reduction of the rendered cells, `[s*, count, 0, 0]` (`mip`,
    /// `minip`; `s*` 0 where the count is 0) or `[sum, count, 0, 0]`
    /// (`average`), not the TF colour, so that slabs combine exactly.
    pub partial: bool,
}

/// The part of an oblique view's lattice a volume renders
/// ([`RenderParams::oblique_part`]): the lattice plane that is its first
/// along the principal axis, and the view-order cells to march.
pub type LatticePart = (usize, (usize, usize));

/// Where a slab volume lies in the whole lattice (see
/// [`RenderParams::slab`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SlabPlacement {
    /// The whole lattice's dims.
    pub lattice: [usize; 3],
    /// The whole lattice's plane, along the view's principal axis, that is
    /// the volume's first.
    pub plane0: usize,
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
            view: ViewSpec::Axis(View::PosZ),
            background: [0.0; 3],
            lo: None,
            hi: None,
            region: None,
            threads: None,
            cells: None,
            slab: None,
            projection: Projection::Orthographic,
            cuts: Cuts::default(),
            blend: Blend::Composite,
            partial: false,
        }
    }
}

/// Most pixels an image may have (16 bytes each while rendering).
pub const MAX_PIXELS: usize = 1 << 28;

/// Early ray termination threshold on the transparency (SPEC 6).
pub const ERT_THRESHOLD: f32 = 1e-4;

/// Render errors (bad parameters; a backend's own failures).
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A parameter is out of range (the user's input).
    #[error("{0}")]
    Params(String),
    /// A backend failed or refused in its own way (the Vulkan backend: no
    /// driver, a device without a feature, a failed call, a validation
    /// message); [`BackendFault::is_user_fixable`] tells the set-up the
    /// user can fix from a fault.
    #[error("{0}")]
    Backend(Box<dyn BackendFault>),
    /// The cluster's ranks disagree or one failed (an internal fault).
    #[error("cluster: {0}")]
    Cluster(String),
    /// The CPU backend could not start its threads (an internal fault).
    #[error("cannot start {threads} threads: {source}")]
    Threads {
        /// How many were asked for.
        threads: usize,
        /// Why not.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
}

/// A backend's own error as [`RenderError::Backend`] carries it, so that the
/// backend trait and its error know no backend.
pub trait BackendFault: std::error::Error + Send + Sync + 'static {
    /// True for what the machine's set-up lacks (no driver, a refused
    /// device): the user's to fix, exit 2; a fault is exit 1.
    fn is_user_fixable(&self) -> bool;
    /// The backend's name as `--backend` spells it (`vulkan`).
    fn backend(&self) -> &'static str;
}

impl RenderError {
    /// True when the user can fix it (bad input or set-up): exit 2.
    pub fn is_user_fixable(&self) -> bool {
        match self {
            RenderError::Params(_) => true,
            RenderError::Backend(b) => b.is_user_fixable(),
            RenderError::Threads { .. } | RenderError::Cluster(_) => false,
        }
    }
}

impl RenderParams {
    /// True when the view is marched ray by ray (SPEC 10–12): a perspective
    /// view, cuts or a projection mode other than composite.
    pub fn per_ray(&self) -> bool {
        self.projection != Projection::Orthographic || !self.cuts.is_empty() || self.blend != Blend::Composite
    }

    /// Checks the parameters against the volume; returns the image size.
    pub fn validate(&self, vol: &Volume) -> Result<(usize, usize), RenderError> {
        self.setup(vol).map(|s| s.image_size())
    }

    /// Checks the parameters and prepares the view (SPEC 3 or 7), once.
    pub fn setup(&self, vol: &Volume) -> Result<Setup, RenderError> {
        self.check_scalars()?;
        let setup = prepare(vol, self)?;
        self.check_cells(&setup)?;
        self.check_image(&setup)?;
        Ok(setup)
    }

    /// Checks the parameters against an already prepared `setup` (a test's
    /// forced oblique set-up, say).
    pub fn validate_setup(&self, setup: &Setup) -> Result<(), RenderError> {
        self.check_scalars()?;
        self.check_cells(setup)?;
        self.check_image(setup)
    }

    /// The cells to composite along the view: `cells`, or all of them.
    pub fn cell_range(&self, cells: usize) -> (usize, usize) {
        self.cells.unwrap_or((0, cells))
    }

    /// A cell range lies inside the view's cells; a slab placement goes
    /// with an oblique view.
    fn check_cells(&self, setup: &Setup) -> Result<(), RenderError> {
        if self.slab.is_some() && matches!(setup, Setup::Axis(_)) {
            return Err(RenderError::Params("a slab placement is for oblique views only".into()));
        }
        let Some((c0, c1)) = self.cells else { return Ok(()) };
        let cells = setup.cells();
        if c0 >= c1 || c1 > cells {
            return Err(RenderError::Params(format!("cells {c0}..{c1} are not within the view's {cells} cells")));
        }
        Ok(())
    }

    /// The part of oblique view `o` that `vol` renders: the whole lattice's
    /// plane that is the volume's first along the principal axis (`slab`'s,
    /// or 0), and the view-order cells to march. The volume must be that
    /// part of `o`'s lattice and hold the cells' planes and the ones beside
    /// them that their gradients read.
    pub fn oblique_part(&self, vol: &Volume, o: &Oblique) -> Result<LatticePart, RenderError> {
        let plane0 = self.slab.map_or(0, |s| s.plane0);
        let (a, d) = (o.axis, vol.dims());
        let (k0, k1) = self.cell_range(o.slices().saturating_sub(1));
        let fits = (0..3).all(|i| i == a || d[i] == o.dims[i]) && plane0 + d[a] <= o.dims[a];
        let holds = k0 >= k1 || {
            let (p, q) = (o.plane(k0), o.plane(k1));
            let (lo, hi) = (p.min(q).saturating_sub(1), (p.max(q) + 1).min(o.dims[a] - 1));
            lo >= plane0 && hi < plane0 + d[a]
        };
        if !(fits && holds) {
            return Err(RenderError::Params(format!(
                "a {}x{}x{} volume from plane {plane0} is not the part of the {}x{}x{} lattice that cells {k0}..{k1} of the view need",
                d[0], d[1], d[2], o.dims[0], o.dims[1], o.dims[2]
            )));
        }
        Ok((plane0, (k0, k1)))
    }

    /// The part of per-ray view `r` that `vol` renders: the whole
    /// lattice's plane that is the volume's first along the principal axis
    /// (`slab`'s, or 0), and the lattice cells (between planes `c` and `c +
    /// 1`) to march. The volume must hold the cells' planes and the ones
    /// beside them that their gradients read.
    pub fn rays_part(&self, vol: &Volume, r: &RaySetup) -> Result<LatticePart, RenderError> {
        let o = &r.o;
        let plane0 = self.slab.map_or(0, |s| s.plane0);
        let (a, d) = (o.axis, vol.dims());
        let (c0, c1) = self.cell_range(o.slices().saturating_sub(1));
        let fits = (0..3).all(|i| i == a || d[i] == o.dims[i]) && plane0 + d[a] <= o.dims[a];
        let holds = c0 >= c1 || {
            let (lo, hi) = (c0.saturating_sub(1), (c1 + 1).min(o.dims[a] - 1));
            lo >= plane0 && hi < plane0 + d[a]
        };
        if !(fits && holds) {
            return Err(RenderError::Params(format!(
                "a {}x{}x{} volume from plane {plane0} is not the part of the {}x{}x{} lattice that cells {c0}..{c1} need",
                d[0], d[1], d[2], o.dims[0], o.dims[1], o.dims[2]
            )));
        }
        Ok((plane0, (c0, c1)))
    }

    /// The region to render: `region`, or the whole image of `setup`.
    pub fn region_in(&self, setup: &Setup) -> Region {
        let (w, h) = setup.image_size();
        self.region.unwrap_or(Region { x: 0, y: 0, width: w, height: h })
    }

    /// The checks that need no view.
    pub(crate) fn check_scalars(&self) -> Result<(), RenderError> {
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
        Ok(())
    }

    /// The image's size limit, the region inside it, and the region's
    /// memory.
    fn check_image(&self, setup: &Setup) -> Result<(), RenderError> {
        let (w, h) = setup.image_size();
        if w.saturating_mul(h) > MAX_PIXELS {
            return Err(RenderError::Params(format!(
                "a {w}x{h} image is too large (at most {MAX_PIXELS} pixels); choose a larger pixel spacing or a smaller size"
            )));
        }
        if let Some(r) = self.region {
            if r.width == 0 || r.height == 0 || r.x + r.width > w || r.y + r.height > h {
                return Err(RenderError::Params(format!(
                    "region {}x{}+{}+{} lies outside the {w}x{h} image",
                    r.width, r.height, r.x, r.y
                )));
            }
        }
        // The rendered region and a tile's worth of scratch per pixel:
        // refuse what does not fit rather than abort on the allocation.
        let r = self.region_in(setup);
        let bytes = (r.width as u64).saturating_mul(r.height as u64).saturating_mul(32);
        crate::input::check_memory(bytes, &format!("a {}x{} image", r.width, r.height)).map_err(RenderError::Params)
    }

    /// `(lo, hi)` in effect for `vol` (SPEC 1 defaults, user overrides).
    pub fn lo_hi(&self, vol: &Volume) -> (f64, f64) {
        self.lo_hi_with(vol.default_lo_hi())
    }

    /// [`RenderParams::lo_hi`] with `(dlo, dhi)` as the volume's default.
    pub fn lo_hi_with(&self, (dlo, dhi): (f64, f64)) -> (f64, f64) {
        (self.lo.unwrap_or(dlo), self.hi.unwrap_or(dhi))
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
    /// The f32 `lo` of a backend's map: for the `hi == lo` step rounded
    /// toward −∞, the threshold `t` with `v > t` exactly where `v > lo` in
    /// f64 for every f32 value `v` (nearest rounding would put the f32
    /// values between `lo` and its rounding up on the wrong side of the
    /// step); else rounded to nearest.
    pub fn lo_f32(&self) -> f32 {
        let t = self.lo as f32;
        if self.hi == self.lo && (t as f64) > self.lo {
            t.next_down()
        } else {
            t
        }
    }

    /// The f32 `1 / (hi - lo)` of a backend's map (0 for the step).
    pub fn inv_f32(&self) -> f32 {
        if self.hi != self.lo {
            (1.0 / (self.hi - self.lo)) as f32
        } else {
            0.0
        }
    }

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
