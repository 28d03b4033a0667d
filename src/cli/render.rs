//! `ocray render` in one process (`--cluster` is `cluster::run`'s).

use super::args::print_warnings;
use super::outputs::Outputs;
use super::progress::Spinner;
use super::render_args::RenderArgs;
use super::CliResult;
use std::process::ExitCode;

/// Runs `ocray render`.
pub fn run(a: RenderArgs) -> CliResult<ExitCode> {
    let plan = a.plan()?;
    // Every output checked before anything renders; written all or none.
    let mut files = Outputs::check(&plan.planned, &a.inputs())?;
    let what = a.volume.as_ref().map_or("the built-in scene".to_string(), |p| p.display().to_string());
    // The backend first: its worker threads start, and make what they can
    // of the TF, while the volume loads.
    let mut backend = a.opts.backend()?;
    backend.warm_up(&plan.params)?;
    let early = a.prefetch(&plan, backend.as_mut());
    let spinner = Spinner::start(format!("loading {what}"), a.quiet);
    let (vol, name) = a.load()?;
    // What the backend keeps per volume, timed apart from the render.
    let index = std::time::Instant::now();
    backend.index(&vol, &plan.params)?;
    let index_seconds = index.elapsed().as_secs_f64();
    drop(spinner);
    let spinner = Spinner::start(format!("rendering on {}", backend.name()), a.quiet);
    let (frame, warnings) = a.render_into(&plan, &vol, backend.as_mut(), &mut files, early)?;
    drop(spinner);
    files.commit()?;
    print_warnings(&warnings);
    let (params, s) = (&plan.params, &frame.stats);
    if a.json {
        say!("{}", a.summary(&plan, &vol, &name, &frame, backend.name(), Some(index_seconds)));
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
        for (o, _) in &plan.planned {
            say!("wrote {}", o.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
