//! `ocray info`.

use super::args::VolumeArgs;
use super::{CliError, CliResult};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ocray info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Volume file.
    pub volume: PathBuf,
    #[command(flatten)]
    pub vol: VolumeArgs,
    /// One line of JSON: file, dims, dtype, spacing, scaling, min, max, mean (values after the
    /// file's rescale), stored_min, stored_max, zeros_pct, default_lo, default_hi, histogram.
    #[arg(long)]
    pub json: bool,
}

/// Number of histogram bins printed.
const BINS: usize = 16;

/// Runs `ocray info`.
pub fn run(a: InfoArgs) -> CliResult<ExitCode> {
    let vol = a.vol.load(&a.volume)?;
    // Frames of a 4-D file (the one shown is --frame's, default 0).
    let frames = ocray::volume::frame_count(&a.volume).map_err(CliError::from)?;
    let d = vol.dims();
    let s = vol.spacing();
    let (lo, hi) = vol.value_range();
    let (stored_min, stored_max) = vol.stored_range();
    let (dlo, dhi) = vol.default_lo_hi();
    // Histogram over the value range, and a few percentiles.
    let mut hist = [0u64; BINS];
    let width = if hi > lo { (hi - lo) / BINS as f64 } else { 1.0 };
    let mut sum = 0.0f64;
    let mut zeros = 0u64;
    let mut add = |v: f64, count: u64| {
        sum += v * count as f64;
        if v == 0.0 {
            zeros += count;
        }
        hist[(((v - lo) / width) as usize).min(BINS - 1)] += count;
    };
    match vol.stored_counts() {
        // Integer volumes: each stored value once, with its count.
        Some((smin, counts)) => {
            for (k, &c) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
                add(vol.apply_scaling((smin + k as i32) as f32) as f64, c);
            }
        }
        None => (0..vol.len()).for_each(|i| add(vol.value_at(i), 1)),
    }
    let n = vol.len() as f64;
    if a.json {
        let summary = serde_json::json!({
            "command": "info",
            "file": a.volume.display().to_string(),
            "dims": d,
            "voxels": vol.len(),
            "dtype": vol.dtype().name(),
            "spacing": s,
            "scaling": vol.scaling().map(|sc| serde_json::json!({"slope": sc.slope, "inter": sc.inter})),
            "min": lo,
            "max": hi,
            "mean": sum / n,
            "stored_min": stored_min,
            "stored_max": stored_max,
            "zeros_pct": 100.0 * zeros as f64 / n,
            "default_lo": dlo,
            "default_hi": dhi,
            "histogram": {"lo": lo, "bin_width": width, "counts": hist},
            "frames": frames,
            "orientation": vol.transform().map(|t| t.code()),
            "transform": vol.transform().map(|t| t.rows()),
        });
        say!("{summary}");
        return Ok(ExitCode::SUCCESS);
    }
    say!("file:     {}", a.volume.display());
    say!("dims:     {} x {} x {} ({} voxels)", d[0], d[1], d[2], vol.len());
    if frames > 1 {
        say!("frames:   {frames} (this is one; --frame T picks another)");
    }
    say!("type:     {}", vol.dtype());
    say!("spacing:  {} {} {}", s[0], s[1], s[2]);
    if let Some(sc) = vol.scaling() {
        say!("scaling:  value = {} * stored + {}", sc.slope, sc.inter);
    }
    match vol.transform() {
        Some(t) => {
            say!(
                "orientation: {}{} (index to RAS+ mm, row-major):",
                t.code(),
                if t.is_left_handed() { ", left-handed index space" } else { "" }
            );
            for r in t.rows() {
                // + 0.0 turns -0 into 0 for print.
                say!("          {:>12.6} {:>12.6} {:>12.6} {:>12.6}", r[0] + 0.0, r[1] + 0.0, r[2] + 0.0, r[3] + 0.0);
            }
        }
        None => say!("orientation: none stated (anatomical views need one)"),
    }
    say!("range:    {lo} .. {hi}");
    say!("default normalisation: lo {dlo}, hi {dhi}");
    say!("mean:     {:.6}", sum / n);
    say!("zeros:    {:.2} %", 100.0 * zeros as f64 / n);
    let pct = |q: f64| -> f64 {
        let target = (q * n) as u64;
        let mut acc = 0u64;
        for (b, c) in hist.iter().enumerate() {
            acc += c;
            if acc > target {
                return lo + width * (b as f64 + 0.5);
            }
        }
        hi
    };
    say!("median:   ~{:.4} (bin centre)", pct(0.5));
    say!("histogram ({BINS} bins):");
    let max = *hist.iter().max().unwrap_or(&1) as f64;
    for (b, c) in hist.iter().enumerate() {
        let bar = "#".repeat(((*c as f64 / max) * 40.0).round() as usize);
        say!(
            "  [{:>12.4}, {:>12.4}) {:>6.2} % {bar}",
            lo + width * b as f64,
            lo + width * (b + 1) as f64,
            100.0 * *c as f64 / n
        );
    }
    Ok(ExitCode::SUCCESS)
}
