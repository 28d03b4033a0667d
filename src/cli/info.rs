//! `ocray info`.

use super::args::VolumeArgs;
use super::CliResult;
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
}

/// Number of histogram bins printed.
const BINS: usize = 16;

/// Runs `ocray info`.
pub fn run(a: InfoArgs) -> CliResult<ExitCode> {
    let vol = a.vol.load(&a.volume)?;
    let d = vol.dims();
    let s = vol.spacing();
    let (lo, hi) = vol.value_range();
    println!("file:     {}", a.volume.display());
    println!("dims:     {} x {} x {} ({} voxels)", d[0], d[1], d[2], vol.len());
    println!("type:     {}", vol.dtype());
    println!("spacing:  {} {} {}", s[0], s[1], s[2]);
    if let Some(sc) = vol.scaling() {
        println!("scaling:  value = {} * stored + {}", sc.slope, sc.inter);
    }
    println!("range:    {lo} .. {hi}");
    let (dlo, dhi) = vol.default_lo_hi();
    println!("default normalisation: lo {dlo}, hi {dhi}");
    // Histogram over the value range, and a few percentiles.
    let mut hist = [0u64; BINS];
    let width = if hi > lo { (hi - lo) / BINS as f64 } else { 1.0 };
    let mut sum = 0.0f64;
    let mut zeros = 0u64;
    for i in 0..vol.len() {
        let v = vol.value_at(i);
        sum += v;
        if v == 0.0 {
            zeros += 1;
        }
        let b = (((v - lo) / width) as usize).min(BINS - 1);
        hist[b] += 1;
    }
    let n = vol.len() as f64;
    println!("mean:     {:.6}", sum / n);
    println!("zeros:    {:.2} %", 100.0 * zeros as f64 / n);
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
    println!("median:   ~{:.4} (bin centre)", pct(0.5));
    println!("histogram ({BINS} bins):");
    let max = *hist.iter().max().unwrap_or(&1) as f64;
    for (b, c) in hist.iter().enumerate() {
        let bar = "#".repeat(((*c as f64 / max) * 40.0).round() as usize);
        println!(
            "  [{:>12.4}, {:>12.4}) {:>6.2} % {bar}",
            lo + width * b as f64,
            lo + width * (b + 1) as f64,
            100.0 * *c as f64 / n
        );
    }
    Ok(ExitCode::SUCCESS)
}
