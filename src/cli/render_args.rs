//! The arguments of `ocray render` and the steps every way of running it
//! shares (plan, load, render, summary): the one-process render, the
//! cluster and batch all use them, so that none imports another.

use super::args::{default_scene, RenderOpts, VolumeArgs};
use super::inputs::Inputs;
use super::outputs::{Kind, Outputs};
use super::{CliError, CliResult};
use clap::Args;
use ocray::correction::Correction;
use ocray::image_io::write_image_depth;
use ocray::render::{Backend, Frame, RenderParams};
use ocray::tf::TransferFunction;
use ocray::volume::Volume;
use std::path::PathBuf;

/// Arguments of `ocray render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Volume file: raw (.raw, any name with --dims/--dtype, or name_XxYxZ_type.raw), NRRD
    /// (.nrrd, .nhdr), NIfTI-1 (.nii, .nii.gz), DICOM (.dcm or a series folder); none renders the
    /// built-in Figure 1 phantom.
    pub volume: Option<PathBuf>,
    #[command(flatten)]
    pub vol: VolumeArgs,
    #[command(flatten)]
    pub opts: RenderOpts,
    /// Output image, .png or .npy (repeatable). Default: ocray.png.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub outputs: Vec<PathBuf>,
    /// Write RGBA PNGs (straight colour, alpha 1 - T) instead of RGB over the background.
    #[arg(long)]
    pub rgba: bool,
    /// Write PNGs with 16 bits per channel.
    #[arg(long)]
    pub png16: bool,
    /// Print a one-line JSON summary instead of the human one.
    #[arg(long)]
    pub json: bool,
    /// Write per-stage GPU timings as JSON (Vulkan backend).
    #[arg(long, value_name = "FILE.json")]
    pub profile: Option<PathBuf>,
    /// Write a Chrome trace-event file of the GPU stages (opens in Perfetto).
    #[arg(long, value_name = "FILE.json")]
    pub trace: Option<PathBuf>,
    /// Render on the ranks of `mpirun`: static | static-interleaved | dynamic | slabs (sort-last: axis views and cameras) (feature `mpi`).
    #[arg(long, value_name = "MODE")]
    pub cluster: Option<String>,
    /// With --cluster: rank 0 reads the volume and sends it to the others (no shared file system).
    #[arg(long)]
    pub broadcast_volume: bool,
    /// Tile side in pixels for --cluster dynamic (the paper's 8 and 16).
    #[arg(long, value_name = "PX", default_value = "16")]
    pub tile: usize,
    /// With --cluster: render the frame K times on the same ranks (warm:
    /// the ranks keep their backends) and report the median render time,
    /// with every frame's in --json; for benchmarks.
    #[arg(long, value_name = "K", default_value = "1")]
    pub repeat: usize,
    /// No progress spinner on stderr (it shows only on a terminal, for steps over a second).
    #[arg(long)]
    pub quiet: bool,
}

/// The TF read before the volume loaded ([`RenderArgs::prefetch`]).
pub struct EarlyTf {
    /// The `(lo, hi)` it was read for.
    lo_hi: (f64, f64),
    /// The TF and its warnings, or why it could not be read.
    tf: CliResult<(TransferFunction, Vec<String>)>,
}

/// The most frames `--repeat` renders.
const MAX_REPEAT: usize = 1000;

/// What `ocray render` checked before loading anything: the parameters,
/// the output files in order (images, then the profile, then the trace).
pub struct Plan {
    /// The parameters (N defaults to 5 for the built-in scene, else 1).
    pub params: RenderParams,
    /// Image outputs (default `ocray.png`).
    pub images: Vec<PathBuf>,
    /// Every output with its kind: the images, `--profile`, `--trace`.
    pub planned: Vec<(PathBuf, Kind)>,
    /// The default TF preset.
    pub default_tf: &'static str,
}

impl RenderArgs {
    /// Checks the options that need no file: parameters, output names.
    pub fn plan(&self) -> CliResult<Plan> {
        let (default_n, default_tf) = if self.volume.is_some() { (1, "auto") } else { (5, "phantom") };
        let params = self.opts.params(default_n, Correction::Ctf)?;
        if (self.profile.is_some() || self.trace.is_some()) && self.opts.backend != "vulkan" {
            return Err(CliError::input("--profile and --trace need a GPU backend (--backend vulkan)"));
        }
        if self.broadcast_volume && self.cluster.is_none() {
            return Err(CliError::input("--broadcast-volume needs --cluster"));
        }
        if self.repeat != 1 && self.cluster.is_none() {
            return Err(CliError::input("--repeat needs --cluster"));
        }
        if self.repeat == 0 || self.repeat > MAX_REPEAT {
            return Err(CliError::input(format!("--repeat {}: must be between 1 and {MAX_REPEAT}", self.repeat)));
        }
        let images = if self.outputs.is_empty() { vec![PathBuf::from("ocray.png")] } else { self.outputs.clone() };
        let mut planned: Vec<(PathBuf, Kind)> = images.iter().map(|o| (o.clone(), Kind::Image)).collect();
        planned.extend(self.profile.iter().chain(self.trace.iter()).map(|p| (p.clone(), Kind::Json)));
        Ok(Plan { params, images, planned, default_tf })
    }

    /// Adds the files this render reads (never to be overwritten): the
    /// volume with every file its header points to, the TF file.
    pub fn read_into(&self, inputs: &mut Inputs) {
        inputs.render(self.volume.as_deref(), self.opts.tf.as_deref());
    }

    /// The files this render reads ([`RenderArgs::read_into`]).
    pub fn inputs(&self) -> Inputs {
        Inputs::of_render(self.volume.as_deref(), self.opts.tf.as_deref())
    }

    /// The volume (or the built-in scene) and its name for summaries.
    pub fn load(&self) -> CliResult<(Volume, String)> {
        Ok(match &self.volume {
            Some(p) => (self.vol.load(p)?, p.display().to_string()),
            None => (default_scene(), "built-in Figure 1 phantom (256^3)".to_string()),
        })
    }

    /// Renders `vol` with `backend` and stages every planned output into
    /// `files` (committed by the caller); returns the frame and the
    /// warnings (the TF's, then the render's). `early`: the TF as
    /// [`RenderArgs::prefetch`] read it, used where `vol`'s `(lo, hi)` is
    /// the one it was read for.
    pub fn render_into(
        &self,
        plan: &Plan,
        vol: &Volume,
        backend: &mut dyn Backend,
        files: &mut Outputs,
        early: Option<EarlyTf>,
    ) -> CliResult<(Frame, Vec<String>)> {
        let tf = match early {
            Some(e) if e.lo_hi == plan.params.lo_hi(vol) => e.tf?,
            _ => self.opts.transfer_function(vol, &plan.params, plan.default_tf)?,
        };
        self.render_with(plan, vol, tf, backend, files)
    }

    /// Reads the TF before the volume where that needs no voxel (not
    /// `auto`, and the file's header or name gives the volume's default
    /// `(lo, hi)`: unscaled u8 raw or NIfTI), and has `backend` start
    /// making what it can of it while the volume loads
    /// ([`Backend::prefetch`]). The TF's errors wait in the result, so that
    /// a bad volume is still reported first.
    pub fn prefetch(&self, plan: &Plan, backend: &mut dyn Backend) -> Option<EarlyTf> {
        let path = self.volume.as_ref()?;
        let peek = ocray::volume::peek(path, &self.vol.options(path).ok()?)?;
        let lo_hi = plan.params.lo_hi_with(peek.default_lo_hi()?);
        let mut auto = false;
        let tf = self.opts.transfer_function_at(lo_hi, plan.default_tf, |_| {
            auto = true;
            Err(ocray::tf::TfError::Format("the auto TF needs the voxels".into()))
        });
        if auto {
            return None;
        }
        if let Ok((tf, _)) = &tf {
            backend.prefetch(&peek, tf, &plan.params);
        }
        Some(EarlyTf { lo_hi, tf })
    }

    /// [`RenderArgs::render_into`] with the TF (and its warnings) chosen
    /// by the caller.
    pub fn render_with(
        &self,
        plan: &Plan,
        vol: &Volume,
        (tf, mut warnings): (TransferFunction, Vec<String>),
        backend: &mut dyn Backend,
        files: &mut Outputs,
    ) -> CliResult<(Frame, Vec<String>)> {
        let params = &plan.params;
        let frame = ocray::render::render_frame(backend, vol, &tf, params).map_err(CliError::from)?;
        warnings.extend(backend.take_warnings());
        warnings.extend(ocray::options::frame_warning(vol, &frame));
        if let Some(path) = &self.volume {
            warnings.extend(ocray::options::frames_warning(path, self.vol.frame));
        }
        for i in 0..plan.images.len() {
            files.stage(i, |t| write_image_depth(t, &frame.image, params.background, self.rgba, self.png16))?;
        }
        if let Some(prof) = &frame.profile {
            let mut i = plan.images.len();
            if self.profile.is_some() {
                files.stage(i, |t| prof.write_json(t))?;
                i += 1;
            }
            if self.trace.is_some() {
                files.stage(i, |t| prof.write_trace(t))?;
            }
        }
        Ok((frame, warnings))
    }

    /// The settings and results as `render --json` prints them;
    /// `index_seconds`, where given, is [`ocray::render::Backend::index`]'s
    /// time before the render.
    pub fn summary(
        &self,
        plan: &Plan,
        vol: &Volume,
        name: &str,
        frame: &Frame,
        backend: &str,
        index_seconds: Option<f64>,
    ) -> serde_json::Value {
        let params = &plan.params;
        let s = &frame.stats;
        let (lo, hi) = params.lo_hi(vol);
        serde_json::json!({
            "command": "render",
            "volume": name,
            "dims": vol.dims(),
            "dtype": vol.dtype().name(),
            "spacing": vol.spacing(),
            "lo": lo,
            "hi": hi,
            "tf": self.opts.tf_name(plan.default_tf),
            "N": params.oversample,
            "correction": params.correction.name(),
            "shading": params.shading,
            "ert": params.ert,
            "skipping": params.skipping,
            "view": params.view.to_string(),
            "camera": ocray::render::camera_json(vol, params).ok(),
            "background": params.background,
            "backend": backend,
            "isa": (backend == "cpu").then(|| ocray::backends::cpu_isa().map(|i| i.name()).ok()).flatten(),
            "threads": params.threads,
            "width": frame.image.width,
            "height": frame.image.height,
            "seconds": s.seconds,
            "samples": s.samples,
            "samples_per_s": s.samples_per_second(),
            "cells_skipped": s.cells_skipped,
            "setup_seconds": s.setup_seconds,
            "index_seconds": index_seconds,
            "outputs": plan.images.iter().map(|o| o.display().to_string()).collect::<Vec<_>>(),
            "gpu": frame.profile.as_ref().map(|p| p.to_json()["stages"].clone()),
        })
    }
}
