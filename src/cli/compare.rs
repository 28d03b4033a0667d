//! `ocray compare`: the paper's Figures 5 and 7 in one picture. The same
//! volume, view, N and transfer function rendered without correction, with
//! the classic correction and with CTF, next to the scaled absolute
//! difference |classic - CTF|.

use super::args::{RenderOpts, VolumeArgs};
use super::font::{draw_text, text_height, text_width};
use super::inputs::Inputs;
use super::outputs::{Kind, Outputs};
use super::{CliError, CliResult};
use clap::Args;
use ocray::correction::Correction;
use ocray::image::Image;
use ocray::image_io::quantize;
use ocray::render::{Backend, RenderParams};
use ocray::volume::Volume;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const ABOUT: &str = "\
Renders VOLUME three times with the same view, N (default 5) and transfer function
(default: a TF chosen from the histogram, --tf-preset auto): corrections none, classic and ctf. A fourth panel shows
|classic - ctf| of the colour over the background (max over RGB per pixel), scaled by
--scale K or, by default, by the factor that maps the largest difference to 1.
--correction is not accepted here: compare always renders all three modes.";

/// Arguments of `ocray compare`.
#[derive(Args, Debug)]
#[command(after_help = ABOUT)]
pub struct CompareArgs {
    /// Volume file (raw, .nrrd/.nhdr, .nii/.nii.gz).
    pub volume: PathBuf,
    #[command(flatten)]
    pub vol: VolumeArgs,
    #[command(flatten)]
    pub opts: RenderOpts,
    /// Output panel, a .png file.
    #[arg(short = 'o', long = "output", value_name = "OUT", default_value = "compare.png")]
    pub output: PathBuf,
    /// Factor for the difference panel (default: 1 / the largest difference).
    #[arg(long, value_name = "K")]
    pub scale: Option<f32>,
}

/// The three rendered modes, in panel order.
const MODES: [(Correction, &str); 3] =
    [(Correction::None, "NONE"), (Correction::Classic, "CLASSIC"), (Correction::Ctf, "CTF")];

/// Panels narrower than this are magnified so the labels fit.
const MIN_PANEL_WIDTH: usize = 160;
/// Pixels between panels.
const GAP: usize = 4;
/// The label strip's and the gaps' colour: dark, so white text stands out.
const STRIP: [u8; 3] = [32, 32, 32];
/// Label colour.
const TEXT: [u8; 3] = [255, 255, 255];

/// A composed comparison panel and what went into it.
pub struct Panel {
    /// RGB8 pixels, `width × height`.
    pub rgb: Vec<u8>,
    /// Panel width in pixels.
    pub width: usize,
    /// Panel height in pixels.
    pub height: usize,
    /// Per mode: the render's seconds and its mean alpha.
    pub renders: Vec<(Correction, f64, f64)>,
    /// Largest |classic - ctf| over RGB.
    pub max_diff: f32,
    /// The factor the difference panel is scaled by.
    pub scale: f32,
    /// Samples over the three renders.
    pub samples: u64,
}

impl CompareArgs {
    /// Checks what needs no file: options, the output name; returns the
    /// parameters (N default 5).
    pub fn plan(&self) -> CliResult<RenderParams> {
        if self.opts.correction.is_some() {
            return Err(CliError::input("compare renders none, classic and ctf itself: drop --correction"));
        }
        let ext = self.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if ext.as_deref() != Some("png") {
            return Err(CliError::input(format!(
                "{}: compare writes a PNG: use a .png output name",
                self.output.display()
            )));
        }
        if let Some(k) = self.scale {
            if !(k.is_finite() && k > 0.0) {
                return Err(CliError::input(format!("--scale must be a positive number, got {k:?}")));
            }
        }
        let params = self.opts.params(5, Correction::None)?;
        if params.blend != ocray::render::Blend::Composite {
            return Err(CliError::input(format!(
                "compare sets the correction per panel; --blend {} has none to compare (drop --blend)",
                params.blend
            )));
        }
        Ok(params)
    }

    /// Adds the files this comparison reads: the volume with every file
    /// its header points to, the TF file.
    pub fn read_into(&self, inputs: &mut Inputs) {
        inputs.render(Some(&self.volume), self.opts.tf.as_deref());
    }

    /// The files this comparison reads ([`CompareArgs::read_into`]).
    pub fn inputs(&self) -> Inputs {
        Inputs::of_render(Some(&self.volume), self.opts.tf.as_deref())
    }

    /// Renders the three modes of `vol` with `backend` and composes the
    /// panel; returns it with the TF warnings.
    pub fn panel(
        &self,
        params: &RenderParams,
        vol: &Volume,
        backend: &mut dyn Backend,
    ) -> CliResult<(Panel, Vec<String>)> {
        let mut params = params.clone();
        let (tf, mut warnings) = self.opts.transfer_function(vol, &params, "auto")?;
        let mut images: Vec<Image> = Vec::with_capacity(MODES.len());
        let mut renders = vec![];
        let mut samples = 0;
        for (mode, _) in MODES {
            params.correction = mode;
            let frame = ocray::render::render_frame(backend, vol, &tf, &params).map_err(CliError::from)?;
            let img = frame.image;
            let mean_alpha = if img.pixels.is_empty() {
                0.0
            } else {
                img.pixels.iter().map(|p| f64::from(p[3])).sum::<f64>() / img.pixels.len() as f64
            };
            renders.push((mode, frame.stats.seconds, mean_alpha));
            samples += frame.stats.samples;
            images.push(img);
        }
        warnings.extend(backend.take_warnings());
        let [none, classic, ctf] = match <[Image; 3]>::try_from(images) {
            Ok(v) => v,
            Err(_) => return Err(CliError::Internal("expected three renders".into())),
        };
        let (w, h) = (none.width, none.height);
        if [&classic, &ctf].iter().any(|i| i.width != w || i.height != h) || w == 0 || h == 0 {
            return Err(CliError::Internal(format!("the three renders differ in size or are empty ({w}x{h})")));
        }
        let bg = params.background;
        let [none_c, classic_c, ctf_c] = [&none, &classic, &ctf].map(|i| i.over_background(bg));
        // Per pixel the largest channel difference: the one a viewer sees.
        let diff: Vec<f32> = classic_c
            .iter()
            .zip(&ctf_c)
            .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs()).fold(0.0f32, f32::max))
            .collect();
        let max_diff = diff.iter().copied().fold(0.0f32, f32::max);
        let scale = match self.scale {
            Some(k) => k,
            // Capped so a subnormal difference cannot give an infinite factor.
            None if max_diff > 0.0 => (1.0 / max_diff).min(1e30),
            None => 1.0,
        };
        let to_rgb = |px: &[[f32; 4]]| -> Vec<[u8; 3]> {
            px.iter().map(|p| [quantize(p[0]), quantize(p[1]), quantize(p[2])]).collect()
        };
        let diff_rgb: Vec<[u8; 3]> = diff
            .iter()
            .map(|&v| {
                let g = quantize(v * scale);
                [g, g, g]
            })
            .collect();
        let panels = [to_rgb(&none_c), to_rgb(&classic_c), to_rgb(&ctf_c), diff_rgb];
        let labels = [
            MODES[0].1.to_string(),
            MODES[1].1.to_string(),
            MODES[2].1.to_string(),
            format!("|CLASSIC-CTF| x{}", scale_text(scale)),
        ];
        let (rgb, width, height) = compose(&panels, &labels, w, h)?;
        Ok((Panel { rgb, width, height, renders, max_diff, scale, samples }, warnings))
    }
}

/// Stages `panel` as output `index` of `files`.
pub fn stage_panel(files: &mut Outputs, index: usize, panel: &Panel) -> CliResult<()> {
    files.stage(index, |t| {
        write_rgb_png(t, &panel.rgb, panel.width, panel.height).map_err(|e| match e {
            CliError::Input(m) | CliError::Internal(m) => m,
        })
    })
}

/// Runs `ocray compare`.
pub fn run(a: CompareArgs) -> CliResult<ExitCode> {
    // Check everything the user gave before the (slow) renders.
    let params = a.plan()?;
    let mut files = Outputs::check(&[(a.output.clone(), Kind::Image)], &a.inputs())?;
    let vol = a.vol.load(&a.volume)?;
    let mut backend = a.opts.backend()?;
    let (panel, warnings) = a.panel(&params, &vol, backend.as_mut())?;
    stage_panel(&mut files, 0, &panel)?;
    files.commit()?;
    super::args::print_warnings(&warnings);
    let d = vol.dims();
    say!(
        "compare {} ({}x{}x{} {}), view {}, N={}, tf {}, shading {}",
        a.volume.display(),
        d[0],
        d[1],
        d[2],
        vol.dtype(),
        params.view,
        params.oversample,
        a.opts.tf_name("auto"),
        if params.shading { "on" } else { "off" },
    );
    for (mode, seconds, mean_alpha) in &panel.renders {
        say!("  {:<8} render {:.4} s, mean alpha {:.4}", mode.name(), seconds, mean_alpha);
    }
    say!("  max |classic - ctf| = {:.6} (colour over the background, max over RGB)", panel.max_diff);
    if panel.max_diff == 0.0 {
        say!("  classic and ctf are identical (difference panel black)");
    }
    say!("  difference panel scaled x{}", scale_text(panel.scale));
    say!("wrote {} ({}x{} px)", a.output.display(), panel.width, panel.height);
    Ok(ExitCode::SUCCESS)
}

/// The scale as the label shows it: about three significant digits.
fn scale_text(k: f32) -> String {
    if k >= 1e6 {
        format!("{k:.2e}")
    } else if k >= 100.0 {
        format!("{k:.0}")
    } else if k >= 10.0 {
        format!("{k:.1}")
    } else {
        format!("{k:.2}")
    }
}

/// Lays the `w` × `h` panels side by side, each magnified to at least
/// [`MIN_PANEL_WIDTH`] and under its label strip; returns the RGB8 buffer
/// and its size.
fn compose(panels: &[Vec<[u8; 3]>], labels: &[String], w: usize, h: usize) -> CliResult<(Vec<u8>, usize, usize)> {
    if w == 0 || panels.iter().any(|p| p.len() != w * h) {
        return Err(CliError::Internal(format!("a panel does not hold {w}x{h} pixels")));
    }
    let mag = MIN_PANEL_WIDTH.div_ceil(w).max(1);
    let (pw, ph) = (w * mag, h * mag);
    // The largest text size at which every label fits its panel, up to 3.
    let widest = labels.iter().map(|l| text_width(l, 1)).max().unwrap_or(0);
    let ts = pw.saturating_sub(8).checked_div(widest).unwrap_or(1).clamp(1, 3);
    let pad = 3 * ts;
    let strip_h = text_height(ts) + 2 * pad;
    let n = panels.len();
    let cw = n * pw + (n - 1) * GAP;
    let ch = strip_h + ph;
    let bytes = cw
        .checked_mul(ch)
        .and_then(|p| p.checked_mul(3))
        .filter(|&b| b <= 1 << 31)
        .ok_or_else(|| CliError::input(format!("the panel would be {cw}x{ch} px: too large")))?;
    let mut buf: Vec<u8> = STRIP.iter().copied().cycle().take(bytes).collect();
    for (i, (panel, label)) in panels.iter().zip(labels).enumerate() {
        let x0 = i * (pw + GAP);
        for y in 0..ph {
            let row = &panel[(y / mag) * w..(y / mag + 1) * w];
            let o = 3 * ((strip_h + y) * cw + x0);
            for (x, px) in buf[o..o + 3 * pw].chunks_exact_mut(3).enumerate() {
                px.copy_from_slice(&row[x / mag]);
            }
        }
        // Centre the label. Panels are at least MIN_PANEL_WIDTH wide and the
        // labels at most ~21 characters (125 px at size 1), so they fit.
        let tw = text_width(label, ts);
        let tx = x0 + pw.saturating_sub(tw) / 2;
        draw_text(&mut buf, cw, tx, pad, label, TEXT, ts);
    }
    Ok((buf, cw, ch))
}

/// Writes an RGB8 buffer as PNG; a failure (no such folder, no permission)
/// is the user's to fix, so it is an input error naming the file.
fn write_rgb_png(path: &Path, buf: &[u8], w: usize, h: usize) -> CliResult<()> {
    let (w32, h32) = match (u32::try_from(w), u32::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(CliError::input(format!("{}: image too large", path.display()))),
    };
    image::save_buffer_with_format(path, buf, w32, h32, image::ExtendedColorType::Rgb8, image::ImageFormat::Png)
        .map_err(|e| CliError::input(format!("{}: cannot write PNG: {e}", path.display())))
}
