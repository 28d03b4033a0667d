//! Randomised differential tests: many small random scenes (volume of any
//! stored type, TF, camera, settings), each rendered by the CPU backend and
//! by the f64 reference within SPEC 9's tolerances, and each checked for the
//! CPU's exactness properties (skipping and thread count change no bit, a
//! region is a crop of the whole image).
//!
//! The cases come from a fixed seed, so a failure names a case that
//! reproduces: `OCRAY_RANDOM_CASES=K` runs K cases (default 160),
//! `OCRAY_RANDOM_SEED=S` starts from another seed, `OCRAY_RANDOM_CASE=I`
//! runs case I alone.

mod common;

use common::random::{case, Case};
use ocray::cpu::CpuBackend;
use ocray::reference::{render_f64, render_f64_region, render_f64_with_bounds};
use ocray::render::camera::SLICE_EPS;
use ocray::render::{Backend, ViewSpec};

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    a.iter().zip(b).flat_map(|(x, y)| (0..4).map(move |k| (x[k] - y[k]).abs())).fold(0.0, f32::max)
}

/// True when moving every slice bound by ±1e-4 index units changes the f64
/// image of an oblique case (SPEC 9: a cell a hair from the lattice's edge
/// may switch in or out, so float32 and float64 need not agree there).
fn hairline(c: &Case) -> bool {
    if !matches!(c.params.view, ViewSpec::Oblique(_)) {
        return false;
    }
    let mut p = c.params.clone();
    p.ert = false;
    let at = |eps: f64| render_f64_with_bounds(&c.vol, &c.tf, &p, eps).expect("reference render");
    let base = at(SLICE_EPS);
    [SLICE_EPS + 1e-4, SLICE_EPS - 1e-4].iter().any(|&e| max_diff(&base.pixels, &at(e).pixels) > 2.5e-6)
}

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
    let compared = !hairline(c);
    if compared {
        let d = max_diff(&frame.image.pixels, &want.pixels);
        if d > c.tolerance() {
            return Err(format!("CPU vs f64 reference {d:.3e} > {:.3e}", c.tolerance()));
        }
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
    Ok(compared)
}

#[test]
fn random_scenes_match_the_f64_reference_and_keep_the_cpu_exact() {
    let (seed, cases) = common::random::schedule(160);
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
    println!("{compared} cases compared with the f64 reference, {hairlines} oblique cases with hairline cells");
    assert!(failed.is_empty(), "{} of {} cases failed:\n{}", failed.len(), cases.len(), failed.join("\n"));
    assert!(hairlines * 10 <= cases.len(), "too many hairline cases: {hairlines} of {}", cases.len());
}
