//! Options shared by the commands that load a volume and render it.

use super::{CliError, CliResult};
use clap::{Args, ValueEnum};
use ocray::correction::Correction;
use ocray::options::{RenderOptions, TfOptions, ViewOptions, VolumeOptions};
use ocray::render::{Normalise, RenderParams};
use ocray::tf::{TfError, TransferFunction};
use ocray::volume::{self, phantom, Endian, LoadOptions, Volume};
use std::path::{Path, PathBuf};

/// on / off switches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Enabled.
    #[default]
    On,
    /// Disabled.
    Off,
}

impl OnOff {
    fn get(self) -> bool {
        self == OnOff::On
    }
}

/// Byte order names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EndianArg {
    /// Little-endian.
    Little,
    /// Big-endian.
    Big,
}

/// How to read a volume.
#[derive(Args, Debug, Clone)]
pub struct VolumeArgs {
    /// Raw volume size (not needed when the name says it, e.g. engine_256x256x128_uint8.raw).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"])]
    pub dims: Option<Vec<usize>>,
    /// Raw voxel type: u8|u16|i16|f32 (or uint8, uint16, int16, float32).
    #[arg(long)]
    pub dtype: Option<String>,
    /// Raw byte order (default little).
    #[arg(long, value_enum)]
    pub endian: Option<EndianArg>,
    /// Bytes to skip at the start of a raw file (default 0).
    #[arg(long, value_name = "BYTES")]
    pub header: Option<u64>,
    /// Physical voxel spacing (overrides the file's).
    #[arg(long, num_args = 3, value_names = ["SX", "SY", "SZ"])]
    pub spacing: Option<Vec<f64>>,
    /// Let a detached NRRD header name a data file outside its own folder.
    #[arg(long)]
    pub allow_external_data: bool,
    /// The 0-based frame of a 4-D volume (default: the first).
    #[arg(long, value_name = "T")]
    pub frame: Option<usize>,
    /// The DICOM series to load from a folder holding several.
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
    /// Load a DICOM series with uneven slice gaps, spaced by the mean gap (not resampled).
    #[arg(long)]
    pub allow_uneven: bool,
}

impl VolumeArgs {
    /// Loads `path` with these options; the loader's warnings are printed
    /// when the command has succeeded ([`defer_warnings`]).
    pub fn load(&self, path: &Path) -> CliResult<Volume> {
        let (vol, warnings) = volume::load_with_warnings(path, &self.options(path)?)?;
        defer_warnings(warnings);
        Ok(vol)
    }

    /// The loader's options for `path` (checked against its format).
    pub fn options(&self, path: &Path) -> CliResult<LoadOptions> {
        let opts = VolumeOptions {
            dims: self.dims.as_ref().map(|d| [d[0], d[1], d[2]]),
            dtype: self.dtype.clone(),
            endian: self.endian.map(|e| if e == EndianArg::Big { Endian::Big } else { Endian::Little }),
            header: self.header,
            spacing: self.spacing.as_ref().map(|s| [s[0], s[1], s[2]]),
            allow_external_data: self.allow_external_data,
            frame: self.frame,
            series: self.series.clone(),
            allow_uneven: self.allow_uneven,
        };
        opts.load_options(path).map_err(CliError::input)
    }
}

/// How to render.
#[derive(Args, Debug, Clone)]
pub struct RenderOpts {
    /// Transfer function file (SPEC JSON or ParaView colour map).
    #[arg(long, value_name = "FILE", conflicts_with = "tf_preset")]
    pub tf: Option<PathBuf>,
    /// Built-in transfer function (see `ocray presets`): ocray's own, in s, or 3D Slicer's
    /// (CT-Bone, MR-Default, ...), in data values.
    #[arg(long, value_name = "NAME")]
    pub tf_preset: Option<String>,
    /// The preset called NAME from a --tf file of many (ParaView's ColorMaps.json; `ocray presets
    /// FILE` lists them), applied as ParaView applies a preset (rescaled, see --tf-rescale).
    #[arg(long, value_name = "NAME", requires = "tf")]
    pub tf_name: Option<String>,
    /// Rescale a ParaView colour map's x range onto the data range (default: on with --tf-name,
    /// off otherwise).
    #[arg(long, value_enum, value_name = "on|off", requires = "tf")]
    pub tf_rescale: Option<OnOff>,
    /// A grey ramp over a window of data values (with --level): black and transparent at
    /// level - W/2, white and opacity 1 at level + W/2.
    #[arg(long, value_name = "W", requires = "level", conflicts_with_all = ["tf", "tf_preset"], allow_hyphen_values = true)]
    pub window: Option<f64>,
    /// The centre of --window, in data values.
    #[arg(long, value_name = "L", requires = "window", allow_hyphen_values = true)]
    pub level: Option<f64>,
    /// Samples per cell (over-sampling rate N ≥ 1).
    #[arg(short = 'N', long = "oversample", value_name = "N")]
    pub oversample: Option<usize>,
    /// Opacity correction: none|classic|ctf-quadratic|ctf.
    #[arg(long)]
    pub correction: Option<String>,
    /// Blinn-Phong shading.
    #[arg(long, value_enum, default_value = "on")]
    pub shading: OnOff,
    /// Early ray termination (T < 1e-4).
    #[arg(long, value_enum, default_value = "on")]
    pub ert: OnOff,
    /// Empty-space skipping (never changes the image).
    #[arg(long, value_enum, default_value = "on")]
    pub skipping: OnOff,
    /// Axis view +z|-z|+x|-x|+y|-y (default +z), or a view of the patient as 3D Slicer shows it:
    /// anterior|posterior|left|right|superior|inferior (needs a file that states its orientation).
    #[arg(long, allow_hyphen_values = true)]
    pub view: Option<String>,
    /// Any view direction, physical space (SPEC 7), e.g. 1,0.6,2 or --view-dir=-1,0.2,0.3.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub view_dir: Option<String>,
    /// View direction by azimuth, degrees from +x toward +y (with --elevation).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub azimuth: Option<f64>,
    /// View direction by elevation, degrees toward +z: d = (cos E cos A, cos E sin A, sin E).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub elevation: Option<f64>,
    /// Image up vector (default: SPEC 7's, the axis before the principal one).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Image size in pixels (keeps the pixel spacing and the centre).
    #[arg(long, value_name = "W,H", allow_hyphen_values = true)]
    pub size: Option<String>,
    /// Pixel spacing, physical units (default: the lattice spacing along the image axes).
    #[arg(long, value_name = "D", allow_hyphen_values = true)]
    pub pixel_spacing: Option<f64>,
    /// Physical length over which a TF opacity applies (default: the principal axis's spacing).
    #[arg(long, value_name = "U", allow_hyphen_values = true)]
    pub opacity_unit_distance: Option<f64>,
    /// Projection: orthographic (default) or perspective (SPEC 10: a pinhole eye, per-ray opacity).
    #[arg(long, value_name = "orthographic|perspective")]
    pub projection: Option<String>,
    /// Vertical field of view in degrees, perspective (default 30).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// The eye, physical position (perspective; default: the whole box in view along the direction).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub eye: Option<String>,
    /// The point the eye looks at (with --eye; default the box centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub look_at: Option<String>,
    /// Crop box in lattice index units (SPEC 11): samples outside are transparent.
    #[arg(long, value_name = "X0,X1,Y0,Y1,Z0,Z1", allow_hyphen_values = true)]
    pub crop: Option<String>,
    /// Crop box in the file's RAS millimetres (needs a file that states its orientation).
    #[arg(long, value_name = "R0,R1,A0,A1,S0,S1", allow_hyphen_values = true)]
    pub crop_ras: Option<String>,
    /// Clip plane through a physical point, keeping the side its normal points to (repeatable, at most 6).
    #[arg(long, value_name = "PX,PY,PZ,NX,NY,NZ", allow_hyphen_values = true)]
    pub clip: Vec<String>,
    /// Thin slab: keep this physical thickness about the look-at point (or the box centre),
    /// perpendicular to the view (two clip planes; for thin-slab MIP).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub slab: Option<f64>,
    /// Projection mode (SPEC 12): composite|mip|minip|average.
    #[arg(long, value_name = "MODE")]
    pub blend: Option<String>,
    /// Background colour, three numbers in [0, 1].
    #[arg(long, value_name = "R,G,B", default_value = "0,0,0")]
    pub background: String,
    /// Value mapped to s = 0 (negative values as --lo -1000 or --lo=-1000).
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub lo: Option<f64>,
    /// Value mapped to s = 1.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub hi: Option<f64>,
    /// Rendering backend: cpu|vulkan.
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    #[command(flatten)]
    pub gpu: GpuArgs,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
}

impl RenderOpts {
    /// The parameters, with `default_n` / `default_mode` where not given.
    pub fn params(&self, default_n: usize, default_mode: Correction) -> CliResult<RenderParams> {
        let opts = RenderOptions {
            oversample: self.oversample,
            correction: self.correction.clone(),
            shading: self.shading.get(),
            ert: self.ert.get(),
            skipping: self.skipping.get(),
            view: self.view_options()?,
            background: parse_rgb(&self.background)?,
            lo: self.lo,
            hi: self.hi,
            threads: self.threads,
            crop: self.crop.as_deref().map(|t| parse_six("--crop", "X0,X1,Y0,Y1,Z0,Z1", t)).transpose()?,
            crop_ras: self.crop_ras.as_deref().map(|t| parse_six("--crop-ras", "R0,R1,A0,A1,S0,S1", t)).transpose()?,
            clip: self.clip.iter().map(|t| parse_six("--clip", "PX,PY,PZ,NX,NY,NZ", t)).collect::<CliResult<_>>()?,
            slab: self.slab,
            blend: self.blend.clone(),
        };
        opts.params(default_n, default_mode).map_err(CliError::input)
    }

    /// The view from `--view`, `--view-dir` or the angles, and the camera
    /// options, with their texts parsed (the library checks them).
    fn view_options(&self) -> CliResult<ViewOptions> {
        Ok(ViewOptions {
            view: self.view.clone(),
            view_dir: self.view_dir.as_deref().map(|t| parse_vec3("--view-dir", t)).transpose()?,
            azimuth: self.azimuth,
            elevation: self.elevation,
            up: self.up.as_deref().map(|t| parse_vec3("--up", t)).transpose()?,
            size: self.size.as_deref().map(parse_size).transpose()?,
            pixel_spacing: self.pixel_spacing,
            opacity_unit_distance: self.opacity_unit_distance,
            projection: self.projection.clone(),
            fov: self.fov,
            eye: self.eye.as_deref().map(|t| parse_vec3("--eye", t)).transpose()?,
            look_at: self.look_at.as_deref().map(|t| parse_vec3("--look-at", t)).transpose()?,
        })
    }

    /// The transfer function for `vol` (ParaView files map data values
    /// with the normalisation in effect); warnings go to stderr.
    ///
    /// The warnings (each naming the file) are returned for the caller to
    /// print once the command has succeeded: a failing command prints its
    /// one error line and nothing else.
    pub fn transfer_function(
        &self,
        vol: &Volume,
        params: &RenderParams,
        default: &str,
    ) -> CliResult<(TransferFunction, Vec<String>)> {
        self.transfer_function_with(vol, params, default, |norm| ocray::render::auto_tf(vol, norm))
    }

    /// [`RenderOpts::transfer_function`] with `auto` making the `auto` TF
    /// (a cluster's slabs choose it from the whole volume's histogram).
    pub fn transfer_function_with(
        &self,
        vol: &Volume,
        params: &RenderParams,
        default: &str,
        auto: impl FnOnce(&Normalise) -> Result<TransferFunction, TfError>,
    ) -> CliResult<(TransferFunction, Vec<String>)> {
        self.transfer_function_at(params.lo_hi(vol), default, auto)
    }

    /// [`RenderOpts::transfer_function_with`] for the volume's `(lo, hi)`.
    pub fn transfer_function_at(
        &self,
        (lo, hi): (f64, f64),
        default: &str,
        auto: impl FnOnce(&Normalise) -> Result<TransferFunction, TfError>,
    ) -> CliResult<(TransferFunction, Vec<String>)> {
        let opts = TfOptions {
            tf: self.tf.clone(),
            tf_name: self.tf_name.clone(),
            tf_rescale: self.tf_rescale.map(OnOff::get),
            tf_preset: self.tf_preset.clone(),
            window: self.window,
            level: self.level,
        };
        opts.transfer_function_with(lo, hi, default, auto).map_err(CliError::input)
    }

    /// The backend named by `--backend`.
    pub fn backend(&self) -> CliResult<Box<dyn ocray::render::Backend>> {
        make_backend(&self.backend, &self.gpu)
    }

    /// A short name of the TF for summaries.
    pub fn tf_name(&self, default: &str) -> String {
        match (&self.tf, &self.tf_preset, &self.tf_name) {
            (Some(p), _, Some(n)) => format!("{}#{n}", p.display()),
            (Some(p), _, None) => p.display().to_string(),
            (None, Some(n), _) => format!("preset:{n}"),
            (None, None, _) => match (self.window, self.level) {
                (Some(w), Some(l)) => format!("window:{w}/{l}"),
                _ => format!("preset:{default}"),
            },
        }
    }
}

/// Vulkan options.
#[derive(Args, Debug, Clone, Default)]
pub struct GpuArgs {
    /// Vulkan device by name (substring) or index (see `ocray devices`).
    #[arg(long, value_name = "NAME|INDEX")]
    pub device: Option<String>,
    /// Vulkan pipeline: fused (volume resident, one dispatch) or slices (the paper's pipeline,
    /// streams the volume). Default: fused where the volume fits --gpu-memory, else slices.
    #[arg(long, value_name = "MODE")]
    pub gpu_mode: Option<String>,
    /// Cap on the device memory ocray allocates for a frame, MiB.
    #[arg(long, value_name = "MiB")]
    pub gpu_memory: Option<u64>,
    /// Enable the Khronos validation layer; any warning or error fails the render.
    #[arg(long)]
    pub validate: bool,
    /// The CPU's exact tables in both pipelines (integer volumes, axis views), or the paper's
    /// per-sample TF and correction (off).
    #[arg(long, value_enum, value_name = "on|off", default_value = "on")]
    pub gpu_tables: OnOff,
    /// Work-group shape of the axis-view shaders, columns x rows (e.g. 64x1, 8x8); default:
    /// chosen per view so that neighbouring invocations read neighbouring voxels.
    #[arg(long, value_name = "WxH")]
    pub gpu_workgroup: Option<String>,
    /// Do not read or write the pipeline cache file ($XDG_CACHE_HOME/ocray/, default ~/.cache/ocray/).
    #[arg(long)]
    pub no_pipeline_cache: bool,
}

impl GpuArgs {
    /// The library's Vulkan options.
    pub fn options(&self) -> ocray::backends::GpuOptions {
        ocray::backends::GpuOptions {
            device: self.device.clone(),
            mode: self.gpu_mode.clone(),
            memory_mib: self.gpu_memory,
            validate: self.validate,
            no_pipeline_cache: self.no_pipeline_cache,
            no_tables: !self.gpu_tables.get(),
            workgroup: self.gpu_workgroup.clone(),
        }
    }
}

/// A backend by name.
pub fn make_backend(name: &str, gpu: &GpuArgs) -> CliResult<Box<dyn ocray::render::Backend>> {
    Ok(ocray::backends::make_backend(name, &gpu.options())?)
}

/// Warnings to print once the command has succeeded: a failing command
/// prints its one error line and nothing else.
static DEFERRED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Keeps `warnings` for the end of a successful command.
pub fn defer_warnings(warnings: Vec<String>) {
    if let Ok(mut d) = DEFERRED.lock() {
        d.extend(warnings);
    }
}

/// The warnings kept by [`defer_warnings`], taken.
pub fn take_deferred_warnings() -> Vec<String> {
    DEFERRED.lock().map(|mut d| std::mem::take(&mut *d)).unwrap_or_default()
}

/// Prints TF warnings, one line each (they name the file already).
pub fn print_warnings(warnings: &[String]) {
    for w in warnings {
        complain!("warning", "{w}");
    }
}

/// Parses `X,Y,Z` (finite numbers) for option `name`.
pub fn parse_vec3(name: &str, text: &str) -> CliResult<[f64; 3]> {
    ocray::options::parse_vec3(name, text).map_err(CliError::input)
}

/// Parses `W,H` (positive pixel counts) for `--size`.
pub fn parse_size(text: &str) -> CliResult<(usize, usize)> {
    ocray::options::parse_size(text).map_err(CliError::input)
}

/// Parses six comma-separated finite numbers (`what` names them).
pub fn parse_six(name: &str, what: &str, text: &str) -> CliResult<[f64; 6]> {
    ocray::options::parse_six(name, what, text).map_err(CliError::input)
}

/// Parses `R,G,B` with each in [0, 1].
pub fn parse_rgb(text: &str) -> CliResult<[f32; 3]> {
    ocray::options::parse_rgb(text).map_err(CliError::input)
}

/// The built-in default scene: the paper's Figure 1 phantom, 256³.
pub fn default_scene() -> Volume {
    phantom::figure1([256, 256, 256])
}
