//! `ocray turntable`: K views around an axis, one backend and one upload
//! for all of them, written as `frame_0000.png` … and `turntable.png`, an
//! animated PNG whose frames are exactly those PNGs.

use super::args::{print_warnings, RenderOpts, VolumeArgs};
use super::inputs::Inputs;
use super::outputs::{Kind, Outputs};
use super::progress::Progress;
use super::{CliError, CliResult};
use clap::{Args, ValueEnum};
use ocray::correction::Correction;
use ocray::image_io::{png_bytes, write_apng};
use ocray::profile::Profile;
use ocray::render::camera::oblique;
use ocray::render::{Camera, ViewSpec};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

const ABOUT: &str = "\
Frame i looks along azimuth A0 + 360·i/K at elevation E about the axis: for --axis z,
d = (cos E cos A, cos E sin A, sin E), and likewise about x (from +y toward +z) and y
(from +z toward +x). The image's up is minus the axis (--up -e_axis), so frames never
jump when the principal axis changes. Unless given, every frame has the same size (the
largest of the frames' default sizes), pixel spacing and opacity unit distance (the
smallest voxel spacing), so the volume neither zooms nor changes opacity as it turns.
--view, --view-dir and --up are set by the turntable and not accepted.";

/// The axis a turntable turns about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis.
    Z,
}

/// Arguments of `ocray turntable`.
#[derive(Args, Debug)]
#[command(after_help = ABOUT)]
pub struct TurntableArgs {
    /// Volume file (raw, .nrrd/.nhdr, .nii/.nii.gz, DICOM); none: the built-in Figure 1 phantom.
    pub volume: Option<PathBuf>,
    #[command(flatten)]
    pub vol: VolumeArgs,
    #[command(flatten)]
    pub opts: RenderOpts,
    /// Number of frames around the full turn.
    #[arg(long, value_name = "K")]
    pub frames: usize,
    /// The axis to turn about.
    #[arg(long, value_enum, default_value = "z")]
    pub axis: Axis,
    /// Output folder (made if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: PathBuf,
    /// Milliseconds each frame shows in the animation.
    #[arg(long, value_name = "MS", default_value = "100")]
    pub delay: u16,
    /// Write RGBA frames (straight colour, alpha 1 - T) instead of RGB over the background.
    #[arg(long)]
    pub rgba: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Per-stage GPU timings of every frame, as JSON (Vulkan backend).
    #[arg(long, value_name = "FILE.json")]
    pub profile: Option<PathBuf>,
    /// A Chrome trace of every frame, one track per frame (Vulkan backend).
    #[arg(long, value_name = "FILE.json")]
    pub trace: Option<PathBuf>,
}

/// Most frames a turntable renders.
const MAX_FRAMES: usize = 100_000;

/// The view direction of frame `i` of `k`.
pub fn frame_direction(axis: Axis, azimuth0: f64, elevation: f64, i: usize, k: usize) -> [f64; 3] {
    // The angles' direction about z, its axes taken cyclically for x and y.
    let [x, y, z] = Camera::direction_of_angles(azimuth0 + 360.0 * i as f64 / k as f64, elevation);
    let ax = axis as usize;
    let mut d = [0.0; 3];
    d[(ax + 1) % 3] = x;
    d[(ax + 2) % 3] = y;
    d[ax] = z;
    d
}

/// Runs `ocray turntable`.
pub fn run(a: TurntableArgs) -> CliResult<ExitCode> {
    let o = &a.opts;
    if o.view.is_some() || o.view_dir.is_some() || o.up.is_some() || o.eye.is_some() || o.look_at.is_some() {
        return Err(CliError::input(
            "turntable sets the view itself: drop --view, --view-dir, --up, --eye and --look-at",
        ));
    }
    if !(1..=MAX_FRAMES).contains(&a.frames) {
        return Err(CliError::input(format!("--frames {}: must be between 1 and {MAX_FRAMES}", a.frames)));
    }
    let (a0, e) = (o.azimuth.unwrap_or(0.0), o.elevation.unwrap_or(0.0));
    if !a0.is_finite() || !e.is_finite() || e.abs() >= 90.0 {
        return Err(CliError::input(format!(
            "--azimuth {a0} --elevation {e}: angles must be finite, elevation strictly between -90 and 90"
        )));
    }
    if (a.profile.is_some() || a.trace.is_some()) && o.backend != "vulkan" {
        return Err(CliError::input("--profile and --trace need a GPU backend (--backend vulkan)"));
    }
    let default_n = if a.volume.is_some() { 1 } else { 5 };
    // The camera options other than the direction (checked as render would).
    let mut opts = o.clone();
    opts.azimuth = None;
    opts.elevation = None;
    opts.view_dir = Some("1,0,0".into());
    let mut params = opts.params(default_n, Correction::Ctf)?;
    let ViewSpec::Oblique(base) = params.view.clone() else {
        return Err(CliError::Internal("a view direction gave an axis view".into()));
    };
    if a.output.exists() && !a.output.is_dir() {
        return Err(CliError::input(format!("{}: exists and is not a folder", a.output.display())));
    }
    let mut planned: Vec<(PathBuf, Kind)> =
        (0..a.frames).map(|i| (a.output.join(format!("frame_{i:04}.png")), Kind::Image)).collect();
    planned.push((a.output.join("turntable.png"), Kind::Image));
    planned.extend(a.profile.iter().chain(a.trace.iter()).map(|p| (p.clone(), Kind::Json)));
    // The volume with every file its header points to, the TF file.
    let inputs = Inputs::of_render(a.volume.as_deref(), o.tf.as_deref());
    let (vol, default_tf) = match &a.volume {
        Some(p) => (a.vol.load(p)?, "auto"),
        None => (super::args::default_scene(), "phantom"),
    };
    std::fs::create_dir_all(&a.output)
        .map_err(|err| CliError::input(format!("{}: cannot make the folder: {err}", a.output.display())))?;
    let mut files = Outputs::check(&planned, &inputs)?;

    // One camera per frame; one pixel spacing, unit distance and size for all.
    let smallest = vol.spacing().iter().copied().fold(f64::INFINITY, f64::min);
    // In perspective the eye orbits at its default distance (SPEC 10), the
    // image size the orthographic frames' (a pixel spacing has no meaning).
    let perspective = params.projection != ocray::render::Projection::Orthographic;
    let ortho_camera = |i: usize| Camera {
        dir: frame_direction(a.axis, a0, e, i, a.frames),
        up: Some({
            let mut up = [0.0; 3];
            up[a.axis as usize] = -1.0;
            up
        }),
        size: base.size,
        pixel_spacing: base.pixel_spacing.or(Some(smallest)),
        unit_distance: base.unit_distance.or(Some(smallest)),
    };
    let size = match base.size {
        Some(s) => s,
        None => {
            let mut size = (1, 1);
            for i in 0..a.frames {
                let ob = oblique(&ortho_camera(i), vol.dims(), vol.spacing()).map_err(CliError::from)?;
                size = (size.0.max(ob.width), size.1.max(ob.height));
            }
            size
        }
    };
    let camera = |i: usize| {
        let c = ortho_camera(i);
        if perspective {
            Camera { pixel_spacing: None, ..c }
        } else {
            c
        }
    };
    let channels = if a.rgba { 4 } else { 3 };
    let bytes = (size.0 as u64) * (size.1 as u64) * channels * a.frames as u64;
    ocray::input::check_memory(bytes, "the animation's frames").map_err(CliError::input)?;

    let (tf, mut warnings) = o.transfer_function(&vol, &params, default_tf)?;
    let mut backend = o.backend()?;
    let progress = Progress::new(a.frames as u64, a.quiet);
    let start = Instant::now();
    let mut frames: Vec<Vec<u8>> = Vec::with_capacity(a.frames);
    let mut profiles: Vec<(usize, f64, Profile)> = vec![];
    let (mut seconds, mut samples) = (0.0, 0u64);
    for i in 0..a.frames {
        progress.start(&format!("frame {i}"));
        params.view = ViewSpec::Oblique(Camera { size: Some(size), ..camera(i) });
        let t = start.elapsed().as_secs_f64();
        let frame = backend.render(&vol, &tf, &params).map_err(CliError::from)?;
        let (png, _) = png_bytes(&frame.image, params.background, a.rgba);
        files.stage(i, |p| ocray::image_io::write_png(p, &frame.image, params.background, a.rgba))?;
        frames.push(png);
        seconds += frame.stats.seconds;
        samples += frame.stats.samples;
        if let Some(p) = frame.profile {
            profiles.push((i, t, p));
        }
        progress.finish_one();
    }
    progress.done();
    warnings.extend(backend.take_warnings());
    files.stage(a.frames, |p| write_apng(p, size, a.rgba, &frames, a.delay))?;
    let refs: Vec<(usize, f64, &Profile)> = profiles.iter().map(|(i, t, p)| (*i, *t, p)).collect();
    let mut next = a.frames + 1;
    if a.profile.is_some() {
        files.stage(next, |p| std::fs::write(p, ocray::profile::jobs_json(&refs).to_string()))?;
        next += 1;
    }
    if a.trace.is_some() {
        files.stage(next, |p| std::fs::write(p, ocray::profile::jobs_trace(&refs).to_string()))?;
    }
    files.commit()?;
    print_warnings(&warnings);
    say!(
        "turntable of {} frames about {:?}, {}x{} px, render time {:.4} s ({:.4} s a frame, {:.3e} samples/s, backend {})",
        a.frames,
        a.axis,
        size.0,
        size.1,
        seconds,
        seconds / a.frames as f64,
        if seconds > 0.0 { samples as f64 / seconds } else { 0.0 },
        backend.name()
    );
    say!("wrote {}/frame_0000.png … frame_{:04}.png and turntable.png", a.output.display(), a.frames - 1);
    Ok(ExitCode::SUCCESS)
}
