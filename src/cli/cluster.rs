//! `ocray render ... --cluster MODE` under `mpirun`: every rank runs this,
//! rank 0 writes the outputs and the summary. Any error on any rank ends
//! the whole job: that rank prints one line naming itself and calls
//! `MPI_Abort` with ocray's exit code (2 for bad input, 1 otherwise).

use super::render_args::RenderArgs;
use super::{CliError, CliResult};
use std::process::ExitCode;

/// Largest `--tile`.
#[cfg(feature = "mpi")]
const MAX_TILE: usize = 4096;

/// Runs the cluster render (without the `mpi` feature: an error naming it).
#[cfg(not(feature = "mpi"))]
pub fn run(_a: RenderArgs, _mode: &str) -> CliResult<ExitCode> {
    Err(CliError::input(
        "--cluster needs an ocray built with MPI: cargo build --release --features mpi (libopenmpi-dev, libclang-dev)",
    ))
}

/// Runs the cluster render.
#[cfg(feature = "mpi")]
pub fn run(a: RenderArgs, mode: &str) -> CliResult<ExitCode> {
    use super::outputs::Outputs;
    use ocray::cluster::{Cluster, Mode, Mpi};
    use ocray::render::Backend;

    let mpi = Mpi::init().ok_or_else(|| CliError::input("--cluster: MPI could not start (run it under mpirun)"))?;
    let rank = mpi.rank();
    let fail = |mpi: &Mpi, e: CliError| -> ! {
        let (code, m) = match e {
            CliError::Input(m) => (2, m),
            CliError::Internal(m) => (1, m),
        };
        // Where every rank fails alike (a bad option, a missing file), rank
        // 0's abort ends the others before they speak: one line. (300 ms
        // were too few on a busy host: rank 0 came to its error later and
        // all three ranks of a test spoke.)
        if rank != 0 {
            std::thread::sleep(std::time::Duration::from_millis(1500));
        }
        complain!("error", "rank {rank}: {m}");
        mpi.abort(code)
    };
    let checked = (|| {
        let mode: Mode = mode.parse().map_err(CliError::input)?;
        if a.tile == 0 || a.tile > MAX_TILE {
            return Err(CliError::input(format!("--tile {}: must be between 1 and {MAX_TILE}", a.tile)));
        }
        if a.profile.is_some() || a.trace.is_some() {
            return Err(CliError::input("--profile and --trace are not yet available with --cluster"));
        }
        Ok(mode)
    })();
    let mode = checked.unwrap_or_else(|e| fail(&mpi, e));
    let mut plan = a.plan().unwrap_or_else(|e| fail(&mpi, e));
    if mode == Mode::Slabs && matches!(plan.params.view, ocray::render::ViewSpec::Anatomical(..)) {
        fail(&mpi, CliError::input(ocray::cluster::SLABS_VIEWS));
    }
    // Rank 0 writes; it checks the outputs before anything renders.
    let mut files = (rank == 0).then(|| Outputs::check(&plan.planned, &a.inputs()).unwrap_or_else(|e| fail(&mpi, e)));
    let mut slab_axis = None;
    let (vol, name, full_dims) = if mode == Mode::Slabs {
        // Slabs: the whole lattice's dims and spacing first (every rank
        // knows them before any slab is read): the view's set-up on them
        // chooses the principal axis the slabs are cut along. Then each
        // rank reads only its planes (any format: the loader keeps the
        // slab's voxels alone), and normalises with the whole volume's
        // range (the smallest and largest over the slabs).
        let (whole, name, dims, spacing) = match &a.volume {
            // Rank 0 reads the whole volume and sends each rank its slab.
            _ if a.broadcast_volume => {
                let mine = (rank == 0).then(|| a.load().unwrap_or_else(|e| fail(&mpi, e)));
                let name = mine.as_ref().map(|m| m.1.clone()).unwrap_or_default();
                let (d, s) = mpi.broadcast_lattice(mine.as_ref().map(|m| &m.0));
                (mine.map(|m| m.0), name, d, s)
            }
            Some(p) => {
                let opts = a.vol.options(p).unwrap_or_else(|e| fail(&mpi, e));
                let d = ocray::volume::lattice_dims(p, &opts).unwrap_or_else(|e| fail(&mpi, e.into()));
                let s = match plan.params.view {
                    // An axis view's slabs need no spacing (a per-ray one's
                    // rays do).
                    ocray::render::ViewSpec::Axis(_) if !plan.params.per_ray() => [1.0; 3],
                    _ => lattice_spacing(p, &opts).unwrap_or_else(|e| fail(&mpi, e)),
                };
                (None, p.display().to_string(), d, s)
            }
            // The built-in scene is made whole, then cropped.
            None => {
                let (v, name) = a.load().unwrap_or_else(|e| fail(&mpi, e));
                let (d, s) = (v.dims(), v.spacing());
                (Some(v), name, d, s)
            }
        };
        let axis = slab_view_axis(&mut plan.params, dims, spacing).unwrap_or_else(|e| fail(&mpi, e));
        slab_axis = Some(axis);
        let slab = ocray::cluster::slab_of(dims[axis], rank, mpi.size());
        let slab_vol = match (&a.volume, whole) {
            (_, whole) if a.broadcast_volume => {
                mpi.scatter_slabs(whole, axis).unwrap_or_else(|e| fail(&mpi, e.into())).0
            }
            (Some(p), _) => {
                let mut opts = a.vol.options(p).unwrap_or_else(|e| fail(&mpi, e));
                opts.planes = Some((axis, slab.planes.0, slab.planes.1));
                let (v, warnings) =
                    ocray::volume::load_with_warnings(p, &opts).unwrap_or_else(|e| fail(&mpi, e.into()));
                // Every rank's loader says the same: rank 0 prints it.
                if rank == 0 {
                    super::args::defer_warnings(warnings);
                }
                v
            }
            (None, Some(v)) => v
                .crop(axis, slab.planes.0, slab.planes.1)
                .unwrap_or_else(|e| fail(&mpi, CliError::Internal(e.to_string()))),
            (None, None) => fail(&mpi, CliError::Internal("the built-in scene was not made".into())),
        };
        let (lo, hi) = slab_vol.default_lo_hi();
        let (lo, hi) = mpi.all_min_max(lo, hi);
        plan.params.lo = Some(plan.params.lo.unwrap_or(lo));
        plan.params.hi = Some(plan.params.hi.unwrap_or(hi));
        (slab_vol, name, dims)
    } else if a.broadcast_volume {
        let mine = (rank == 0).then(|| a.load().unwrap_or_else(|e| fail(&mpi, e)));
        let name = mine.as_ref().map(|m| m.1.clone()).unwrap_or_default();
        let vol = mpi.broadcast_volume(mine.map(|m| m.0)).unwrap_or_else(|e| fail(&mpi, e.into()));
        let d = vol.dims();
        (vol, name, d)
    } else {
        let (v, name) = a.load().unwrap_or_else(|e| fail(&mpi, e));
        let d = v.dims();
        (v, name, d)
    };
    let mut opts = a.opts.clone();
    if opts.backend == "vulkan" && opts.gpu.device.is_none() {
        // One GPU per rank on a node, by local rank, where there are several.
        if let Ok(devs) = ocray::gpu::describe_devices() {
            let usable: Vec<usize> = devs.iter().filter(|d| d.refusal.is_none()).map(|d| d.index).collect();
            if usable.len() > 1 {
                opts.gpu.device = Some(usable[mpi.local_rank() % usable.len()].to_string());
            }
        }
    }
    let slab_note = slab_axis.map(|axis| (axis, ocray::cluster::slab_of(full_dims[axis], rank, mpi.size())));
    // Slabs choose a data-dependent TF (`auto`) from the whole volume's
    // histogram, summed over the ranks: every rank renders with the TF one
    // process would choose. Every rank takes the same branch (the same
    // options), so all join the reduction.
    let tf = match slab_note {
        Some((axis, _)) => a.opts.transfer_function_with(&vol, &plan.params, plan.default_tf, |norm| {
            mpi.slabs_auto_tf(&vol, norm, axis, full_dims)
        }),
        None => a.opts.transfer_function(&vol, &plan.params, plan.default_tf),
    }
    .unwrap_or_else(|e| fail(&mpi, e));
    let inner = opts.backend().unwrap_or_else(|e| fail(&mpi, e));
    let mut cluster = Cluster::new(mpi, mode, a.tile, inner);
    if slab_note.is_some() {
        cluster.set_lattice(full_dims);
    }
    // Warm frames first (every rank renders as many), then the one written.
    let mut times = vec![];
    for _ in 1..a.repeat {
        let f = ocray::render::render_frame(&mut cluster, &vol, &tf.0, &plan.params)
            .unwrap_or_else(|e| fail(cluster.mpi(), e.into()));
        times.push(f.stats.seconds);
    }
    let (mut frame, warnings) = match files.as_mut() {
        Some(f) => a.render_with(&plan, &vol, tf, &mut cluster, f),
        None => ocray::render::render_frame(&mut cluster, &vol, &tf.0, &plan.params)
            .map(|f| (f, vec![]))
            .map_err(CliError::from),
    }
    .unwrap_or_else(|e| fail(cluster.mpi(), e));
    times.push(frame.stats.seconds);
    if rank != 0 {
        return Ok(ExitCode::SUCCESS);
    }
    frame.stats.seconds = median(&times);
    if let Some(f) = files.take() {
        f.commit().unwrap_or_else(|e| fail(cluster.mpi(), e));
    }
    super::args::print_warnings(&warnings);
    let reports = cluster.reports();
    // The dynamic master renders nothing: the balance is the workers'.
    let workers: Vec<f64> = reports
        .iter()
        .filter(|r| !(mode == Mode::Dynamic && reports.len() > 1 && r.rank == 0))
        .map(|r| r.render_s)
        .collect();
    let mean = workers.iter().sum::<f64>() / workers.len().max(1) as f64;
    let max = workers.iter().copied().fold(0.0, f64::max);
    let imbalance = if mean > 0.0 { max / mean } else { 1.0 };
    let s = &frame.stats;
    if a.json {
        let mut summary = a.summary(&plan, &vol, &name, &frame, cluster.name(), None);
        summary["dims"] = serde_json::json!(full_dims);
        if a.repeat > 1 {
            summary["repeat_seconds"] = serde_json::json!(times);
        }
        summary["cluster"] = serde_json::json!({
            "mode": mode.name(),
            "ranks": reports.len(),
            "tile": cluster.tile(),
            "imbalance": imbalance,
            "per_rank": reports.iter().map(|r| serde_json::json!({
                "rank": r.rank, "render_s": r.render_s, "tiles": r.tiles, "idle_s": r.idle_s,
                "comm_s": r.comm_s, "bytes_sent": r.bytes_sent,
                "gpu": r.gpu.iter().map(|(stage, count, total)| serde_json::json!({"stage": stage, "count": count, "total_s": total})).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        });
        say!("{summary}");
    } else {
        if let Some((axis, slab)) = slab_note {
            say!(
                "slabs along {}: rank 0 holds planes {}..={} of {} (its cells {}..{})",
                ["x", "y", "z"][axis],
                slab.planes.0,
                slab.planes.1,
                full_dims[axis],
                slab.cells.0,
                slab.cells.1
            );
        }
        say!(
            "rendered {name} on {} ranks ({}{}), {}x{} px, render time {:.4} s{}, {:.3e} samples/s, backend {}",
            reports.len(),
            mode.name(),
            if mode == Mode::Dynamic { format!(", {0}x{0} tiles", cluster.tile()) } else { String::new() },
            frame.image.width,
            frame.image.height,
            s.seconds,
            if a.repeat > 1 { format!(" (median of {})", a.repeat) } else { String::new() },
            s.samples_per_second(),
            cluster.name()
        );
        for r in reports {
            say!(
                "  rank {}: render {:.4} s, {} region(s), idle {:.4} s, communication {:.4} s, {} bytes sent",
                r.rank,
                r.render_s,
                r.tiles,
                r.idle_s,
                r.comm_s,
                r.bytes_sent
            );
            if !r.gpu.is_empty() {
                let stages: Vec<String> = r.gpu.iter().map(|(s, _, t)| format!("{s} {:.3} ms", t * 1e3)).collect();
                say!("    gpu: {}", stages.join(", "));
            }
        }
        say!("  load imbalance (max / mean render time) {imbalance:.3}");
        for (o, _) in &plan.planned {
            say!("wrote {}", o.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The whole volume's spacing, its voxels unread: `--spacing`, or a
/// one-plane slab's (a slab keeps the whole volume's spacing).
#[cfg(feature = "mpi")]
fn lattice_spacing(p: &std::path::Path, opts: &ocray::volume::LoadOptions) -> CliResult<[f64; 3]> {
    if let Some(s) = opts.spacing {
        return Ok(s);
    }
    let mut one = opts.clone();
    one.planes = Some((2, 0, 0));
    Ok(ocray::volume::load(p, &one)?.spacing())
}

/// The axis `slabs` cuts along for `view` of a lattice of `dims` and
/// `spacing`: an axis view's, or a camera's principal axis (SPEC 7). A
/// camera that is exactly an axis view becomes that view, as one process
/// renders it by the axis path.
#[cfg(feature = "mpi")]
fn slab_view_axis(params: &mut ocray::render::RenderParams, dims: [usize; 3], spacing: [f64; 3]) -> CliResult<usize> {
    use ocray::render::{camera, rays, ViewSpec};
    if params.per_ray() {
        // A per-ray view's principal axis, from its set-up on the lattice.
        let cam = match &params.view {
            ViewSpec::Axis(v) => camera::Camera::of_view(*v),
            ViewSpec::Oblique(c) => c.clone(),
            ViewSpec::Anatomical(..) => return Err(CliError::input(ocray::cluster::SLABS_VIEWS)),
        };
        let r = rays::ray_setup(&cam, &params.projection, &params.cuts, params.blend, dims, spacing)?;
        return Ok(r.o.axis);
    }
    let view = &mut params.view;
    match view {
        ViewSpec::Axis(v) => Ok(v.axis()),
        ViewSpec::Oblique(cam) => {
            let o = camera::oblique(cam, dims, spacing)?;
            if let Some(v) = camera::axis_equivalent(&o) {
                *view = ViewSpec::Axis(v);
            }
            Ok(o.axis)
        }
        ViewSpec::Anatomical(..) => Err(CliError::input(ocray::cluster::SLABS_VIEWS)),
    }
}

/// The median of `t` (not empty).
#[cfg(feature = "mpi")]
fn median(t: &[f64]) -> f64 {
    let mut t = t.to_vec();
    t.sort_by(f64::total_cmp);
    let m = t.len() / 2;
    if t.len() % 2 == 1 {
        t[m]
    } else {
        (t[m - 1] + t[m]) / 2.0
    }
}
