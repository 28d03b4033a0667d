//! `ocray-bench`: seconds per frame and SPEC samples/s of the CPU backend on
//! the benchmark workloads, an accuracy check against the f64 reference on a
//! crop, and a peak-memory mode. See `bench/README.md`.

use clap::{Parser, ValueEnum};
use ocray::backends::GpuOptions;
use ocray::correction::Correction;
use ocray::image::Image;
use ocray::reference::{render_f64, render_f64_region};
use ocray::render::{Backend, Camera, Frame, RenderParams, View, ViewSpec};
use ocray::tf::{self, ControlPoint, TransferFunction};
use ocray::volume::{self, LoadOptions, Volume, Voxel, Voxels};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The benchmark workloads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Workload {
    /// The paper's 256³ phantom, TF conformance/tfs/phantom.json.
    Phantom,
    /// Engine CT 256×256×128, TF peers/tfs/engine.json.
    Engine,
    /// MNI ICBM152 2009a T1 197×233×189, TF peers/tfs/brain.json.
    Mni,
    /// The 256³ phantom with a TF whose opacity is small but non-zero
    /// everywhere: no cell can be skipped, no ray terminates early.
    Dense,
    /// phantom, engine, mni and dense, in that order.
    All,
}

impl Workload {
    fn name(self) -> &'static str {
        match self {
            Workload::Phantom => "phantom",
            Workload::Engine => "engine",
            Workload::Mni => "mni",
            Workload::Dense => "dense",
            Workload::All => "all",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum IsaArg {
    Best,
    Baseline,
}

impl OnOff {
    fn get(self) -> bool {
        self == OnOff::On
    }
}

/// Times ocray's backends (CPU, Vulkan fused / slices) on the benchmark workloads.
#[derive(Parser, Debug)]
#[command(name = "ocray-bench", version)]
struct Args {
    /// Workloads (comma-separated): phantom, engine, mni, dense, all.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "all")]
    workload: Vec<Workload>,
    /// Over-sampling rates (comma-separated).
    #[arg(short = 'N', long = "oversample", value_delimiter = ',', default_value = "1,2,5")]
    n: Vec<usize>,
    /// Corrections (comma-separated): none, classic, ctf-quadratic, ctf.
    #[arg(long, value_delimiter = ',', default_value = "none,classic,ctf-quadratic,ctf")]
    correction: Vec<String>,
    /// Shading settings (comma-separated): off, on.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "off,on")]
    shading: Vec<OnOff>,
    /// Timed frames per configuration (after one untimed warm-up frame).
    #[arg(long, default_value_t = 5)]
    frames: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Early ray termination.
    #[arg(long, value_enum, default_value = "on")]
    ert: OnOff,
    /// Empty-space skipping.
    #[arg(long, value_enum, default_value = "on")]
    skipping: OnOff,
    /// One JSON object per line instead of the table.
    #[arg(long)]
    json: bool,
    /// Accuracy: compare the CPU frame with the f64 reference on the
    /// central CROP×CROP rays.
    #[arg(long)]
    check: bool,
    /// Side of the central square of rays checked by --check (0: whole image).
    #[arg(long, default_value_t = 64)]
    crop: usize,
    /// Peak memory: render the configurations of ONE workload, then print
    /// VmHWM from /proc/self/status against volume + image + 64 MiB.
    #[arg(long)]
    peak_mem: bool,
    /// Backend: cpu or vulkan.
    #[arg(long, default_value = "cpu")]
    backend: String,
    /// CPU: the march's instruction set, the widest this CPU has (best:
    /// AVX-512 where present) or the build's baseline (x86-64-v3); the
    /// images are the same bit for bit.
    #[arg(long, value_enum, default_value = "best")]
    isa: IsaArg,
    /// Vulkan pipeline: fused or slices.
    #[arg(long, default_value = "fused")]
    gpu_mode: String,
    /// Vulkan, axis views of integer volumes: the CPU's exact tables (on)
    /// or the paper's per-sample TF and correction (off).
    #[arg(long, value_enum, default_value = "on")]
    gpu_tables: OnOff,
    /// Vulkan: the axis-view shaders' work-group shape WxH (default: per view).
    #[arg(long, value_name = "WxH")]
    gpu_workgroup: Option<String>,
    /// Oblique view direction X,Y,Z (SPEC 7); default the +z axis view.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    view_dir: Option<String>,
    /// The `shared/` folder holding data/, conformance/ and peers/.
    #[arg(long, default_value = "../shared")]
    shared: PathBuf,
    /// Also render the image as K equal row bands, each its own region (as
    /// `--cluster static` splits it over K ranks), and report each band's
    /// time and cells: the balance a static split of this frame can reach.
    #[arg(long, value_name = "K")]
    bands: Option<usize>,
}

/// One row band of [`bands`]: first row, rows, median seconds, and the
/// ray-cells not skipped as empty.
struct Band {
    y0: usize,
    rows: usize,
    seconds: f64,
    cells: u64,
}

/// The frame of `p` cut into `k` equal row bands as `--cluster static`
/// cuts it (band r: rows h·r/k .. h·(r+1)/k), each rendered as a region
/// `frames` times after a warm-up.
fn bands(
    backend: &mut dyn Backend,
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    whole: &Frame,
    k: usize,
    frames: usize,
) -> Result<Vec<Band>, String> {
    let (w, h) = (whole.full_width, whole.full_height);
    if k > h {
        return Err(format!("--bands {k}: more bands than the image's {h} rows"));
    }
    let mut out = vec![];
    for r in 0..k {
        let (y0, y1) = (h * r / k, h * (r + 1) / k);
        let q = RenderParams {
            region: Some(ocray::render::Region { x: 0, y: y0, width: w, height: y1 - y0 }),
            ..p.clone()
        };
        let mut f = backend.render(vol, tf, &q).map_err(|e| e.to_string())?;
        let mut times = vec![];
        for _ in 0..frames {
            f = backend.render(vol, tf, &q).map_err(|e| e.to_string())?;
            times.push(f.stats.seconds);
        }
        let cells = f.stats.samples / p.oversample as u64 - f.stats.cells_skipped;
        out.push(Band { y0, rows: y1 - y0, seconds: median(&times), cells });
    }
    Ok(out)
}

/// Max over mean of `xs`.
fn imbalance(xs: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = xs.clone().count().max(1) as f64;
    let max = xs.clone().fold(0.0, f64::max);
    let mean = xs.sum::<f64>() / n;
    if mean > 0.0 {
        max / mean
    } else {
        1.0
    }
}

/// The TF of the dense workload: opacity 0.002 at s = 0 rising to 0.004 at
/// s = 1, never zero. On the 256³ phantom at N = 1 the most opaque ray keeps
/// T ≥ 0.996^255 ≈ 0.36 (no correction at N = 5: 0.996^1275 ≈ 0.006), far
/// above the 1e-4 of early termination, and no cell is empty.
fn dense_tf() -> TransferFunction {
    TransferFunction::from_points(vec![
        ControlPoint { s: 0.0, rgba: [0.2, 0.3, 0.8, 0.002] },
        ControlPoint { s: 0.5, rgba: [0.9, 0.9, 0.9, 0.003] },
        ControlPoint { s: 1.0, rgba: [1.0, 0.5, 0.2, 0.004] },
    ])
    .expect("dense TF is valid")
}

/// Volume and TF files of a workload.
fn files(shared: &Path, w: Workload) -> (PathBuf, Option<PathBuf>) {
    let d = shared.join("data");
    match w {
        Workload::Phantom => {
            (d.join("phantom_256x256x256_uint8.raw"), Some(shared.join("conformance/tfs/phantom.json")))
        }
        Workload::Engine => (d.join("engine_256x256x128_uint8.raw"), Some(shared.join("peers/tfs/engine.json"))),
        Workload::Mni => {
            (d.join("mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"), Some(shared.join("peers/tfs/brain.json")))
        }
        Workload::Dense => (d.join("phantom_256x256x256_uint8.raw"), None),
        Workload::All => unreachable!(),
    }
}

fn load_workload(shared: &Path, w: Workload) -> Result<(Volume, TransferFunction, String, String), String> {
    let (vp, tp) = files(shared, w);
    let vol = volume::load(&vp, &LoadOptions::default()).map_err(|e| e.to_string())?;
    let (lo, hi) = vol.default_lo_hi();
    let (tf, tname) = match tp {
        Some(p) => (tf::load(&p, lo, hi).map_err(|e| e.to_string())?, p.display().to_string()),
        None => (dense_tf(), "dense (built in: alpha 0.002..0.004)".to_string()),
    };
    Ok((vol, tf, vp.display().to_string(), tname))
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// A sub-volume: columns `x0..x1`, rows `y0..y1` (+z view: x, y), all of z.
fn crop_volume(vol: &Volume, x0: usize, x1: usize, y0: usize, y1: usize) -> Volume {
    fn cut<T: Voxel + Copy>(v: &[T], d: [usize; 3], x0: usize, x1: usize, y0: usize, y1: usize) -> Vec<T> {
        let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0) * d[2]);
        for z in 0..d[2] {
            for y in y0..y1 {
                let base = (z * d[1] + y) * d[0];
                out.extend_from_slice(&v[base + x0..base + x1]);
            }
        }
        out
    }
    let d = vol.dims();
    let voxels = match vol.voxels() {
        Voxels::U8(v) => Voxels::U8(cut(v, d, x0, x1, y0, y1)),
        Voxels::U16(v) => Voxels::U16(cut(v, d, x0, x1, y0, y1)),
        Voxels::I16(v) => Voxels::I16(cut(v, d, x0, x1, y0, y1)),
        Voxels::F32(v) => Voxels::F32(cut(v, d, x0, x1, y0, y1)),
    };
    Volume::new([x1 - x0, y1 - y0, d[2]], vol.spacing(), voxels)
        .expect("a crop of a valid volume is valid")
        .with_scaling(vol.scaling())
}

/// Accuracy of `frame` (the full +z image) against the f64 reference on the
/// central `crop`×`crop` rays (0: all). The reference runs on sub-volumes
/// with a one-voxel margin (so shading gradients see the same neighbours),
/// split into row bands rendered in parallel. Returns (max abs, mean abs,
/// rays checked, seconds).
fn check(vol: &Volume, tf: &TransferFunction, p: &RenderParams, frame: &Frame, crop: usize) -> (f64, f64, usize, f64) {
    let t0 = Instant::now();
    let [x, y, _] = vol.dims();
    let (cw, ch) = if crop == 0 { (x, y) } else { (crop.min(x), crop.min(y)) };
    let (cx0, cy0) = ((x - cw) / 2, (y - ch) / 2);
    let (lo, hi) = p.lo_hi(vol);
    let mut rp = p.clone();
    rp.lo = Some(lo);
    rp.hi = Some(hi);
    rp.region = None;
    let band = 8usize;
    let bands: Vec<usize> = (cy0..cy0 + ch).step_by(band).collect();
    let errs: Vec<(f64, f64)> = bands
        .par_iter()
        .map(|&by0| {
            let by1 = (by0 + band).min(cy0 + ch);
            let (mx0, mx1) = (cx0.saturating_sub(1), (cx0 + cw + 1).min(x));
            let (my0, my1) = (by0.saturating_sub(1), (by1 + 1).min(y));
            let sub = crop_volume(vol, mx0, mx1, my0, my1);
            let img: Image = render_f64(&sub, tf, &rp).expect("reference renders");
            diff_stats(
                (by0..by1).flat_map(|r| {
                    (cx0..cx0 + cw).map(move |c| (r * frame.image.width + c, (r - my0) * img.width + (c - mx0)))
                }),
                &frame.image.pixels,
                &img.pixels,
            )
        })
        .collect();
    let mx = errs.iter().map(|e| e.0).fold(0.0, f64::max);
    let mean = errs.iter().map(|e| e.1).sum::<f64>() / (4 * cw * ch) as f64;
    (mx, mean, cw * ch, t0.elapsed().as_secs_f64())
}

/// Largest and summed absolute channel difference over index pairs of two
/// images.
fn diff_stats(pairs: impl Iterator<Item = (usize, usize)>, a: &[[f32; 4]], b: &[[f32; 4]]) -> (f64, f64) {
    let (mut mx, mut sum) = (0.0f64, 0.0f64);
    for (i, j) in pairs {
        for k in 0..4 {
            let d = (a[i][k] as f64 - b[j][k] as f64).abs();
            mx = mx.max(d);
            sum += d;
        }
    }
    (mx, sum)
}

/// [`check`] for any view: the f64 reference on the central `crop`×`crop`
/// rays of the image (a region), in parallel row bands.
fn check_region(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    frame: &Frame,
    crop: usize,
) -> (f64, f64, usize, f64) {
    let t0 = Instant::now();
    let (w, h) = (frame.full_width, frame.full_height);
    let (cw, ch) = if crop == 0 { (w, h) } else { (crop.min(w), crop.min(h)) };
    let (cx0, cy0) = ((w - cw) / 2, (h - ch) / 2);
    let band = 4usize;
    let bands: Vec<usize> = (cy0..cy0 + ch).step_by(band).collect();
    let errs: Vec<(f64, f64)> = bands
        .par_iter()
        .map(|&by0| {
            let bh = band.min(cy0 + ch - by0);
            let mut rp = p.clone();
            rp.region = Some(ocray::render::Region { x: cx0, y: by0, width: cw, height: bh });
            let img = render_f64_region(vol, tf, &rp).expect("reference renders");
            diff_stats(
                (0..bh).flat_map(|r| (0..cw).map(move |c| ((by0 + r) * frame.image.width + cx0 + c, r * cw + c))),
                &frame.image.pixels,
                &img.pixels,
            )
        })
        .collect();
    let mx = errs.iter().map(|e| e.0).fold(0.0, f64::max);
    let mean = errs.iter().map(|e| e.1).sum::<f64>() / (4 * cw * ch) as f64;
    (mx, mean, cw * ch, t0.elapsed().as_secs_f64())
}

/// SPEC 9's tolerance against the f64 evaluation: 1e-5 (2e-5 for `ctf`),
/// plus `1e-4 · max|C|` with early ray termination on (max|C| taken over
/// the TF's colour control points).
fn spec_tolerance(tf: &TransferFunction, p: &RenderParams) -> f64 {
    let base = if p.correction == Correction::Ctf { 2e-5 } else { 1e-5 };
    let cmax = tf.points().iter().flat_map(|q| q.rgba[..3].iter().copied()).fold(0.0, f64::max);
    base + if p.ert { 1e-4 * cmax } else { 0.0 }
}

/// `VmHWM` / `VmRSS` from /proc/self/status, in bytes.
fn proc_status(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

const MIB: f64 = 1024.0 * 1024.0;

/// The instruction set the CPU march ran in (null for other backends).
fn isa_name(a: &Args) -> Option<&'static str> {
    (a.backend == "cpu").then(|| match a.isa {
        IsaArg::Best => ocray::cpu::Isa::best_available(),
        IsaArg::Baseline => "baseline",
    })
}

/// The backend `--backend` / `--gpu-mode` name.
fn make_backend(a: &Args) -> Result<Box<dyn Backend>, String> {
    if a.backend == "cpu" && a.isa == IsaArg::Baseline {
        return Ok(Box::new(ocray::cpu::CpuBackend::with_isa(ocray::cpu::Isa::Baseline)));
    }
    let gpu = GpuOptions { mode: Some(a.gpu_mode.clone()), no_tables: !a.gpu_tables.get(), ..GpuOptions::default() };
    ocray::backends::make_backend(&a.backend, &gpu).map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(&a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ocray-bench: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(a: &Args) -> Result<(), String> {
    let mut workloads = vec![];
    for w in &a.workload {
        if *w == Workload::All {
            workloads.extend([Workload::Phantom, Workload::Engine, Workload::Mni, Workload::Dense]);
        } else {
            workloads.push(*w);
        }
    }
    let corrections: Vec<Correction> =
        a.correction.iter().map(|c| c.parse::<Correction>()).collect::<Result<_, _>>()?;
    if a.n.contains(&0) {
        return Err("-N must be at least 1".into());
    }
    if a.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    if a.peak_mem && workloads.len() != 1 {
        return Err("--peak-mem measures one workload per process: give one --workload".into());
    }
    if a.bands == Some(0) {
        return Err("--bands must be at least 1".into());
    }
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let rss_start = proc_status("VmRSS:");
    let view: ViewSpec = match &a.view_dir {
        None => View::PosZ.into(),
        Some(t) => {
            let d: Vec<f64> = t
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| format!("--view-dir '{t}': expected X,Y,Z"))?;
            if d.len() != 3 {
                return Err(format!("--view-dir '{t}': expected X,Y,Z"));
            }
            Camera::new([d[0], d[1], d[2]]).into()
        }
    };

    if !a.json {
        println!(
            "{:<8} {:>2} {:<13} {:<4} {:>10} {:>10} {:>11} {:>8}{}",
            "workload",
            "N",
            "correction",
            "shad",
            "s/frame",
            "min",
            "samples/s",
            "skip %",
            if a.check { "   max|diff|  mean|diff|" } else { "" }
        );
    }
    for &w in &workloads {
        let (vol, tf, vname, tname) = load_workload(&a.shared, w)?;
        let rss_loaded = proc_status("VmRSS:");
        let [x, y, z] = vol.dims();
        let mut backend = make_backend(a)?;
        let renderer = match a.backend.as_str() {
            "vulkan" if a.gpu_tables.get() => format!("ocray-vulkan-{}", a.gpu_mode),
            "vulkan" => format!("ocray-vulkan-{}-per-sample", a.gpu_mode),
            _ => "ocray-cpu".to_string(),
        };
        for &n in &a.n {
            for &corr in &corrections {
                for &sh in &a.shading {
                    let p = RenderParams {
                        oversample: n,
                        correction: corr,
                        shading: sh.get(),
                        ert: a.ert.get(),
                        skipping: a.skipping.get(),
                        view: view.clone(),
                        threads: a.threads,
                        ..RenderParams::default()
                    };
                    let warm = backend.render(&vol, &tf, &p).map_err(|e| e.to_string())?;
                    let first = warm.stats.seconds;
                    let mut times = Vec::with_capacity(a.frames);
                    let mut last = warm;
                    for _ in 0..a.frames {
                        let f = backend.render(&vol, &tf, &p).map_err(|e| e.to_string())?;
                        times.push(f.stats.seconds);
                        last = f;
                    }
                    let med = median(&times);
                    let min = times.iter().cloned().fold(f64::INFINITY, f64::min);
                    let samples = last.stats.samples;
                    let cells_total = samples / n as u64;
                    let skip_pct = 100.0 * last.stats.cells_skipped as f64 / cells_total.max(1) as f64;
                    let cut = match a.bands {
                        Some(k) => Some(bands(backend.as_mut(), &vol, &tf, &p, &last, k, a.frames)?),
                        None => None,
                    };
                    let chk = match (a.check && !a.peak_mem, &view) {
                        (false, _) => None,
                        (true, ViewSpec::Axis(_)) => Some(check(&vol, &tf, &p, &last, a.crop)),
                        (true, ViewSpec::Oblique(_) | ViewSpec::Anatomical(..)) => {
                            Some(check_region(&vol, &tf, &p, &last, a.crop))
                        }
                    };
                    if a.json {
                        let mut o = serde_json::json!({
                            "renderer": renderer,
                            "workload": w.name(),
                            "volume": vname,
                            "tf": tname,
                            "X": x, "Y": y, "Z": z,
                            "dtype": vol.dtype().name(),
                            "N": n,
                            "correction": corr.name(),
                            "shading": if sh.get() { "on" } else { "off" },
                            "ert": a.ert.get(),
                            "skipping": a.skipping.get(),
                            "view": view.to_string(),
                            "threads": threads,
                            "isa": isa_name(a),
                            "frames": a.frames,
                            "s_per_frame": med,
                            "s_min": min,
                            "s_first": first,
                            "s_all": times,
                            "spec_samples_per_frame": samples,
                            "samples_per_s": samples as f64 / med,
                            "samples_per_s_best": samples as f64 / min,
                            "cells_total": cells_total,
                            "cells_skipped": last.stats.cells_skipped,
                            "skipped_pct": skip_pct,
                            "gpu_stages": last.profile.as_ref().map(|p| p.to_json()["stages"].clone()),
                            "device": last.profile.as_ref().map(|p| p.device.clone()),
                        });
                        if let Some(cut) = &cut {
                            let t = imbalance(cut.iter().map(|b| b.seconds));
                            o["bands"] = cut
                                .iter()
                                .map(|b| serde_json::json!({"y0": b.y0, "rows": b.rows, "s": b.seconds, "cells_not_skipped": b.cells}))
                                .collect::<Vec<_>>()
                                .into();
                            o["band_imbalance_time"] = t.into();
                            o["band_imbalance_cells"] = imbalance(cut.iter().map(|b| b.cells as f64)).into();
                            o["static_efficiency_ceiling"] = (1.0 / t).into();
                        }
                        if let Some((mx, mean, rays, secs)) = chk {
                            let tol = spec_tolerance(&tf, &p);
                            o["check_tol"] = tol.into();
                            o["check_pass"] = (mx <= tol).into();
                            o["check_max_abs"] = mx.into();
                            o["check_mean_abs"] = mean.into();
                            o["check_rays"] = rays.into();
                            o["check_s"] = secs.into();
                            o["check_pass_1e-5"] = (mx <= 1e-5).into();
                        }
                        println!("{o}");
                    } else {
                        let c = match chk {
                            Some((mx, mean, _, _)) => {
                                let tol = spec_tolerance(&tf, &p);
                                format!(
                                    "   {mx:>10.2e} {mean:>10.2e}  tol {tol:.2e} {}",
                                    if mx <= tol { "ok" } else { "FAIL" }
                                )
                            }
                            None => String::new(),
                        };
                        println!(
                            "{:<8} {:>2} {:<13} {:<4} {:>10.4} {:>10.4} {:>11.3e} {:>7.1}%{}",
                            w.name(),
                            n,
                            corr.name(),
                            if sh.get() { "on" } else { "off" },
                            med,
                            min,
                            samples as f64 / med,
                            skip_pct,
                            c
                        );
                        if let Some(cut) = &cut {
                            let parts: Vec<String> = cut
                                .iter()
                                .map(|b| format!("rows {}+{}: {:.4} s, {} cells", b.y0, b.rows, b.seconds, b.cells))
                                .collect();
                            let t = imbalance(cut.iter().map(|b| b.seconds));
                            println!(
                                "    {} bands: {}; imbalance {t:.3} by time, {:.3} by cells; a static split's efficiency at most {:.1} %",
                                cut.len(),
                                parts.join("; "),
                                imbalance(cut.iter().map(|b| b.cells as f64)),
                                100.0 / t
                            );
                        }
                    }
                }
            }
        }
        if a.peak_mem {
            let hwm = proc_status("VmHWM:").ok_or("cannot read VmHWM from /proc/self/status")?;
            let vol_bytes = (vol.len() * vol.dtype().size()) as u64;
            let img_bytes = (x * y * std::mem::size_of::<[f32; 4]>()) as u64;
            let budget = vol_bytes + img_bytes + 64 * 1024 * 1024;
            if a.json {
                println!(
                    "{}",
                    serde_json::json!({
                        "kind": "peak-mem",
                        "workload": w.name(),
                        "volume_bytes": vol_bytes,
                        "image_bytes": img_bytes,
                        "budget_bytes": budget,
                        "vm_hwm_bytes": hwm,
                        "rss_start_bytes": rss_start,
                        "rss_after_load_bytes": rss_loaded,
                        "within_budget": hwm <= budget,
                        "threads": threads,
                    })
                );
            } else {
                println!(
                    "peak-mem {}: VmHWM {:.1} MiB; volume {:.1} MiB + image {:.1} MiB + 64 MiB = budget {:.1} MiB: {} (RSS at start {:.1} MiB, after load {:.1} MiB)",
                    w.name(),
                    hwm as f64 / MIB,
                    vol_bytes as f64 / MIB,
                    img_bytes as f64 / MIB,
                    budget as f64 / MIB,
                    if hwm <= budget { "within" } else { "OVER" },
                    rss_start.unwrap_or(0) as f64 / MIB,
                    rss_loaded.unwrap_or(0) as f64 / MIB,
                );
            }
        }
    }
    Ok(())
}
