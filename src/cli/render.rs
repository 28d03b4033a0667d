//! `ocray render`.

use super::args::{default_scene, print_warnings, render_failure, RenderOpts, VolumeArgs};
use super::outputs::{Kind, Outputs};
use super::{CliError, CliResult};
use clap::Args;
use ocray::correction::Correction;
use ocray::image_io::write_image;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ocray render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Volume file (raw, .nrrd/.nhdr, .nii/.nii.gz); none renders the built-in Figure 1 phantom.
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
    /// Print a one-line JSON summary instead of the human one.
    #[arg(long)]
    pub json: bool,
    /// Write per-stage GPU timings as JSON (Vulkan backend).
    #[arg(long, value_name = "FILE.json")]
    pub profile: Option<PathBuf>,
    /// Write a Chrome trace-event file of the GPU stages (opens in Perfetto).
    #[arg(long, value_name = "FILE.json")]
    pub trace: Option<PathBuf>,
}

/// Runs `ocray render`.
pub fn run(a: RenderArgs) -> CliResult<ExitCode> {
    // The default scene is the paper's Figure 1 at N = 5 with CTF.
    let (vol, default_n, default_tf, name) = match &a.volume {
        Some(p) => (a.vol.load(p)?, 1, "grey-ramp", p.display().to_string()),
        None => (default_scene(), 5, "phantom", "built-in Figure 1 phantom (256^3)".to_string()),
    };
    let params = a.opts.params(default_n, Correction::Ctf)?;
    let (tf, warnings) = a.opts.transfer_function(&vol, &params, default_tf)?;
    if (a.profile.is_some() || a.trace.is_some()) && a.opts.backend != "vulkan" {
        return Err(CliError::input("--profile and --trace need a GPU backend (--backend vulkan)"));
    }
    let outputs = if a.outputs.is_empty() { vec![PathBuf::from("ocray.png")] } else { a.outputs.clone() };
    // Every output checked before anything renders; written all or none.
    let mut planned: Vec<(PathBuf, Kind)> = outputs.iter().map(|o| (o.clone(), Kind::Image)).collect();
    planned.extend(a.profile.iter().chain(a.trace.iter()).map(|p| (p.clone(), Kind::Json)));
    let inputs: Vec<&std::path::Path> = a.volume.iter().chain(a.opts.tf.iter()).map(|p| p.as_path()).collect();
    let mut files = Outputs::check(&planned, &inputs)?;
    let mut backend = a.opts.backend()?;
    let frame = backend.render(&vol, &tf, &params).map_err(render_failure)?;
    for i in 0..outputs.len() {
        files.stage(i, |t| write_image(t, &frame.image, params.background, a.rgba))?;
    }
    if let Some(prof) = &frame.profile {
        let mut i = outputs.len();
        if a.profile.is_some() {
            files.stage(i, |t| prof.write_json(t))?;
            i += 1;
        }
        if a.trace.is_some() {
            files.stage(i, |t| prof.write_trace(t))?;
        }
    }
    files.commit()?;
    print_warnings(&warnings);
    let s = &frame.stats;
    let (lo, hi) = params.lo_hi(&vol);
    if a.json {
        let d = vol.dims();
        let summary = serde_json::json!({
            "command": "render",
            "volume": name,
            "dims": d,
            "dtype": vol.dtype().name(),
            "spacing": vol.spacing(),
            "lo": lo,
            "hi": hi,
            "tf": a.opts.tf_name(default_tf),
            "N": params.oversample,
            "correction": params.correction.name(),
            "shading": params.shading,
            "ert": params.ert,
            "skipping": params.skipping,
            "view": params.view.to_string(),
            "background": params.background,
            "backend": backend.name(),
            "threads": params.threads,
            "width": frame.image.width,
            "height": frame.image.height,
            "seconds": s.seconds,
            "samples": s.samples,
            "samples_per_s": s.samples_per_second(),
            "cells_skipped": s.cells_skipped,
            "outputs": outputs.iter().map(|o| o.display().to_string()).collect::<Vec<_>>(),
            "gpu": frame.profile.as_ref().map(|p| p.to_json()["stages"].clone()),
        });
        say!("{summary}");
    } else {
        let d = vol.dims();
        say!(
            "rendered {name} ({}x{}x{} {}), view {}, N={}, {}, shading {}, {}x{} px",
            d[0],
            d[1],
            d[2],
            vol.dtype(),
            params.view,
            params.oversample,
            params.correction,
            if params.shading { "on" } else { "off" },
            frame.image.width,
            frame.image.height
        );
        say!(
            "render time {:.4} s, {:.3e} samples/s ({} samples, backend {})",
            s.seconds,
            s.samples_per_second(),
            s.samples,
            backend.name()
        );
        if let Some(prof) = &frame.profile {
            let stages: Vec<String> =
                prof.totals().iter().map(|t| format!("{} {:.3} ms", t.stage, t.total_s * 1e3)).collect();
            say!("gpu time on {}: {} (wall {:.3} ms)", prof.device, stages.join(", "), s.seconds * 1e3);
        }
        for o in outputs.iter().chain(a.profile.iter()).chain(a.trace.iter()) {
            say!("wrote {}", o.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
