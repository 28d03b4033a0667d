//! Randomised differential tests: many small random scenes (volume of any
//! stored type, TF, camera, settings), each rendered by the CPU backend and
//! by the f64 reference within SPEC 9's tolerances, and each checked for the
//! CPU's exactness properties (skipping and thread count change no bit, a
//! region is a crop of the whole image).
//!
//! The cases come from a fixed seed, so a failure names a case that
//! reproduces: `OCRAY_RANDOM_CASES=K` runs K cases (default 2000),
//! `OCRAY_RANDOM_SEED=S` starts from another seed, `OCRAY_RANDOM_CASE=I`
//! runs case I alone.

mod common;

use common::random::{case, hairline, max_diff, Case};
use ocray::cpu::CpuBackend;
use ocray::reference::{render_f64, render_f64_region};
use ocray::render::Backend;

/// Renders case `c` and checks it; `Err` says what failed.
fn check(cpu: &mut CpuBackend, c: &Case) -> Result<bool, String> {
    let frame = cpu.render(&c.vol, &c.tf, &c.params).map_err(|e| format!("render: {e}"))?;
    let want = match c.params.region {
        Some(_) => render_f64_region(&c.vol, &c.tf, &c.params),
        None => render_f64(&c.vol, &c.tf, &c.params),
    }
    .map_err(|e| format!("reference: {e}"))?;
    if frame.image.pixels.len() != want.pixels.len() {
        return Err("image size differs from the reference's".into());
    }
    // The hairline check (three more reference renders) only where the
    // images differ beyond the tolerance.
    let d = max_diff(&frame.image.pixels, &want.pixels);
    let compared = d <= c.tolerance() || !hairline(c);
    if compared && d > c.tolerance() {
        return Err(format!("CPU vs f64 reference {d:.3e} > {:.3e}", c.tolerance()));
    }

    // Exactness: skipping toggled, another thread count.
    let mut q = c.params.clone();
    q.skipping = !q.skipping;
    let other = cpu.render(&c.vol, &c.tf, &q).map_err(|e| format!("render: {e}"))?;
    if other.image.pixels != frame.image.pixels {
        return Err(format!("skipping {} changed the image", q.skipping));
    }
    let mut q = c.params.clone();
    q.threads = Some(if c.params.threads == Some(1) { 3 } else { 1 });
    let other = cpu.render(&c.vol, &c.tf, &q).map_err(|e| format!("render: {e}"))?;
    if other.image.pixels != frame.image.pixels {
        return Err(format!("{:?} threads changed the image", q.threads));
    }

    // A region is the crop of the whole image.
    if let Some(r) = c.params.region {
        let mut q = c.params.clone();
        q.region = None;
        let whole = cpu.render(&c.vol, &c.tf, &q).map_err(|e| format!("render: {e}"))?;
        if (frame.full_width, frame.full_height) != (whole.image.width, whole.image.height) {
            return Err("a region's full size is not the whole image's".into());
        }
        for row in 0..r.height {
            let src = (r.y + row) * whole.image.width + r.x;
            if frame.image.pixels[row * r.width..(row + 1) * r.width] != whole.image.pixels[src..src + r.width] {
                return Err(format!("region row {row} is not the crop of the whole image"));
            }
        }
    }
    // Sort-last: two cell ranges composited front over back give the
    // whole range (SPEC 9: with ERT the back one cannot know the front one
    // ended the ray).
    if c.params.region.is_none() {
        let cells = c.params.setup(&c.vol).map_err(|e| format!("setup: {e}"))?.cells();
        let (c0, c1) = c.params.cell_range(cells);
        if c1 - c0 >= 2 {
            let mid = (c0 + c1) / 2;
            let mut part = |cells| {
                let mut q = c.params.clone();
                q.cells = Some(cells);
                cpu.render(&c.vol, &c.tf, &q).map(|f| f.image.pixels).map_err(|e| format!("render: {e}"))
            };
            let (front, back) = (part((c0, mid))?, part((mid, c1))?);
            let over: Vec<[f32; 4]> = front
                .iter()
                .zip(&back)
                .map(|(f, b)| {
                    let t = 1.0 - f[3];
                    [f[0] + t * b[0], f[1] + t * b[1], f[2] + t * b[2], 1.0 - t * (1.0 - b[3])]
                })
                .collect();
            let d = max_diff(&over, &frame.image.pixels);
            if d > c.tolerance() {
                return Err(format!("cells {c0}..{mid} over {mid}..{c1} differ from {c0}..{c1} by {d:.3e}"));
            }
        }
    }
    Ok(compared)
}

#[test]
fn random_scenes_match_the_f64_reference_and_keep_the_cpu_exact() {
    let (seed, cases) = common::random::schedule(2000);
    let mut cpu = CpuBackend::new();
    let (mut compared, mut hairlines, mut failed) = (0, 0, vec![]);
    for &i in &cases {
        let c = case(seed, i);
        match check(&mut cpu, &c) {
            Ok(true) => compared += 1,
            Ok(false) => hairlines += 1,
            Err(e) => failed.push(format!("case {i} (seed {seed}): {e}\n    {}", c.describe())),
        }
    }
    println!("{compared} cases within tolerance of the f64 reference, {hairlines} oblique cases beyond it with hairline cells");
    assert!(failed.is_empty(), "{} of {} cases failed:\n{}", failed.len(), cases.len(), failed.join("\n"));
    assert!(hairlines * 10 <= cases.len(), "too many hairline cases: {hairlines} of {}", cases.len());
}
