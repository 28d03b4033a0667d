//! The conformance suite runner (`../shared/conformance/cases.json`): every
//! case rendered by a backend and compared with its float64 image.

use crate::correction::Correction;
use crate::image_io::read_npy_capped;
use crate::render::rays::DEFAULT_FOV;
use crate::render::{Backend, Blend, Camera, Cuts, Pinhole, Projection, RenderParams, View, ViewSpec};
use crate::tf::{self, TfValues};
use crate::volume::{self, DType, LoadOptions};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One case of `cases.json`. A key the runner does not know is an error
/// (a backend that skipped it would only show up as a wrong image); the
/// informative keys of the suites' READMEs are read and ignored.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Case name.
    pub name: String,
    /// Raw volume path, relative to the suite folder.
    pub volume: String,
    /// `[X, Y, Z]`.
    pub dims: [usize; 3],
    /// Voxel type name.
    pub dtype: String,
    /// Spacing.
    pub spacing: [f64; 3],
    /// TF file, relative to the suite folder.
    pub tf: String,
    /// `s` or `data`.
    pub tf_values: String,
    /// Over-sampling.
    #[serde(rename = "N")]
    pub n: usize,
    /// Correction name.
    pub correction: String,
    /// Shading on.
    pub shading: bool,
    /// ERT on.
    pub ert: bool,
    /// Axis view name (axis cases).
    #[serde(default)]
    pub view: Option<String>,
    /// View direction (oblique cases, SPEC 7), physical, not normalised.
    #[serde(default)]
    pub view_dir: Option<[f64; 3]>,
    /// Image up vector (oblique cases; null: SPEC 7's default down).
    #[serde(default)]
    pub up: Option<[f64; 3]>,
    /// Pixel spacing (oblique cases).
    #[serde(default)]
    pub pixel_spacing: Option<f64>,
    /// Image size `[W, H]` (oblique cases).
    #[serde(default)]
    pub size: Option<[usize; 2]>,
    /// Opacity unit distance (oblique cases).
    #[serde(default)]
    pub unit_distance: Option<f64>,
    /// `orthographic` (default) or `perspective` (SPEC 10).
    #[serde(default)]
    pub projection: Option<String>,
    /// The eye (perspective; null: SPEC 10's default eye).
    #[serde(default)]
    pub eye: Option<[f64; 3]>,
    /// The look-at point (with an eye; null: the box centre).
    #[serde(default)]
    pub look_at: Option<[f64; 3]>,
    /// Vertical field of view, degrees (null: 30).
    #[serde(default)]
    pub fov: Option<f64>,
    /// Crop box `[x0, x1, y0, y1, z0, z1]`, index units (SPEC 11).
    #[serde(default)]
    pub crop: Option<[f64; 6]>,
    /// Clip planes `[px, py, pz, nx, ny, nz]` (SPEC 11).
    #[serde(default)]
    pub clip_planes: Vec<[f64; 6]>,
    /// `composite` (default), `mip`, `minip` or `average` (SPEC 12).
    #[serde(default)]
    pub blend: Option<String>,
    /// Background colour.
    pub background: [f32; 3],
    /// Normalisation low end.
    pub lo: f64,
    /// Normalisation high end.
    pub hi: f64,
    /// Expected `.npy`, relative to the suite folder.
    pub expected: String,
    /// Expected width.
    pub image_width: usize,
    /// Expected height.
    pub image_height: usize,
    /// Max absolute difference per channel.
    pub tolerance: f64,
    /// Informative only (the suites' READMEs): read and ignored.
    #[serde(default, rename = "f32_reference_drift")]
    _f32_reference_drift: serde::de::IgnoredAny,
    #[serde(default, rename = "f32_drift")]
    _f32_drift: serde::de::IgnoredAny,
    #[serde(default, rename = "geometry")]
    _geometry: serde::de::IgnoredAny,
    #[serde(default, rename = "boundary_sensitivity")]
    _boundary_sensitivity: serde::de::IgnoredAny,
    #[serde(default, rename = "mean_alpha")]
    _mean_alpha: serde::de::IgnoredAny,
    #[serde(default, rename = "max_alpha")]
    _max_alpha: serde::de::IgnoredAny,
    #[serde(default, rename = "min_alpha")]
    _min_alpha: serde::de::IgnoredAny,
    #[serde(default, rename = "view_dir_nominal")]
    _view_dir_nominal: serde::de::IgnoredAny,
    #[serde(default, rename = "eye_nominal")]
    _eye_nominal: serde::de::IgnoredAny,
    #[serde(default, rename = "crop_nominal")]
    _crop_nominal: serde::de::IgnoredAny,
    #[serde(default, rename = "clip_planes_nominal")]
    _clip_planes_nominal: serde::de::IgnoredAny,
    #[serde(default, rename = "min_margin")]
    _min_margin: serde::de::IgnoredAny,
    #[serde(default, rename = "nudges")]
    _nudges: serde::de::IgnoredAny,
    #[serde(default, rename = "rays_near_bounds")]
    _rays_near_bounds: serde::de::IgnoredAny,
}

#[derive(Deserialize)]
struct Suite {
    cases: Vec<Case>,
}

/// The outcome of one case.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Largest absolute difference per channel (infinite on a shape
    /// mismatch or a non-finite value).
    pub max_diff: f64,
    /// Allowed difference.
    pub tolerance: f64,
    /// Why the case could not run or failed outright.
    pub error: Option<String>,
}

impl CaseResult {
    /// True when the case passed.
    pub fn passed(&self) -> bool {
        self.error.is_none() && self.max_diff <= self.tolerance
    }
}

/// Reads `cases.json`; returns the suite folder and the cases.
pub fn load_cases(path: &Path) -> Result<(PathBuf, Vec<Case>), String> {
    let text = crate::input::read_text(path, crate::input::MAX_TEXT).map_err(|e| format!("{}: {e}", path.display()))?;
    let suite: Suite =
        serde_json::from_str(&text).map_err(|e| format!("{}: not a conformance suite: {e}", path.display()))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok((base, suite.cases))
}

/// The render parameters a case asks for.
pub fn case_params(case: &Case) -> Result<RenderParams, String> {
    Ok(RenderParams {
        oversample: case.n,
        correction: case.correction.parse::<Correction>()?,
        shading: case.shading,
        ert: case.ert,
        view: case_view(case)?,
        background: case.background,
        lo: Some(case.lo),
        hi: Some(case.hi),
        projection: case_projection(case)?,
        cuts: Cuts { crop: case.crop, planes: case.clip_planes.clone(), ..Cuts::default() },
        blend: case.blend.as_deref().map_or(Ok(Blend::Composite), str::parse)?,
        ..RenderParams::default()
    })
}

/// The projection of a case (`eye`, `look_at` and `fov` only in
/// perspective).
fn case_projection(case: &Case) -> Result<Projection, String> {
    match case.projection.as_deref() {
        None | Some("orthographic") => {
            if case.eye.is_some() || case.look_at.is_some() || case.fov.is_some() {
                return Err(format!("case {}: eye, look_at and fov are for perspective cases", case.name));
            }
            Ok(Projection::Orthographic)
        }
        Some("perspective") => Ok(Projection::Perspective(Pinhole {
            fov: case.fov.unwrap_or(DEFAULT_FOV),
            eye: case.eye,
            look_at: case.look_at,
        })),
        Some(other) => Err(format!("case {}: unknown projection '{other}'", case.name)),
    }
}

/// The view of a case: `view` (axis) or `view_dir` and its options.
fn case_view(case: &Case) -> Result<ViewSpec, String> {
    // A perspective case with an eye has no direction of its own.
    let dir = match (case.view_dir, case.eye) {
        (None, Some(_)) => Some([0.0, 0.0, 1.0]),
        (d, _) => d,
    };
    match (&case.view, dir) {
        (Some(v), None) => Ok(ViewSpec::Axis(v.parse::<View>()?)),
        (None, Some(dir)) => Ok(ViewSpec::Oblique(Camera {
            dir,
            up: case.up,
            size: case.size.map(|[w, h]| (w, h)),
            pixel_spacing: case.pixel_spacing,
            unit_distance: case.unit_distance,
        })),
        _ => Err(format!("case {}: needs exactly one of 'view' and 'view_dir'", case.name)),
    }
}

/// Renders one case with `backend` and compares it with the expected image.
pub fn run_case(backend: &mut dyn Backend, base: &Path, case: &Case) -> CaseResult {
    let mut result =
        CaseResult { name: case.name.clone(), max_diff: f64::INFINITY, tolerance: case.tolerance, error: None };
    match compare(backend, base, case) {
        Ok(d) => result.max_diff = d,
        Err(e) => result.error = Some(e),
    }
    result
}

fn compare(backend: &mut dyn Backend, base: &Path, case: &Case) -> Result<f64, String> {
    let dtype = DType::parse(&case.dtype).ok_or_else(|| format!("unknown dtype '{}'", case.dtype))?;
    let opts =
        LoadOptions { dims: Some(case.dims), dtype: Some(dtype), spacing: Some(case.spacing), ..Default::default() };
    let vol = volume::load(&base.join(&case.volume), &opts).map_err(|e| e.to_string())?;
    let values: TfValues = case.tf_values.parse()?;
    let (tf, _warnings) =
        tf::load_as(&base.join(&case.tf), Some(values), case.lo, case.hi).map_err(|e| e.to_string())?;
    let params = case_params(case)?;
    // The expected image first, bounded by the case's own size (float64
    // RGBA and a generous header): a FIFO, a device or a huge file is a
    // broken case, refused before anything is rendered.
    let max = (case.image_width as u64)
        .saturating_mul(case.image_height as u64)
        .saturating_mul(4 * 8)
        .saturating_add(1 << 20);
    let (shape, want) = read_npy_capped(&base.join(&case.expected), max).map_err(|e| e.to_string())?;
    let frame = backend.render(&vol, &tf, &params).map_err(|e| e.to_string())?;
    // A non-finite expected value would make every comparison false (NaN)
    // and so pass any image: it is a broken case, not a pass.
    if let Some(i) = want.iter().position(|w| !w.is_finite()) {
        return Err(format!("{}: expected image holds a non-finite value at index {i}", case.expected));
    }
    if !(case.tolerance.is_finite() && case.tolerance >= 0.0) {
        return Err(format!("tolerance {} is not a finite non-negative number", case.tolerance));
    }
    let img = &frame.image;
    if shape != [case.image_height, case.image_width, 4]
        || img.width != case.image_width
        || img.height != case.image_height
    {
        return Err(format!(
            "shape: rendered {}x{}, expected {shape:?} (case says {}x{})",
            img.width, img.height, case.image_width, case.image_height
        ));
    }
    let got = img.over_background(case.background);
    let mut max = 0.0f64;
    for (g, w) in got.iter().flatten().zip(&want) {
        if !g.is_finite() {
            return Err("rendered a non-finite value".into());
        }
        max = max.max((*g as f64 - *w as f64).abs());
    }
    Ok(max)
}
