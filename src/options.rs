//! The user's options, typed, checked the one way the command line and the
//! Python module both check them: raw-file loading options, the view (axis,
//! direction, angles, camera options, anatomical views), the render
//! parameters, the choice of transfer function and the warning an empty
//! frame deserves. Messages name the command-line options (`--view-dir`),
//! so a mistake reads the same wherever it was made.

use crate::correction::Correction;
use crate::render::rays::DEFAULT_FOV;
use crate::render::{
    Anatomical, Blend, Camera, Cuts, Frame, Normalise, Pinhole, Projection, RenderParams, View, ViewSpec,
};
use crate::tf::{self, TfError, TransferFunction};
use crate::volume::{DType, Endian, LoadOptions, Volume};
use std::path::{Path, PathBuf};

/// Most worker threads `--threads` accepts (more only thrash the machine).
pub const MAX_THREADS: usize = 1024;

/// How to read a volume file (`--dims`, `--dtype`, ...), before checking.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VolumeOptions {
    /// Raw volume size X, Y, Z.
    pub dims: Option<[usize; 3]>,
    /// Raw voxel type by name (`u8`, `uint16`, ...).
    pub dtype: Option<String>,
    /// Raw byte order (default little).
    pub endian: Option<Endian>,
    /// Bytes to skip at the start of a raw file.
    pub header: Option<u64>,
    /// Physical voxel spacing, overriding the file's.
    pub spacing: Option<[f64; 3]>,
    /// A detached NRRD header may name a data file outside its folder.
    pub allow_external_data: bool,
    /// The 0-based frame of a 4-D volume (default: the first).
    pub frame: Option<usize>,
    /// The DICOM series to load from a folder holding several.
    pub series: Option<String>,
    /// A DICOM series with uneven slice gaps loads, spaced by the mean gap.
    pub allow_uneven: bool,
}

impl VolumeOptions {
    /// The loader's options for `path`, checked against its format: the
    /// raw-only options on a file whose header gives its layout are refused
    /// (they would be silently ignored).
    pub fn load_options(&self, path: &Path) -> Result<LoadOptions, String> {
        // Every format but raw (NRRD, NIfTI and its pairs, MetaImage,
        // DICOM files and folders) states its own layout.
        if !crate::volume::is_raw(path) {
            let given: Vec<&str> = [
                (self.dims.is_some(), "--dims"),
                (self.dtype.is_some(), "--dtype"),
                (self.endian.is_some(), "--endian"),
                (self.header.is_some(), "--header"),
            ]
            .iter()
            .filter(|(g, _)| *g)
            .map(|(_, n)| *n)
            .collect();
            if !given.is_empty() {
                return Err(format!(
                    "{}: {} apply to raw files only; this file's header gives its layout",
                    path.display(),
                    given.join(", ")
                ));
            }
        }
        let dtype = match &self.dtype {
            Some(d) => Some(
                DType::parse(d)
                    .ok_or_else(|| format!("{}: unknown dtype '{d}': use u8, u16, i16 or f32", path.display()))?,
            ),
            None => None,
        };
        Ok(LoadOptions {
            dims: self.dims,
            dtype,
            endian: self.endian.unwrap_or_default(),
            header: self.header.unwrap_or(0),
            spacing: self.spacing,
            allow_external_data: self.allow_external_data,
            planes: None,
            frame: self.frame,
            series: self.series.clone(),
            allow_uneven: self.allow_uneven,
        })
    }
}

/// The view as the user gives it: an axis, a direction or two angles, and
/// the camera options.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewOptions {
    /// Axis view by name (`+z`, `-x`, ...) or an anatomical one
    /// (`anterior`, ...); default `+z`.
    pub view: Option<String>,
    /// Any view direction, physical space (SPEC 7).
    pub view_dir: Option<[f64; 3]>,
    /// Degrees from +x toward +y.
    pub azimuth: Option<f64>,
    /// Degrees toward +z.
    pub elevation: Option<f64>,
    /// Image up vector.
    pub up: Option<[f64; 3]>,
    /// Image size in pixels, width and height.
    pub size: Option<(usize, usize)>,
    /// Pixel spacing, physical units.
    pub pixel_spacing: Option<f64>,
    /// Physical length over which a TF opacity applies.
    pub opacity_unit_distance: Option<f64>,
    /// `orthographic` (default) or `perspective` (SPEC 10).
    pub projection: Option<String>,
    /// Vertical field of view, degrees (perspective; default 30).
    pub fov: Option<f64>,
    /// The eye, physical (perspective).
    pub eye: Option<[f64; 3]>,
    /// The point the eye looks at (with an eye; default the box centre).
    pub look_at: Option<[f64; 3]>,
}

/// `x,y,z` as the command line writes a vector.
fn vec3_text(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

impl ViewOptions {
    /// The projection, with the combinations SPEC 10 allows: an eye, a
    /// look-at point and a field of view only in perspective; an eye
    /// instead of a direction, a look-at point only with an eye; no pixel
    /// spacing in perspective.
    pub fn projection(&self) -> Result<Projection, String> {
        let direction =
            self.view.is_some() || self.view_dir.is_some() || self.azimuth.is_some() || self.elevation.is_some();
        for (name, v) in [("--eye", self.eye), ("--look-at", self.look_at)] {
            if let Some(v) = v.filter(|v| v.iter().any(|c| !c.is_finite())) {
                return Err(format!("{name} '{}': expected X,Y,Z, three finite numbers", vec3_text(v)));
            }
        }
        match self.projection.as_deref().unwrap_or("orthographic") {
            "orthographic" => {
                let given: Vec<&str> = [
                    (self.eye.is_some(), "--eye"),
                    (self.look_at.is_some(), "--look-at"),
                    (self.fov.is_some(), "--fov"),
                ]
                .iter()
                .filter(|(g, _)| *g)
                .map(|(_, n)| *n)
                .collect();
                if !given.is_empty() {
                    let verb = if given.len() == 1 { "needs" } else { "need" };
                    return Err(format!("{} {verb} --projection perspective", given.join(", ")));
                }
                Ok(Projection::Orthographic)
            }
            "perspective" => {
                if self.pixel_spacing.is_some() {
                    return Err("--pixel-spacing is for orthographic views; a perspective view takes --fov".into());
                }
                if self.eye.is_some() && direction {
                    return Err("--eye gives the view direction (toward --look-at or the box centre): drop --view, \
                         --view-dir and --azimuth/--elevation"
                        .into());
                }
                if self.look_at.is_some() && self.eye.is_none() {
                    return Err("--look-at needs --eye".into());
                }
                let fov = self.fov.unwrap_or(DEFAULT_FOV);
                if !(fov.is_finite() && fov > 0.0 && fov < 160.0) {
                    return Err(format!("--fov {fov}: must lie in (0, 160) degrees"));
                }
                Ok(Projection::Perspective(Pinhole { fov, eye: self.eye, look_at: self.look_at }))
            }
            other => Err(format!("--projection '{other}': use orthographic or perspective")),
        }
    }

    /// The view: an axis view where nothing else is asked, else a camera.
    pub fn view_spec(&self) -> Result<ViewSpec, String> {
        let angles = self.azimuth.is_some() || self.elevation.is_some();
        if self.view.is_some() && (self.view_dir.is_some() || angles) {
            return Err("--view cannot be combined with --view-dir or --azimuth/--elevation".into());
        }
        if self.view_dir.is_some() && angles {
            return Err("--view-dir cannot be combined with --azimuth/--elevation".into());
        }
        for (name, v) in [("--up", self.up), ("--view-dir", self.view_dir)] {
            if let Some(v) = v.filter(|v| v.iter().any(|c| !c.is_finite())) {
                return Err(format!("{name} '{}': expected X,Y,Z, three finite numbers", vec3_text(v)));
            }
        }
        let dir = if let Some(d) = self.view_dir {
            if d.iter().all(|&c| c == 0.0) {
                return Err(format!("--view-dir '{}': the direction must not be zero", vec3_text(d)));
            }
            Some(d)
        } else if angles {
            let (a, e) = (self.azimuth.unwrap_or(0.0), self.elevation.unwrap_or(0.0));
            if !a.is_finite() || !e.is_finite() || !(-90.0..=90.0).contains(&e) {
                return Err(format!(
                    "--azimuth {a} --elevation {e}: angles must be finite, elevation within [-90, 90]"
                ));
            }
            if e.abs() == 90.0 && self.up.is_none() {
                return Err(format!("--elevation {e} looks along z: give an --up"));
            }
            // Exactly ±z at the poles (the angles' cosines are not exactly 0).
            Some(if e.abs() == 90.0 { [0.0, 0.0, e.signum()] } else { Camera::direction_of_angles(a, e) })
        } else {
            None
        };
        if let Some((w, h)) = self.size.filter(|&(w, h)| w == 0 || h == 0) {
            return Err(format!("--size '{w},{h}': expected W,H, two positive whole numbers"));
        }
        for (name, v) in
            [("--pixel-spacing", self.pixel_spacing), ("--opacity-unit-distance", self.opacity_unit_distance)]
        {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{name} {v:?}: must be a positive number"));
            }
        }
        if let Some(a) = self.view.as_deref().and_then(|v| v.parse::<Anatomical>().ok()) {
            if self.up.is_some() {
                return Err(format!("--view {}: an anatomical view sets its own up; drop --up", a.name()));
            }
            let options = Camera {
                dir: [0.0, 0.0, 1.0],
                up: None,
                size: self.size,
                pixel_spacing: self.pixel_spacing,
                unit_distance: self.opacity_unit_distance,
            };
            return Ok(ViewSpec::Anatomical(a, options));
        }
        let axis = self
            .view
            .as_deref()
            .unwrap_or("+z")
            .parse::<View>()
            .map_err(|e| format!("{e}, or anterior, posterior, left, right, superior, inferior"))?;
        let camera_options = self.up.is_some()
            || self.size.is_some()
            || self.pixel_spacing.is_some()
            || self.opacity_unit_distance.is_some();
        if dir.is_none() && !camera_options {
            return Ok(ViewSpec::Axis(axis));
        }
        // With camera options, an axis view means exactly --view-dir ±e_a.
        let dir = dir.unwrap_or_else(|| Camera::of_view(axis).dir);
        Ok(ViewSpec::Oblique(Camera {
            dir,
            up: self.up,
            size: self.size,
            pixel_spacing: self.pixel_spacing,
            unit_distance: self.opacity_unit_distance,
        }))
    }
}

/// The render options as the user gives them (the TF and the backend
/// apart).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Samples per cell; `None` for the command's default.
    pub oversample: Option<usize>,
    /// Correction by name; `None` for the command's default.
    pub correction: Option<String>,
    /// Blinn-Phong shading.
    pub shading: bool,
    /// Early ray termination.
    pub ert: bool,
    /// Empty-space skipping.
    pub skipping: bool,
    /// The view.
    pub view: ViewOptions,
    /// Background colour, each in [0, 1].
    pub background: [f32; 3],
    /// Value mapped to s = 0.
    pub lo: Option<f64>,
    /// Value mapped to s = 1.
    pub hi: Option<f64>,
    /// Worker threads; `None` for all cores.
    pub threads: Option<usize>,
    /// Crop box `[x0, x1, y0, y1, z0, z1]`, lattice index units.
    pub crop: Option<[f64; 6]>,
    /// Crop box in the file's RAS millimetres `[r0, r1, a0, a1, s0, s1]`.
    pub crop_ras: Option<[f64; 6]>,
    /// Clip planes `[px, py, pz, nx, ny, nz]` (physical point and normal;
    /// the side the normal points to is kept).
    pub clip: Vec<[f64; 6]>,
    /// A slab of this thickness about the look-at point (or the box
    /// centre), perpendicular to the view.
    pub slab: Option<f64>,
    /// `composite` (default), `mip`, `minip` or `average`.
    pub blend: Option<String>,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            oversample: None,
            correction: None,
            shading: true,
            ert: true,
            skipping: true,
            view: ViewOptions::default(),
            background: [0.0; 3],
            lo: None,
            hi: None,
            threads: None,
            crop: None,
            crop_ras: None,
            clip: vec![],
            slab: None,
            blend: None,
        }
    }
}

impl RenderOptions {
    /// The parameters, with `default_n` / `default_mode` where not given.
    pub fn params(&self, default_n: usize, default_mode: Correction) -> Result<RenderParams, String> {
        let correction = match &self.correction {
            Some(c) => c.parse::<Correction>()?,
            None => default_mode,
        };
        let view = self.view.view_spec()?;
        let b = self.background;
        if b.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(format!("--background '{},{},{}': expected R,G,B with each in [0, 1]", b[0], b[1], b[2]));
        }
        if let Some(t) = self.threads.filter(|t| !(1..=MAX_THREADS).contains(t)) {
            return Err(format!("--threads {t}: must be between 1 and {MAX_THREADS}"));
        }
        let oversample = self.oversample.unwrap_or(default_n);
        if oversample == 0 {
            return Err("-N must be at least 1, got 0".into());
        }
        let projection = self.view.projection()?;
        if self.crop_ras.is_some() && !self.clip.is_empty() {
            return Err("--crop-ras becomes six clip planes: it does not combine with --clip".into());
        }
        let cuts = Cuts { crop: self.crop, planes: self.clip.clone(), slab: self.slab, crop_ras: self.crop_ras };
        cuts.validate()?;
        let blend = match &self.blend {
            Some(b) => b.parse::<Blend>().map_err(|e| format!("--blend: {e}"))?,
            None => Blend::Composite,
        };
        Ok(RenderParams {
            oversample,
            correction,
            shading: self.shading,
            ert: self.ert,
            skipping: self.skipping,
            view,
            background: b,
            lo: self.lo,
            hi: self.hi,
            threads: self.threads,
            projection,
            cuts,
            blend,
            ..RenderParams::default()
        })
    }
}

/// Which transfer function: a file (with a preset name and rescaling for
/// a file of ParaView presets), a window and level, or a built-in preset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfOptions {
    /// A TF file (SPEC JSON or ParaView).
    pub tf: Option<PathBuf>,
    /// The preset called this in a file of many.
    pub tf_name: Option<String>,
    /// Rescale a ParaView map's x range onto `[lo, hi]`.
    pub tf_rescale: Option<bool>,
    /// A built-in preset by name (ocray's, or 3D Slicer's in data values).
    pub tf_preset: Option<String>,
    /// A grey ramp's window width (with `level`), data values.
    pub window: Option<f64>,
    /// The window's centre.
    pub level: Option<f64>,
}

/// Why no TF could be had.
#[derive(Debug, thiserror::Error)]
pub enum TfChoiceError {
    /// The TF file's own error (unreadable, not JSON, bad points).
    #[error(transparent)]
    File(#[from] TfError),
    /// A bad choice: an unknown preset, a bad window, options that clash.
    #[error("{0}")]
    Input(String),
}

impl TfOptions {
    /// The TF for `vol` with the normalisation `lo, hi` (data-value TFs
    /// are mapped with it), `default` the preset where none is chosen; with
    /// the file's warnings (each naming the file).
    pub fn transfer_function(
        &self,
        vol: &Volume,
        lo: f64,
        hi: f64,
        default: &str,
    ) -> Result<(TransferFunction, Vec<String>), TfChoiceError> {
        self.transfer_function_with(lo, hi, default, |norm| crate::render::auto_tf(vol, norm))
    }

    /// [`TfOptions::transfer_function`] with `auto` making the `auto` TF
    /// under a normalisation: for a volume held in parts (a cluster's
    /// slabs), whose histogram is summed over the parts.
    pub fn transfer_function_with(
        &self,
        lo: f64,
        hi: f64,
        default: &str,
        auto: impl FnOnce(&Normalise) -> Result<TransferFunction, TfError>,
    ) -> Result<(TransferFunction, Vec<String>), TfChoiceError> {
        let input = |m: &str| Err(TfChoiceError::Input(m.into()));
        // The command line's parser refuses these before; other callers here.
        if self.tf.is_some() && self.tf_preset.is_some() {
            return input("--tf cannot be combined with --tf-preset");
        }
        if self.tf.is_none() && (self.tf_name.is_some() || self.tf_rescale.is_some()) {
            return input("--tf-name and --tf-rescale need --tf");
        }
        if self.window.is_some() != self.level.is_some() {
            return input("--window and --level go together");
        }
        if self.window.is_some() && (self.tf.is_some() || self.tf_preset.is_some()) {
            return input("--window/--level cannot be combined with --tf or --tf-preset");
        }
        if let Some(path) = &self.tf {
            let read = tf::TfRead { values: None, name: self.tf_name.clone(), rescale: self.tf_rescale };
            return Ok(tf::load_with(path, &read, lo, hi)?);
        }
        if let (Some(w), Some(l)) = (self.window, self.level) {
            let tf =
                tf::window_level(w, l, lo, hi).map_err(|e| TfChoiceError::Input(format!("--window/--level: {e}")))?;
            return Ok((tf, vec![]));
        }
        let name = self.tf_preset.as_deref().unwrap_or(default);
        Ok((tf_preset_with(name, lo, hi, auto)?, vec![]))
    }
}

/// Parses `X,Y,Z` (finite numbers) for option `name`, as the command line
/// writes a vector.
pub fn parse_vec3(name: &str, text: &str) -> Result<[f64; 3], String> {
    parse_finite(name, "X,Y,Z", "three", text)
}

/// `K` comma-separated finite numbers for option `name` (`what` names
/// them, `count` says how many in words).
fn parse_finite<const K: usize>(name: &str, what: &str, count: &str, text: &str) -> Result<[f64; K], String> {
    let bad = || format!("{name} '{text}': expected {what}, {count} finite numbers");
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != K {
        return Err(bad());
    }
    let mut out = [0.0f64; K];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad)?;
    }
    Ok(out)
}

/// Parses `W,H` (positive pixel counts) for `--size`.
pub fn parse_size(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--size '{text}': expected W,H, two positive whole numbers");
    let (w, h) = text.split_once(',').ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

/// Parses six comma-separated finite numbers for option `name` (`what`
/// names them).
pub fn parse_six(name: &str, what: &str, text: &str) -> Result<[f64; 6], String> {
    parse_finite(name, what, "six", text)
}

/// Parses `R,G,B` with each in [0, 1] (`--background`).
pub fn parse_rgb(text: &str) -> Result<[f32; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad = || format!("--background '{text}': expected R,G,B with each in [0, 1]");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0f32; 3];
    for (o, p) in out.iter_mut().zip(parts) {
        let v: f32 = p.parse().map_err(|_| bad())?;
        if !(0.0..=1.0).contains(&v) {
            return Err(bad());
        }
        *o = v;
    }
    Ok(out)
}

/// The built-in TF called `name` for `vol`: `auto` (from its histogram),
/// ocray's own (in s), or 3D Slicer's (in data values, mapped with `lo,
/// hi`; any case); else the message listing the names.
pub fn tf_preset(name: &str, vol: &Volume, lo: f64, hi: f64) -> Result<TransferFunction, TfChoiceError> {
    tf_preset_with(name, lo, hi, |norm| crate::render::auto_tf(vol, norm))
}

/// [`tf_preset`] with `auto` making the `auto` TF under a normalisation
/// (see [`TfOptions::transfer_function_with`]).
pub fn tf_preset_with(
    name: &str,
    lo: f64,
    hi: f64,
    auto: impl FnOnce(&Normalise) -> Result<TransferFunction, TfError>,
) -> Result<TransferFunction, TfChoiceError> {
    if name == "auto" {
        return auto(&Normalise { lo, hi }).map_err(|e| TfChoiceError::Input(e.to_string()));
    }
    if let Some(tf) = tf::preset(name) {
        return Ok(tf);
    }
    if let Some(p) = tf::data_presets().iter().find(|p| p.name.eq_ignore_ascii_case(name)) {
        return p.tf(lo, hi).map_err(|e| TfChoiceError::Input(format!("preset {}: {e}", p.name)));
    }
    let names: Vec<&str> = tf::catalogue().into_iter().map(|(n, _, _)| n).collect();
    Err(TfChoiceError::Input(format!("unknown preset '{name}': use one of {}", names.join(", "))))
}

/// The warning a 4-D file opened without a frame deserves: which of its
/// frames is shown (the first), and how to pick another.
pub fn frames_warning(path: &Path, frame: Option<usize>) -> Option<String> {
    let frames = crate::volume::frame_count(path).ok()?;
    (frame.is_none() && frames > 1).then(|| {
        format!("{}: the file holds {frames} volumes; this is frame 0 (--frame T picks another)", path.display())
    })
}

/// The warning a rendered frame deserves, if any: a volume one slice thick
/// along the view has no cell to composite (an empty picture, no error).
pub fn frame_warning(vol: &Volume, frame: &Frame) -> Option<String> {
    (frame.stats.samples == 0 && !frame.image.pixels.is_empty()).then(|| {
        let [x, y, z] = vol.dims();
        format!(
            "the volume is one slice thick along the view's principal axis ({x}x{y}x{z}): no cell to composite, \
             so the picture is empty; choose another view"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_view_unless_camera_options() {
        let v = ViewOptions { view: Some("-x".into()), ..Default::default() };
        assert_eq!(v.view_spec().unwrap(), ViewSpec::Axis(View::NegX));
        let v = ViewOptions { view: Some("-x".into()), size: Some((10, 20)), ..Default::default() };
        assert!(matches!(v.view_spec().unwrap(), ViewSpec::Oblique(c) if c.dir == [-1.0, 0.0, 0.0]));
    }

    #[test]
    fn messages_name_the_options() {
        let zero = ViewOptions { view_dir: Some([0.0; 3]), ..Default::default() };
        assert_eq!(zero.view_spec().unwrap_err(), "--view-dir '0,0,0': the direction must not be zero");
        let bad = ViewOptions { view: Some("diagonal".into()), ..Default::default() };
        assert!(bad.view_spec().unwrap_err().contains("unknown view 'diagonal'"));
        let o = RenderOptions { threads: Some(0), ..Default::default() };
        assert!(o.params(1, Correction::Ctf).unwrap_err().contains("between 1 and"));
        let vol = crate::volume::phantom::figure1([8, 8, 8]);
        assert!(tf_preset("rainbow", &vol, 0.0, 1.0).unwrap_err().to_string().contains("unknown preset 'rainbow'"));
        assert!(tf_preset("ct-bone", &vol, 0.0, 1.0).is_ok());
        let both = TfOptions { tf: Some("a.json".into()), tf_preset: Some("engine".into()), ..Default::default() };
        assert!(matches!(both.transfer_function(&vol, 0.0, 1.0, "auto"), Err(TfChoiceError::Input(_))));
        let nii = VolumeOptions { dims: Some([1, 2, 3]), ..Default::default() };
        assert!(nii.load_options(Path::new("a.nii.gz")).unwrap_err().contains("--dims apply to raw files only"));
    }
}
