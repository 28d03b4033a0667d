//! The Vulkan backend on lavapipe (or whatever device is best), always with
//! the validation layer: conformance (axis, oblique and per-ray views), CPU
//! vs GPU, GLSL vs Rust correction, TF segments and ray plans, timestamps
//! and the profile / trace files.

mod common;

use ocray::correction::{correct_cell_f32, Correction};
use ocray::cpu::CpuBackend;
use ocray::gpu::{DeviceChoice, GpuMode, VulkanBackend};
use ocray::render::{
    Backend, Blend, Camera, Cuts, Pinhole, Projection, RaySetup, Region, RenderParams, View, ViewSpec,
};
use ocray::tf::ControlPoint;
use std::path::Path;

fn backend() -> VulkanBackend {
    VulkanBackend::new(&DeviceChoice::Best, true).expect("a Vulkan device with the validation layer")
}

fn backend_in(mode: GpuMode) -> VulkanBackend {
    let mut b = backend();
    b.set_mode(mode);
    b
}

#[test]
fn all_conformance_cases_pass_on_vulkan_fused() {
    conformance(GpuMode::Fused);
}

/// The paper's per-sample pipeline (`--gpu-tables off`): the TF and the
/// correction evaluated per sample in the shader.
#[test]
fn all_conformance_cases_pass_on_vulkan_fused_per_sample() {
    let mut b = backend_in(GpuMode::Fused);
    b.set_tables(false);
    common::assert_conformance(&mut b);
}

/// Every case of the tables' tests: an 8-bit (pair and cell tables) and a
/// 16-bit volume (q-table and runs only), N = 1 and 5, every correction,
/// shaded and not, over a band of 16 rows.
fn table_cases(mut f: impl FnMut(&str, &ocray::volume::Volume, &ocray::tf::TransferFunction, &RenderParams)) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sets = [
        ("../shared/data/engine_256x256x128_uint8.raw", "../shared/peers/tfs/engine.json"),
        ("../shared/data/headsq_64x64x93_uint16.raw", "../shared/peers/tfs/engine.json"),
    ];
    for (path, tf) in sets {
        let vol = ocray::volume::load(&root.join(path), &Default::default()).expect("volume");
        let (lo, hi) = vol.default_lo_hi();
        let tf = ocray::tf::load(&root.join(tf), lo, hi).expect("tf");
        let (w, h) = image_size(&vol, &RenderParams::default());
        let band = Region { x: 0, y: h / 2 - 8, width: w, height: 16 };
        for n in [1, 5] {
            for mode in Correction::ALL {
                for shading in [false, true] {
                    let p = RenderParams {
                        oversample: n,
                        correction: mode,
                        shading,
                        region: Some(band),
                        ..Default::default()
                    };
                    f(path, &vol, &tf, &p);
                }
            }
        }
    }
}

/// The exact tables on the GPU give the CPU's image within float32
/// rounding: every correction, shaded and not, N = 1 and 5, an 8-bit
/// (pair and cell tables) and a 16-bit volume (q-table and runs only).
#[test]
fn gpu_tables_match_the_cpu_and_the_per_sample_shader() {
    let mut tables = backend_in(GpuMode::Fused);
    let mut per_sample = backend_in(GpuMode::Fused);
    per_sample.set_tables(false);
    let mut cpu = CpuBackend::new();
    table_cases(|path, vol, tf, p| {
        let (n, mode, shading) = (p.oversample, p.correction, p.shading);
        let a = cpu.render(vol, tf, p).unwrap();
        let b = tables.render(vol, tf, p).unwrap();
        let c = per_sample.render(vol, tf, p).unwrap();
        assert!(a.image.pixels.iter().any(|px| px[3] > 0.05), "{path}: an empty band");
        let (dt, ds) = (max_diff(&a.image.pixels, &b.image.pixels), max_diff(&a.image.pixels, &c.image.pixels));
        assert!(dt <= 1e-5 && ds <= 1e-5, "{path} N={n} {mode} shading {shading}: tables {dt}, per sample {ds}");
    });
}

/// The slice pipeline with the exact tables (`composite_tables.comp`, the
/// same device tables as the fused path) gives the fused tables' image bit
/// for bit and the CPU's within float32 rounding; `--gpu-tables off` keeps
/// the paper's per-sample slices, also within rounding: every correction,
/// shaded and not, N = 1 and 5, an 8-bit (pair and cell tables) and a
/// 16-bit volume (q-table and runs only).
#[test]
fn slice_pipeline_tables_match_the_fused_tables_the_cpu_and_the_per_sample_slices() {
    let mut fused = backend_in(GpuMode::Fused);
    let mut slices = backend_in(GpuMode::Slices);
    let mut per_sample = backend_in(GpuMode::Slices);
    per_sample.set_tables(false);
    let mut cpu = CpuBackend::new();
    table_cases(|path, vol, tf, p| {
        let (n, mode, shading) = (p.oversample, p.correction, p.shading);
        let a = cpu.render(vol, tf, p).unwrap();
        let f = fused.render(vol, tf, p).unwrap();
        let b = slices.render(vol, tf, p).unwrap();
        let c = per_sample.render(vol, tf, p).unwrap();
        let stages: Vec<String> = b.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
        assert!(stages.contains(&"composite".to_string()), "{stages:?}");
        // One composite dispatch a batch: no gradient or intermediate slices.
        let per_cell = ["interpolate", "gradient"].iter().any(|s| stages.contains(&s.to_string()));
        assert!(!per_cell, "tables: the batched composite only, {stages:?}");
        assert!(a.image.pixels.iter().any(|px| px[3] > 0.05), "{path}: an empty band");
        assert!(
            b.image == f.image,
            "{path} N={n} {mode} shading {shading}: slices and fused tables differ by {}",
            max_diff(&b.image.pixels, &f.image.pixels)
        );
        let (dt, ds) = (max_diff(&a.image.pixels, &b.image.pixels), max_diff(&a.image.pixels, &c.image.pixels));
        assert!(dt <= 1e-5 && ds <= 1e-5, "{path} N={n} {mode} shading {shading}: tables {dt}, per sample {ds}");
    });
}

/// Cells of more than 16 samples keep no array of their opacities (the CTF
/// solvers fetch each again): the CPU's image within float32 rounding, with
/// the tables (a 16-bit volume: no pair table) and per sample, both
/// pipelines, shaded and not.
#[test]
fn cells_of_many_samples_match_the_cpu() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join("../shared/data/headsq_64x64x93_uint16.raw"), &Default::default())
        .expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join("../shared/peers/tfs/engine.json"), lo, hi).expect("tf");
    let mut cpu = CpuBackend::new();
    let mut gpus: Vec<(String, VulkanBackend)> = vec![];
    for mode in [GpuMode::Fused, GpuMode::Slices] {
        for tables in [true, false] {
            let mut b = backend_in(mode);
            b.set_tables(tables);
            gpus.push((format!("{mode:?} tables {tables}"), b));
        }
    }
    for n in [17, 24] {
        for correction in [Correction::Ctf, Correction::CtfQuadratic] {
            for shading in [false, true] {
                let p = RenderParams { oversample: n, correction, shading, ..Default::default() };
                let a = cpu.render(&vol, &tf, &p).unwrap();
                assert!(a.image.pixels.iter().any(|px| px[3] > 0.05), "an empty image");
                for (name, gpu) in gpus.iter_mut() {
                    let b = gpu.render(&vol, &tf, &p).unwrap();
                    let d = max_diff(&a.image.pixels, &b.image.pixels);
                    assert!(d <= 1e-5, "{name} N={n} {correction} shading {shading}: {d}");
                }
            }
        }
    }
}

/// The paper's per-sample slice pipeline (`--gpu-tables off`).
#[test]
fn all_conformance_cases_pass_on_vulkan_slices_per_sample() {
    let mut b = backend_in(GpuMode::Slices);
    b.set_tables(false);
    common::assert_conformance(&mut b);
}

/// The work-group shape (chosen per view, or forced) never changes a bit:
/// both pipelines, tables on and off, views along z (columns along x), y
/// and x (x the depth axis), against 8 × 8, 64 × 1, 1 × 64 and 5 × 3 (a
/// ragged edge every way).
#[test]
fn the_work_group_shape_never_changes_a_bit() {
    let vol = ocray::volume::phantom::figure1([45, 38, 33]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let f32_voxels = ocray::volume::Volume::new(
        vol.dims(),
        [1.0; 3],
        ocray::volume::Voxels::F32(match vol.voxels() {
            ocray::volume::Voxels::U8(d) => d.iter().map(|&x| x as f32 * 0.75).collect(),
            _ => unreachable!("the phantom is 8-bit"),
        }),
    )
    .unwrap();
    for v in [&vol, &f32_voxels] {
        for axis in [View::PosZ, View::NegY, View::PosX] {
            for mode in [GpuMode::Fused, GpuMode::Slices] {
                for tables in [true, false] {
                    let mut be = backend_in(mode);
                    be.set_tables(tables);
                    let p = RenderParams {
                        oversample: 3,
                        correction: Correction::Ctf,
                        view: axis.into(),
                        ..Default::default()
                    };
                    let want = be.render(v, &tf, &p).unwrap();
                    assert!(want.image.pixels.iter().any(|px| px[3] > 0.05), "an empty image");
                    for shape in [[8, 8], [64, 1], [1, 64], [5, 3]] {
                        be.set_workgroup(Some(shape)).unwrap();
                        let got = be.render(v, &tf, &p).unwrap();
                        assert!(got.image == want.image, "{axis:?} {mode:?} tables {tables} {shape:?}");
                    }
                }
            }
        }
    }
    assert!(backend().set_workgroup(Some([0, 4])).is_err());
    assert!(backend().set_workgroup(Some([64, 64])).is_err());
}

/// `glsl/lib/tf.glsl`'s O(1) segment lookup gives the segment of a search
/// over every point (the Rust mirror `TfGrid::segment` too): at every
/// point, one float32 step either side, at steps (repeated positions),
/// between points, at 0 and 1, for the presets and for TFs of many points.
#[test]
fn glsl_tf_segments_match_rust_and_the_full_search() {
    let mut be = backend();
    let mut tfs: Vec<ocray::tf::TransferFunction> =
        ["phantom", "grey-ramp"].iter().map(|n| ocray::tf::preset(n).unwrap()).collect();
    let steps = [(0.0, 0.0), (0.25, 0.0), (0.25, 1.0), (0.5, 0.3), (0.5, 0.6), (0.5, 0.9), (1.0, 1.0)];
    let many: Vec<(f64, f64)> = (0..500).map(|i| ((i as f64 / 499.0).powi(3), (i % 7) as f64 / 7.0)).collect();
    let inner = [(0.3, 0.5), (0.3, 0.2), (0.7, 1.0)];
    for pts in [&steps[..], &many[..], &inner[..]] {
        let points = pts.iter().map(|&(s, a)| ControlPoint { s, rgba: [1.0, 0.5, 0.25, a] }).collect();
        tfs.push(ocray::tf::TransferFunction::from_points(points).unwrap());
    }
    for tf in &tfs {
        let pos: Vec<f32> = tf.points().iter().map(|p| p.s as f32).collect();
        let mut values: Vec<f32> = (0..=4096).map(|i| i as f32 / 4096.0).collect();
        for &p in &pos {
            values.extend([p, f32::from_bits(p.to_bits().saturating_sub(1)), f32::from_bits(p.to_bits() + 1)]);
        }
        values.retain(|s| (0.0..=1.0).contains(s));
        let glsl = be.tf_segments(tf, &values).unwrap();
        let grid = ocray::gpu::TfGrid::new(&pos);
        for (s, g) in values.iter().zip(&glsl) {
            let want = ocray::gpu::segment_by_search(&pos, *s);
            assert_eq!(*g, want, "GLSL at {s} ({} points)", pos.len());
            assert_eq!(grid.segment(&pos, *s), want, "Rust at {s} ({} points)", pos.len());
        }
    }
}

#[test]
fn all_conformance_cases_pass_on_vulkan_slices() {
    conformance(GpuMode::Slices);
}

#[test]
fn all_oblique_conformance_cases_pass_on_vulkan_fused() {
    common::assert_oblique_conformance(&mut backend_in(GpuMode::Fused));
}

#[test]
fn all_oblique_conformance_cases_pass_on_vulkan_slices() {
    common::assert_oblique_conformance(&mut backend_in(GpuMode::Slices));
}

fn conformance(mode: GpuMode) {
    common::assert_conformance(&mut backend_in(mode));
}

fn lcg(st: &mut u64) -> f32 {
    *st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*st >> 40) as f32) / (1u64 << 24) as f32
}

#[test]
fn glsl_correction_matches_rust_on_a_table_of_cells() {
    let mut be = backend();
    for n in [1usize, 2, 3, 5, 8, 16] {
        let mut st = 7 + n as u64;
        let mut cells: Vec<f32> = vec![];
        for i in 0..400 {
            let scale = [1.0, 0.1, 0.003, 0.9999][i % 4];
            cells.extend((0..n).map(|_| lcg(&mut st) * scale));
        }
        // Edge cases: transparent entry, opaque entry, all zero, all one, homogeneous.
        for edge in [0.0f32, 1.0, 0.5, 1e-7] {
            cells.extend((0..n).map(|j| if j == 0 { edge } else { 0.6 }));
            cells.extend(std::iter::repeat_n(edge, n));
        }
        // L = 1 (axis views) and oblique cell lengths either side of it.
        for l in [1.0f32, 1.37, 0.6] {
            for mode in Correction::ALL {
                let gpu = be.correct_cells(mode, n, l, &cells).expect("GLSL correction");
                for (c, (cell, got)) in cells.chunks(n).zip(gpu.chunks(n)).enumerate() {
                    let mut want = cell.to_vec();
                    correct_cell_f32(mode, &mut want, l);
                    let slack = if mode == Correction::CtfQuadratic { quadratic_slack(cell, l) } else { 0.0 };
                    for j in 0..n {
                        let tol = 2e-6 * want[j].abs().max(1e-3) + slack * want[j].abs();
                        assert!(
                            (got[j] - want[j]).abs() <= tol,
                            "{mode} n={n} L={l} cell {c} {cell:?}: glsl {got:?} rust {want:?}"
                        );
                    }
                }
            }
        }
    }
}

/// The relative error a few float32 roundings of `D = e1² - 4·e2·A`
/// (and of `A = 1 - (1 - α_1)^L` when `L != 1`) cause in the quadratic
/// CTF factor `2A / (e1 + √D)`: where the discriminant nearly cancels, two
/// correct float32 evaluations differ by far more than an ulp.
fn quadratic_slack(cell: &[f32], l: f32) -> f32 {
    let (mut e1, mut e2) = (0.0f64, 0.0f64);
    for &a in cell {
        e2 += e1 * a as f64;
        e1 += a as f64;
    }
    let a = -((l as f64) * (-(cell[0] as f64)).ln_1p()).exp_m1();
    let d = e1 * e1 - 4.0 * e2 * a;
    if e1 <= 0.0 || d <= 0.0 {
        return 0.0;
    }
    let dd = 4.0 * f32::EPSILON as f64 * (e1 * e1 + 4.0 * e2 * a);
    (dd / (2.0 * d.sqrt() * (e1 + d.sqrt()))).min(1.0) as f32
}

/// A GPU frame's stages, in the order they first appear.
fn stage_names(f: &ocray::render::Frame) -> Vec<String> {
    f.profile.as_ref().unwrap().totals().into_iter().map(|t| t.stage).collect()
}

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    a.iter().zip(b).flat_map(|(x, y)| (0..4).map(move |c| (x[c] - y[c]).abs())).fold(0.0, f32::max)
}

/// CPU vs Vulkan (both pipelines) on a real volume, the whole image, N = 1,
/// 2, 5, all corrections, shading on: ERT off within 1e-5 per channel; ERT
/// on (N = 5) within SPEC 9's allowance.
fn cpu_vs_vulkan(path: &str, tf: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join(path), &Default::default()).expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join(tf), lo, hi).expect("tf");
    let mut fused = backend_in(GpuMode::Fused);
    let mut slices = backend_in(GpuMode::Slices);
    let mut cpu = CpuBackend::new();
    for n in [1, 2, 5] {
        for mode in Correction::ALL {
            for ert in [false, true] {
                if ert && n != 5 {
                    continue;
                }
                let p = RenderParams { oversample: n, correction: mode, ert, ..Default::default() };
                let a = cpu.render(&vol, &tf, &p).unwrap();
                // SPEC 9 between backends; with ERT, plus 1e-4·max|C| (max|C| ≤ 1.2 shaded).
                let tol = if ert { 1e-5 + 1.2e-4 } else { 1e-5 };
                for (name, gpu) in [("fused", &mut fused), ("slices", &mut slices)] {
                    let b = gpu.render(&vol, &tf, &p).unwrap();
                    let d = max_diff(&a.image.pixels, &b.image.pixels);
                    assert!(d <= tol, "{path} {name} N={n} {mode} ert={ert}: {d}");
                }
            }
        }
    }
}

#[test]
fn cpu_and_vulkan_agree_on_the_engine() {
    cpu_vs_vulkan("../shared/data/engine_256x256x128_uint8.raw", "../shared/peers/tfs/engine.json");
}

#[test]
fn cpu_and_vulkan_agree_on_the_mni_template() {
    cpu_vs_vulkan("../shared/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz", "../shared/peers/tfs/brain.json");
}

#[test]
fn profile_has_every_stage_within_wall_time_and_trace_parses() {
    let vol = ocray::volume::phantom::figure1([48, 40, 36]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let mut be = backend_in(GpuMode::Fused);
    let p = RenderParams { oversample: 3, ..Default::default() };
    let f = be.render(&vol, &tf, &p).unwrap();
    let prof = f.profile.expect("a GPU frame has a profile");
    let totals = prof.totals();
    let names: Vec<&str> = totals.iter().map(|t| t.stage.as_str()).collect();
    // Shaded: the gradient volume is computed once.
    assert_eq!(names, ["upload", "gradients", "march", "readback"]);
    assert!(totals.iter().all(|t| t.total_s > 0.0 && t.count == 1), "{totals:?}");
    let sum: f64 = totals.iter().map(|t| t.total_s).sum();
    assert!(sum <= prof.wall_s, "stages {sum} s > wall {} s", prof.wall_s);
    // A second frame of the same volume neither uploads nor computes the
    // gradients again.
    let f2 = be.render(&vol, &tf, &p).unwrap();
    let names2: Vec<String> = f2.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert_eq!(names2, ["march", "readback"]);
    assert!(f2.image == f.image);
    // The trace is Chrome trace-event JSON: complete events in microseconds.
    let trace: serde_json::Value = serde_json::from_str(&prof.to_trace().to_string()).unwrap();
    let events = trace["traceEvents"].as_array().unwrap();
    assert_eq!(events.len(), 4);
    for e in events {
        assert_eq!(e["ph"], "X");
        assert!(e["ts"].as_f64().unwrap() >= 0.0 && e["dur"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn too_small_a_memory_budget_says_how_much_is_needed() {
    let vol = ocray::volume::phantom::figure1([64, 64, 64]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let mut be = backend();
    be.set_memory_budget(Some(64 << 10));
    let e = be.render(&vol, &tf, &RenderParams::default()).unwrap_err().to_string();
    assert!(e.contains("too small") && e.contains("needs"), "{e}");
    be.set_memory_budget(Some(64 << 20));
    assert!(be.render(&vol, &tf, &RenderParams::default()).is_ok());
}

#[test]
fn n_above_the_shader_limit_is_refused() {
    let vol = ocray::volume::phantom::figure1([8, 8, 8]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let e = backend().render(&vol, &tf, &RenderParams { oversample: 65, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("limit of 64"), "{e}");
}

#[test]
fn slice_pipeline_profile_has_every_stage_of_every_cell() {
    let vol = ocray::volume::phantom::figure1([40, 36, 30]);
    let tf = ocray::tf::preset("phantom").unwrap();
    // The exact tables: one composite dispatch for the batch of 29 cells.
    let mut batched = backend_in(GpuMode::Slices);
    let f = batched.render(&vol, &tf, &RenderParams { oversample: 4, ..Default::default() }).unwrap();
    let stages: Vec<(String, usize)> = f.profile.unwrap().totals().into_iter().map(|t| (t.stage, t.count)).collect();
    let want = [("upload", 30), ("clear", 1), ("composite", 1), ("readback", 1)];
    assert_eq!(stages, want.map(|(s, n)| (s.to_string(), n)));
    // The paper's per-sample pipeline: every stage of every cell.
    let mut be = backend_in(GpuMode::Slices);
    be.set_tables(false);
    let f = be.render(&vol, &tf, &RenderParams { oversample: 4, ..Default::default() }).unwrap();
    let prof = f.profile.unwrap();
    let totals = prof.totals();
    let count = |s: &str| totals.iter().find(|t| t.stage == s).map(|t| t.count).unwrap_or(0);
    // 30 slices, each uploaded once; 29 cells, a composite and an interpolate each.
    assert_eq!(count("composite"), 29);
    assert_eq!(count("interpolate"), 29);
    assert_eq!(count("upload"), 30);
    assert_eq!(count("clear"), 1);
    assert_eq!(count("gradient"), 1);
    assert_eq!(count("readback"), 1);
    assert!(prof.events.iter().all(|e| e.duration_ns > 0.0), "zero-length stage");
    let sum: f64 = totals.iter().map(|t| t.total_s).sum();
    assert!(sum <= prof.wall_s, "stages {sum} s > wall {} s", prof.wall_s);
    assert!(prof.events.iter().filter(|e| e.stage == "composite").all(|e| e.cell.is_some()));
}

#[test]
fn streaming_under_a_budget_below_the_volume_size_matches_the_resident_image() {
    let vol = ocray::volume::phantom::figure1([128, 128, 200]);
    let bytes = vol.len() as u64;
    let tf = ocray::tf::preset("phantom").unwrap();
    let p = RenderParams { oversample: 2, ..Default::default() };
    let resident = backend_in(GpuMode::Fused).render(&vol, &tf, &p).unwrap();
    let mut streamed = backend();
    let budget = 3 << 20;
    assert!(budget < bytes, "the budget must be below the volume's size");
    streamed.set_memory_budget(Some(budget));
    let f = streamed.render(&vol, &tf, &p).unwrap();
    let stages: Vec<String> = f.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert!(stages.contains(&"composite".to_string()), "a budget below the volume must stream: {stages:?}");
    let d = max_diff(&resident.image.pixels, &f.image.pixels);
    assert!(d <= 1e-5 + 1.2e-4, "streamed vs resident: {d}");
    // Fused alone cannot fit: it says so and points at the slice pipeline.
    streamed.set_mode(GpuMode::Fused);
    let e = streamed.render(&vol, &tf, &p).unwrap_err().to_string();
    assert!(e.contains("slices"), "{e}");
}

/// A budget with room for the slice pipeline but not for the exact tables
/// (the 8-bit cell table alone is 1.3 MB) renders per sample, the CPU's image.
#[test]
fn a_budget_too_small_for_the_tables_streams_per_sample() {
    let vol = ocray::volume::phantom::figure1([64, 64, 64]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let p = RenderParams { oversample: 2, shading: false, ..Default::default() };
    let want = CpuBackend::new().render(&vol, &tf, &p).unwrap();
    let mut be = backend_in(GpuMode::Slices);
    be.set_memory_budget(Some(1 << 20));
    let f = be.render(&vol, &tf, &p).unwrap();
    let stages: Vec<String> = f.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert!(stages.contains(&"interpolate".to_string()), "per sample: {stages:?}");
    let d = max_diff(&want.image.pixels, &f.image.pixels);
    assert!(d <= 1e-5, "{d}");
    // Without the budget the same frame uses the tables (no intermediates).
    be.set_memory_budget(None);
    let g = be.render(&vol, &tf, &p).unwrap();
    let stages: Vec<String> = g.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert!(!stages.contains(&"interpolate".to_string()), "tables: {stages:?}");
    assert!(max_diff(&want.image.pixels, &g.image.pixels) <= 1e-5);
}

#[test]
fn gpu_skipping_never_changes_a_bit() {
    let vol = ocray::volume::phantom::figure1([48, 44, 40]);
    let tf = ocray::tf::preset("phantom").unwrap();
    for mode in [GpuMode::Fused, GpuMode::Slices] {
        let mut be = backend_in(mode);
        for correction in [Correction::Classic, Correction::Ctf] {
            let p = RenderParams { oversample: 3, correction, ..Default::default() };
            let on = be.render(&vol, &tf, &p).unwrap();
            let off = be.render(&vol, &tf, &RenderParams { skipping: false, ..p.clone() }).unwrap();
            assert!(on.image == off.image, "{mode:?} {correction}: skipping changed the image");
        }
    }
}

#[test]
fn gpu_regions_are_crops_of_the_cpu_image() {
    let vol = ocray::volume::phantom::figure1([50, 37, 30]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let full =
        CpuBackend::new().render(&vol, &tf, &RenderParams { oversample: 2, ert: false, ..Default::default() }).unwrap();
    let r = ocray::render::Region { x: 7, y: 5, width: 33, height: 19 };
    for mode in [GpuMode::Fused, GpuMode::Slices] {
        let p = RenderParams { oversample: 2, ert: false, region: Some(r), ..Default::default() };
        let part = backend_in(mode).render(&vol, &tf, &p).unwrap();
        assert_eq!((part.image.width, part.image.height), (33, 19));
        let mut d = 0.0f32;
        for y in 0..r.height {
            for x in 0..r.width {
                let (a, b) = (part.image.pixels[y * r.width + x], full.image.pixels[(y + r.y) * 50 + x + r.x]);
                d = (0..4).map(|c| (a[c] - b[c]).abs()).fold(d, f32::max);
            }
        }
        assert!(d <= 1e-5, "{mode:?}: {d}");
    }
}

/// An oblique camera along `dir`, every other setting at its default.
fn oblique(dir: [f64; 3]) -> ViewSpec {
    ViewSpec::Oblique(Camera::new(dir))
}

/// The full image size of `p`'s view of `vol`.
fn image_size(vol: &ocray::volume::Volume, p: &RenderParams) -> (usize, usize) {
    ocray::render::prepare(vol, p).expect("a view").image_size()
}

/// CPU vs Vulkan (both pipelines) on oblique views of a real volume:
/// shading on, ERT off, all corrections at N = 4 and the two that correct
/// a single sample (L != 1) at N = 1, within 1e-5 per channel. To keep the
/// test short on a CPU Vulkan device it renders a band of rows across the
/// whole width (so it holds rays that leave the lattice at both sides).
fn cpu_vs_vulkan_oblique(path: &str, tf: &str, dirs: &[[f64; 3]]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join(path), &Default::default()).expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join(tf), lo, hi).expect("tf");
    let mut fused = backend_in(GpuMode::Fused);
    let mut slices = backend_in(GpuMode::Slices);
    let mut cpu = CpuBackend::new();
    let runs = [(1, vec![Correction::Classic, Correction::Ctf]), (4, Correction::ALL.to_vec())];
    for &dir in dirs {
        let view = oblique(dir);
        let band = common::oblique_band(&vol, &view);
        for (n, modes) in &runs {
            for &mode in modes {
                let p = RenderParams {
                    oversample: *n,
                    correction: mode,
                    ert: false,
                    view: view.clone(),
                    region: Some(band),
                    ..Default::default()
                };
                let a = cpu.render(&vol, &tf, &p).unwrap();
                assert!(a.image.pixels.iter().any(|px| px[3] > 0.05), "{path} {dir:?}: an empty band");
                for (name, gpu) in [("fused", &mut fused), ("slices", &mut slices)] {
                    let b = gpu.render(&vol, &tf, &p).unwrap();
                    let d = max_diff(&a.image.pixels, &b.image.pixels);
                    assert!(d <= 1e-5, "{path} {dir:?} {name} N={n} {mode}: {d}");
                }
            }
        }
    }
}

#[test]
fn cpu_and_vulkan_agree_on_oblique_views_of_the_engine() {
    // Principal axes z and y (the viewer on the -y side).
    cpu_vs_vulkan_oblique(
        "../shared/data/engine_256x256x128_uint8.raw",
        "../shared/peers/tfs/engine.json",
        common::ENGINE_OBLIQUE_DIRS,
    );
}

#[test]
fn cpu_and_vulkan_agree_on_oblique_views_of_the_mni_template() {
    // Principal axes x (the viewer on the +x side) and z (from below).
    cpu_vs_vulkan_oblique(
        "../shared/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
        "../shared/peers/tfs/brain.json",
        common::MNI_OBLIQUE_DIRS,
    );
}

#[test]
fn oblique_streaming_under_a_budget_below_the_volume_size_matches_the_resident_image() {
    let vol = ocray::volume::phantom::figure1([64, 64, 400]);
    let bytes = vol.len() as u64;
    let tf = ocray::tf::preset("phantom").unwrap();
    // The image's centre, so its buffers fit the budget too.
    let cam = Camera { size: Some((64, 64)), ..Camera::new([0.2, -0.3, 1.0]) };
    let p = RenderParams { oversample: 2, view: ViewSpec::Oblique(cam), ..Default::default() };
    let resident = backend_in(GpuMode::Fused).render(&vol, &tf, &p).unwrap();
    let mut streamed = backend();
    let budget = 1 << 20;
    assert!(budget < bytes, "the budget must be below the volume's size");
    streamed.set_memory_budget(Some(budget));
    let f = streamed.render(&vol, &tf, &p).unwrap();
    let stages: Vec<String> = f.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert!(stages.contains(&"resample".to_string()), "a budget below the volume must stream: {stages:?}");
    let d = max_diff(&resident.image.pixels, &f.image.pixels);
    assert!(d <= 1e-5 + 1.2e-4, "streamed vs resident: {d}");
    streamed.set_mode(GpuMode::Fused);
    let e = streamed.render(&vol, &tf, &p).unwrap_err().to_string();
    assert!(e.contains("slices"), "{e}");
}

#[test]
fn oblique_gpu_regions_are_crops_of_the_cpu_image() {
    let vol = ocray::volume::phantom::figure1([50, 37, 30]);
    let tf = ocray::tf::preset("phantom").unwrap();
    for dir in [[0.4, -0.3, 1.0], [-1.0, 0.5, 0.6]] {
        let p = RenderParams { oversample: 2, ert: false, view: oblique(dir), ..Default::default() };
        let (w, _) = image_size(&vol, &p);
        let full = CpuBackend::new().render(&vol, &tf, &p).unwrap();
        let r = Region { x: 7, y: 5, width: 23, height: 19 };
        for mode in [GpuMode::Fused, GpuMode::Slices] {
            let part = backend_in(mode).render(&vol, &tf, &RenderParams { region: Some(r), ..p.clone() }).unwrap();
            assert_eq!((part.image.width, part.image.height), (23, 19));
            let mut d = 0.0f32;
            for y in 0..r.height {
                for x in 0..r.width {
                    let (a, b) = (part.image.pixels[y * r.width + x], full.image.pixels[(y + r.y) * w + x + r.x]);
                    d = (0..4).map(|c| (a[c] - b[c]).abs()).fold(d, f32::max);
                }
            }
            assert!(d <= 1e-5, "{dir:?} {mode:?}: {d}");
        }
    }
}

#[test]
fn oblique_gpu_skipping_never_changes_a_bit() {
    let vol = ocray::volume::phantom::figure1([40, 36, 32]);
    let tf = ocray::tf::preset("phantom").unwrap();
    for mode in [GpuMode::Fused, GpuMode::Slices] {
        let mut be = backend_in(mode);
        for correction in [Correction::Classic, Correction::Ctf] {
            let p = RenderParams { oversample: 3, correction, view: oblique([0.5, 1.0, 0.4]), ..Default::default() };
            let on = be.render(&vol, &tf, &p).unwrap();
            let off = be.render(&vol, &tf, &RenderParams { skipping: false, ..p.clone() }).unwrap();
            assert!(on.image == off.image, "{mode:?} {correction}: skipping changed the image");
        }
    }
}

#[test]
fn oblique_slice_pipeline_profile_has_every_stage_of_every_slice_and_cell() {
    let vol = ocray::volume::phantom::figure1([40, 36, 30]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let mut be = backend_in(GpuMode::Slices);
    let p = RenderParams { oversample: 4, view: oblique([0.3, 0.2, -1.0]), ..Default::default() };
    let prof = be.render(&vol, &tf, &p).unwrap().profile.unwrap();
    let totals = prof.totals();
    let count = |s: &str| totals.iter().find(|t| t.stage == s).map(|t| t.count).unwrap_or(0);
    // 30 slices, each uploaded, its gradients taken and resampled once;
    // 29 cells, an interpolate and a composite each.
    assert_eq!(count("upload"), 30);
    assert_eq!(count("gradient"), 30);
    assert_eq!(count("resample"), 30);
    assert_eq!(count("interpolate"), 29);
    assert_eq!(count("composite"), 29);
    assert_eq!(count("clear"), 1);
    assert_eq!(count("readback"), 1);
    assert!(prof.events.iter().all(|e| e.duration_ns > 0.0), "zero-length stage");
    let sum: f64 = totals.iter().map(|t| t.total_s).sum();
    assert!(sum <= prof.wall_s, "stages {sum} s > wall {} s", prof.wall_s);
    // And the fused path's stages are the axis path's (shaded: the
    // gradient volume first).
    let f = backend_in(GpuMode::Fused).render(&vol, &tf, &p).unwrap();
    let names: Vec<String> = f.profile.unwrap().totals().into_iter().map(|t| t.stage).collect();
    assert_eq!(names, ["upload", "gradients", "march", "readback"]);
}

/// A 16×12×10 ball, values 0..200.
fn small_ball() -> ocray::volume::Volume {
    let dims = [16usize, 12, 10];
    let mut v = Vec::with_capacity(16 * 12 * 10);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let d = |i: usize, n: usize| (i as f64 - (n as f64 - 1.0) / 2.0).powi(2);
                let r2 = d(x, dims[0]) + d(y, dims[1]) + d(z, dims[2]);
                v.push((200.0 * (1.0 - r2 / 30.0)).clamp(0.0, 200.0) as u8);
            }
        }
    }
    ocray::volume::Volume::new(dims, [1.0; 3], ocray::volume::Voxels::U8(v)).unwrap()
}

#[test]
fn images_beyond_the_dispatch_and_binding_limits_render_in_bands() {
    // 600000 px across is 75000 work groups (limit 65535 on lavapipe);
    // 3000 × 3000 px of vec4 is 144 MB (maxStorageBufferRange 128 MiB).
    // Both are cut into bands; the validation layer stays silent and the
    // image is the CPU's.
    let vol = small_ball();
    let tf = ocray::tf::preset("grey-ramp").unwrap();
    let mut cpu = CpuBackend::new();
    for (size, modes) in [((600_000, 2), &[GpuMode::Fused, GpuMode::Slices][..]), ((3000, 3000), &[GpuMode::Fused][..])]
    {
        let cam = ocray::render::Camera { size: Some(size), ..ocray::render::Camera::new([0.3, 0.1, 1.0]) };
        let p = RenderParams { oversample: 2, shading: false, ert: false, view: cam.into(), ..Default::default() };
        let want = cpu.render(&vol, &tf, &p).unwrap();
        for &mode in modes {
            let got = backend_in(mode).render(&vol, &tf, &p).unwrap();
            assert_eq!((got.image.width, got.image.height), size);
            let d = max_diff(&want.image.pixels, &got.image.pixels);
            assert!(d <= 1e-5, "{size:?} {mode:?}: {d}");
            assert!(got.image.pixels.iter().any(|p| p[3] > 0.1), "the ball is in the picture");
        }
    }
}

/// The conformance phantom (40×36×32 u8) and its TF.
fn phantom() -> (ocray::volume::Volume, ocray::tf::TransferFunction) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance");
    let opts = ocray::volume::LoadOptions {
        dims: Some([40, 36, 32]),
        dtype: Some(ocray::volume::DType::U8),
        ..Default::default()
    };
    let vol = ocray::volume::load(&root.join("volumes/phantom_40x36x32_u8.raw"), &opts).expect("phantom");
    let tf = ocray::tf::load(&root.join("tfs/phantom.json"), 0.0, 255.0).expect("tf");
    (vol, tf)
}

/// Oblique slabs of sort-last rendering on both pipelines: each slab
/// volume (its cells' planes and one beside them on each side) placed in
/// the whole lattice (`RenderParams::slab`), its view-order cells marched,
/// gives the CPU's partial image of the same slab within 1e-5 (early
/// termination off), and the partials composited front to back give the
/// pipeline's whole render within 1e-5; for principal axes x, y and z,
/// positive and negative, every correction, N 1–5. The whole lattice as
/// one slab at plane 0 is the plain render bit for bit, and a slab
/// without the ghost plane its gradients read is a parameter error.
#[test]
fn oblique_slabs_on_vulkan_match_the_cpu_and_composite_to_the_whole_render() {
    use ocray::render::{Setup, SlabPlacement};
    let (vol, tf) = phantom();
    let dims = vol.dims();
    let mut gpus = [("fused", backend_in(GpuMode::Fused)), ("slices", backend_in(GpuMode::Slices))];
    let mut cpu = CpuBackend::new();
    // Direction, N, correction, shading; the principal axis and whether the
    // viewer looks along it.
    let cases = [
        ([1.0, 0.6, 2.0], 2, Correction::Ctf, true, 2, true),
        ([0.4, -0.2, -1.0], 1, Correction::Classic, true, 2, false),
        ([-0.3, 1.0, 0.4], 5, Correction::Classic, true, 1, true),
        ([0.3, -1.0, 0.5], 3, Correction::CtfQuadratic, true, 1, false),
        ([2.0, 0.5, -0.3], 4, Correction::None, false, 0, true),
        ([-2.0, 0.5, 0.3], 3, Correction::Ctf, true, 0, false),
    ];
    for (dir, n, correction, shading, axis, positive) in cases {
        let p =
            RenderParams { oversample: n, correction, shading, ert: false, view: oblique(dir), ..Default::default() };
        let Setup::Oblique(o) = ocray::render::prepare(&vol, &p).unwrap() else { panic!("{dir:?}: not oblique") };
        assert_eq!((o.axis, o.positive), (axis, positive), "{dir:?}");
        let slabs = common::slabs(&vol, axis, positive, true);
        let wants: Vec<Vec<[f32; 4]>> = slabs
            .iter()
            .map(|s| {
                let placed = Some(SlabPlacement { lattice: dims, plane0: s.plane0 });
                let q = RenderParams { slab: placed, cells: Some(s.cells), ..p.clone() };
                cpu.render(&s.vol, &tf, &q).unwrap().image.pixels
            })
            .collect();
        for (name, gpu) in gpus.iter_mut() {
            let whole = gpu.render(&vol, &tf, &p).unwrap().image.pixels;
            assert!(whole.iter().any(|px| px[3] > 0.1), "{dir:?} {name}: an empty image");
            let q = RenderParams { slab: Some(SlabPlacement { lattice: dims, plane0: 0 }), ..p.clone() };
            assert!(gpu.render(&vol, &tf, &q).unwrap().image.pixels == whole, "{dir:?} {name}: one slab of all");
            let mut parts = vec![];
            for (s, want) in slabs.iter().zip(&wants) {
                let placed = Some(SlabPlacement { lattice: dims, plane0: s.plane0 });
                let q = RenderParams { slab: placed, cells: Some(s.cells), ..p.clone() };
                let part = gpu.render(&s.vol, &tf, &q).unwrap().image.pixels;
                let d = max_diff(&part, want);
                println!("{dir:?} {name} cells {:?}: vs the CPU {d:e}", s.cells);
                assert!(d <= 1e-5, "{dir:?} {name} cells {:?}: the slab differs from the CPU's by {d}", s.cells);
                parts.push(part);
                // Without either ghost plane its end cells' gradients read.
                let hi = s.plane0 + s.vol.dims()[axis] - 1;
                let short = [(s.plane0 > 0, s.plane0 + 1, hi), (hi + 1 < dims[axis], s.plane0, hi - 1)];
                for (lo, hi) in short.into_iter().filter(|c| c.0).map(|c| (c.1, c.2)) {
                    let cut = vol.crop(axis, lo, hi).unwrap();
                    let q = RenderParams { slab: Some(SlabPlacement { lattice: dims, plane0: lo }), ..q.clone() };
                    let e = gpu.render(&cut, &tf, &q).unwrap_err();
                    assert!(matches!(e, ocray::render::RenderError::Params(_)), "{dir:?} {name}: {e}");
                }
            }
            let d = max_diff(&common::over(&parts), &whole);
            println!("{dir:?} {name}: slabs composited vs the whole render {d:e}");
            assert!(d <= 1e-5, "{dir:?} {name}: the slabs composited differ from the whole render by {d}");
        }
    }
}

/// Axis slabs of sort-last rendering (each slab volume's own cells) on the
/// slice pipeline, with the exact tables and per sample, and on the fused
/// path: every axis view, each slab gives the CPU's partial image within
/// 1e-5 (early termination off; the slice pipeline's tables the fused
/// tables' bit for bit), and the partials composited front to back give
/// the backend's whole render within 1e-5.
#[test]
fn axis_slabs_on_both_pipelines_match_the_cpu_and_composite_to_the_whole_render() {
    let (vol, tf) = phantom();
    let mut per_sample = backend_in(GpuMode::Slices);
    per_sample.set_tables(false);
    let mut gpus = [
        ("fused", backend_in(GpuMode::Fused)),
        ("slices", backend_in(GpuMode::Slices)),
        ("per-sample slices", per_sample),
    ];
    let mut cpu = CpuBackend::new();
    for (i, view) in View::ALL.into_iter().enumerate() {
        let (n, correction, shading) = [(3, Correction::Ctf, true), (2, Correction::Classic, false)][i % 2];
        let p =
            RenderParams { oversample: n, correction, shading, ert: false, view: view.into(), ..Default::default() };
        let slabs = common::slabs(&vol, view.axis(), view.positive(), false);
        let wants: Vec<Vec<[f32; 4]>> = slabs
            .iter()
            .map(|s| cpu.render(&s.vol, &tf, &RenderParams { cells: Some(s.cells), ..p.clone() }).unwrap().image.pixels)
            .collect();
        let mut fused_parts: Vec<Vec<[f32; 4]>> = vec![];
        for (name, gpu) in gpus.iter_mut() {
            let whole = gpu.render(&vol, &tf, &p).unwrap().image.pixels;
            assert!(whole.iter().any(|px| px[3] > 0.1), "{view} {name}: an empty image");
            let mut parts = vec![];
            for (j, (s, want)) in slabs.iter().zip(&wants).enumerate() {
                let q = RenderParams { cells: Some(s.cells), ..p.clone() };
                let part = gpu.render(&s.vol, &tf, &q).unwrap().image.pixels;
                let d = max_diff(&part, want);
                assert!(d <= 1e-5, "{view} {name} cells {:?}: the slab differs from the CPU's by {d}", s.cells);
                if *name == "slices" {
                    assert!(part == fused_parts[j], "{view} cells {:?}: slices and fused tables differ", s.cells);
                }
                parts.push(part);
            }
            let d = max_diff(&common::over(&parts), &whole);
            println!("{view} {name}: slabs composited vs the whole render {d:e}");
            assert!(d <= 1e-5, "{view} {name}: the slabs composited differ from the whole render by {d}");
            if *name == "fused" {
                fused_parts = parts;
            }
        }
    }
}

/// A cell range on the slice pipeline under a `--gpu-memory` budget below
/// the volume's size (batches of a few cells, the ring reused many times):
/// it streams only the range's slices and the one beside each end that
/// their gradients read, composites only its cells, and gives the fused
/// path's image of the same cells within 1e-5; so does the range's slab
/// volume (an oblique one placed in the lattice), axis and oblique views.
#[test]
fn cell_ranges_stream_only_their_slices_under_a_memory_budget() {
    use ocray::render::SlabPlacement;
    let cam = Camera { size: Some((64, 64)), ..Camera::new([0.2, -0.3, 1.0]) };
    let cases = [
        (ocray::volume::phantom::figure1([128, 128, 200]), ViewSpec::Axis(View::NegZ), 3u64 << 20),
        (ocray::volume::phantom::figure1([64, 64, 400]), ViewSpec::Oblique(cam), 1 << 20),
    ];
    let tf = ocray::tf::preset("phantom").unwrap();
    for (vol, view, budget) in cases {
        assert!(budget < vol.len() as u64, "the budget must be below the volume's size");
        let oblique = matches!(view, ViewSpec::Oblique(_));
        let p = RenderParams { oversample: 2, ert: false, view, ..Default::default() };
        let setup = ocray::render::prepare(&vol, &p).unwrap();
        let (slices, cells) = (setup.cells() + 1, setup.cells());
        let (c0, c1) = (cells / 3, 2 * cells / 3);
        let q = RenderParams { cells: Some((c0, c1)), ..p.clone() };
        let mut fused = backend_in(GpuMode::Fused);
        let mut streamed = backend_in(GpuMode::Slices);
        streamed.set_memory_budget(Some(budget));
        let want = fused.render(&vol, &tf, &q).unwrap();
        assert!(want.image.pixels.iter().any(|px| px[3] > 0.1), "{oblique}: an empty image");
        let f = streamed.render(&vol, &tf, &q).unwrap();
        let f_events = f.profile.as_ref().unwrap().events.clone();
        let totals = f.profile.unwrap().totals();
        let count = |s: &str| totals.iter().find(|t| t.stage == s).map(|t| t.count).unwrap_or(0);
        assert_eq!(count("upload"), (c1 + 2).min(slices) - (c0 - 1), "{oblique}: slices streamed");
        if oblique {
            assert_eq!(count("composite"), c1 - c0, "{oblique}: cells composited");
        } else {
            // The batched composite: batches from c0 on, each within the range.
            let firsts: Vec<usize> =
                f_events.iter().filter(|e| e.stage == "composite").filter_map(|e| e.cell).collect();
            assert!(firsts.len() > 1 && firsts[0] == c0, "batches {firsts:?} of cells {c0}..{c1}");
            assert!(firsts.windows(2).all(|w| w[0] < w[1]) && firsts.iter().all(|&k| k < c1), "{firsts:?}");
        }
        let d = max_diff(&want.image.pixels, &f.image.pixels);
        assert!(d <= 1e-5, "{oblique} cells {c0}..{c1}: streamed vs fused {d}");
        // The range's slab volume: its planes c0 - 1 ..= c1 + 1 along the axis.
        let (axis, positive) = match &setup {
            ocray::render::Setup::Axis(_) => (2, false),
            ocray::render::Setup::Oblique(o) => (o.axis, o.positive),
            ocray::render::Setup::Rays(r) => (r.o.axis, r.o.positive),
        };
        assert!(positive == oblique, "+z for the camera, -z for the axis view");
        let len = vol.dims()[axis];
        let (p0, p1) = if positive { (c0, c1) } else { (len - 1 - c1, len - 1 - c0) };
        let slab = vol.crop(axis, p0 - 1, p1 + 1).unwrap();
        let r = match oblique {
            true => RenderParams { slab: Some(SlabPlacement { lattice: vol.dims(), plane0: p0 - 1 }), ..q.clone() },
            // An axis slab's cells are its own: planes 1 ..= c1 - c0 + 1.
            false => RenderParams { cells: Some((1, c1 - c0 + 1)), ..q.clone() },
        };
        let g = streamed.render(&slab, &tf, &r).unwrap();
        let d = max_diff(&want.image.pixels, &g.image.pixels);
        assert!(d <= 1e-5, "{oblique}: the slab volume streamed vs the whole volume's cells on fused {d}");
    }
}

/// The random scenes of tests/random.rs (every stored type, TF, camera and
/// setting) on both pipelines, with the tables and per sample: each within
/// SPEC 9 of the CPU, away from hairline cells.
#[test]
fn random_scenes_match_the_cpu_on_both_pipelines() {
    let (seed, cases) = common::random::schedule(20);
    let mut cpu = CpuBackend::new();
    let (mut failed, mut streamed, mut refused) = (vec![], 0, 0);
    for (mode, tables) in
        [(GpuMode::Fused, true), (GpuMode::Fused, false), (GpuMode::Slices, true), (GpuMode::Slices, false)]
    {
        let mut gpu = backend_in(mode);
        gpu.set_tables(tables);
        for &i in &cases {
            // Each pipeline its own cases, the case number names them.
            let i = i + 1000 * (2 * (mode == GpuMode::Slices) as usize + tables as usize);
            let c = common::random::case(seed, i);
            let want = cpu.render(&c.vol, &c.tf, &c.params).expect("cpu render").image;
            // The slice pipeline, every third case, under a budget of a few
            // slices: it streams them through a short ring.
            let mut r = common::random::Rng::new(seed ^ 0x5EED, i);
            let budget = (mode == GpuMode::Slices && r.chance(0.35)).then(|| r.int(4 << 10, 256 << 10) as u64);
            gpu.set_memory_budget(budget);
            let what = format!("{mode:?} tables {tables} budget {budget:?}, case {i} (seed {seed}): {}", c.describe());
            match gpu.render(&c.vol, &c.tf, &c.params) {
                Err(e) if budget.is_some() && e.to_string().contains("too small") => refused += 1,
                Err(e) => failed.push(format!("{what}: {e}")),
                Ok(f) if f.image.pixels.len() != want.pixels.len() => failed.push(format!("{what}: image size")),
                Ok(f) => {
                    streamed += budget.is_some() as usize;
                    let d = max_diff(&f.image.pixels, &want.pixels);
                    if d > c.tolerance() && !common::random::hairline(&c) {
                        failed.push(format!("{what}: Vulkan vs CPU {d:.3e} > {:.3e}", c.tolerance()));
                    }
                }
            }
        }
    }
    println!("{streamed} slice-pipeline cases streamed under a budget, {refused} budgets refused as too small");
    assert!(failed.is_empty(), "{} failed:\n{}", failed.len(), failed.join("\n"));
    assert!(streamed > 0 || cases.len() < 10, "no case streamed under a budget");
}

// ---- SPEC 10–12: perspective views, crop box and clip planes, projection modes.

#[test]
fn all_views_conformance_cases_pass_on_vulkan_fused() {
    common::assert_views_conformance(&mut backend_in(GpuMode::Fused));
}

#[test]
fn all_views_conformance_cases_pass_on_vulkan_slices() {
    common::assert_views_conformance(&mut backend_in(GpuMode::Slices));
}

/// A pinhole at `eye` (or the default eye) with field `fov`.
fn perspective(fov: f64, eye: Option<[f64; 3]>, look_at: Option<[f64; 3]>) -> Projection {
    Projection::Perspective(Pinhole { fov, eye, look_at })
}

/// The set-up of a per-ray view of a lattice of `dims` (unit spacing
/// unless given).
fn ray_setup(cam: &Camera, proj: &Projection, cuts: &Cuts, blend: Blend, dims: [usize; 3], s: [f64; 3]) -> RaySetup {
    ocray::render::rays::ray_setup(cam, proj, cuts, blend, dims, s).expect("a per-ray view")
}

/// An eye at `eye` inside a lattice 16 planes deep along z, looking
/// obliquely with a 120° field: the rays on one side cross the z planes the
/// other way (r_z < 0).
fn reversed_view(eye: [f64; 3]) -> (Camera, Projection) {
    let cam = Camera { size: Some((24, 16)), ..Camera::new([0.0, 0.0, 1.0]) };
    (cam, perspective(120.0, Some(eye), Some([eye[0] + 1.0, eye[1] + 0.1, eye[2] + 1.2])))
}

/// [`reversed_view`] from the centre of a 20×18×16 lattice.
const REVERSED_EYE: [f64; 3] = [9.5, 8.5, 7.3];

/// `glsl/lib/rays.glsl`'s plans are `RaySetup::plan`'s to ~1e-12: a
/// perspective view from the default eye, an eye inside the lattice with
/// rays that cross the planes both ways, an orthographic view with a crop
/// box and clip planes, and a perspective one with cuts: every pixel.
#[test]
fn glsl_ray_plans_match_rust() {
    let mut be = backend();
    let cuts = Cuts {
        crop: Some([2.5, 30.2, 1.7, 27.0, 3.1, 20.9]),
        planes: vec![[10.0, 9.0, 8.0, 0.3, -0.5, 0.8], [15.0, 15.0, 15.0, -1.0, -0.2, 0.1]],
        slab: None,
        crop_ras: None,
    };
    let (rev_cam, rev) = reversed_view(REVERSED_EYE);
    let setups = [
        ray_setup(
            &Camera::new([0.6, 0.25, 1.5]),
            &perspective(30.0, None, None),
            &Cuts::default(),
            Blend::Composite,
            [40, 36, 32],
            [1.0, 1.0, 1.5],
        ),
        ray_setup(&rev_cam, &rev, &Cuts::default(), Blend::Composite, [20, 18, 16], [1.0; 3]),
        ray_setup(
            &Camera::new([1.0, -0.6, 0.3]),
            &Projection::Orthographic,
            &cuts,
            Blend::Mip,
            [33, 29, 25],
            [1.0, 0.9, 1.2],
        ),
        ray_setup(
            &Camera::new([-0.3, 1.0, 0.4]),
            &perspective(50.0, None, None),
            &cuts,
            Blend::Average,
            [33, 29, 25],
            [1.0; 3],
        ),
    ];
    let mut steps = std::collections::BTreeSet::new();
    for (n, r) in setups.iter().enumerate() {
        let (w, h) = r.image_size();
        let pixels: Vec<(usize, usize)> = (0..h).flat_map(|j| (0..w).map(move |i| (i, j))).collect();
        let gpu = be.ray_plans(r, &pixels).expect("GLSL plans");
        let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        let close3 = |a: glam::DVec3, b: glam::DVec3| (0..3).all(|c| close(a[c], b[c]));
        for (&(i, j), (g, kept)) in pixels.iter().zip(&gpu) {
            let want = r.plan(i, j);
            let what = format!("set-up {n} pixel ({i}, {j}): glsl {g:?}, rust {want:?}");
            assert_eq!((g.m0, g.step, g.cells), (want.m0, want.step, want.cells), "{what}");
            assert!(close3(g.q0, want.q0) && close3(g.dq, want.dq), "{what}");
            assert!(close3(g.light, want.light) && close(g.l, want.l), "{what}");
            assert!(close(g.keep.0, want.keep.0) && close(g.keep.1, want.keep.1), "{what}");
            assert_eq!(*kept, want.kept_cells(), "{what}");
            if n == 1 {
                steps.insert((want.step, want.cells));
            }
        }
    }
    // The eye inside: rays of both orders.
    assert!(steps.iter().any(|s| s.0 == 1 && s.1 > 0) && steps.iter().any(|s| s.0 == -1 && s.1 > 0), "{steps:?}");
}

/// The engine's per-ray views compared, CPU against both pipelines, on a
/// band of rows across the whole width.
fn cpu_vs_vulkan_rays(views: &[(&str, RenderParams)]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join("../shared/data/engine_256x256x128_uint8.raw"), &Default::default())
        .expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join("../shared/peers/tfs/engine.json"), lo, hi).expect("tf");
    let mut fused = backend_in(GpuMode::Fused);
    let mut slices = backend_in(GpuMode::Slices);
    let mut cpu = CpuBackend::new();
    for (name, p) in views {
        let (w, h) = image_size(&vol, p);
        let band = Region { x: 0, y: h / 2 - 8, width: w, height: 16 };
        let p = RenderParams { region: Some(band), ..p.clone() };
        if name.contains("both orders") {
            let Ok(ocray::render::Setup::Rays(r)) = ocray::render::prepare(&vol, &p) else { panic!("a per-ray view") };
            let steps: std::collections::BTreeSet<isize> = (band.y..band.y + band.height)
                .flat_map(|j| (0..w).map(move |i| (i, j)))
                .map(|(i, j)| r.plan(i, j))
                .filter(|plan| plan.cells > 0)
                .map(|plan| plan.step)
                .collect();
            assert_eq!(steps.len(), 2, "{name}: rays of one plane order only");
        }
        let a = cpu.render(&vol, &tf, &p).unwrap();
        assert!(a.image.pixels.iter().any(|px| px[3] > 0.05), "{name}: an empty band");
        // SPEC 9 between backends; with ERT, plus 1e-4·max|C| (max|C| ≤ 1.2 shaded).
        let tol = if p.ert && p.blend == Blend::Composite { 1e-5 + 1.2e-4 } else { 1e-5 };
        for (mode, gpu) in [("fused", &mut fused), ("slices", &mut slices)] {
            let b = gpu.render(&vol, &tf, &p).unwrap();
            let d = max_diff(&a.image.pixels, &b.image.pixels);
            assert!(d <= tol, "{name} {mode}: {d}");
        }
    }
}

#[test]
fn cpu_and_vulkan_agree_on_perspective_views_of_the_engine() {
    let view = ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0]));
    let base = RenderParams { oversample: 4, correction: Correction::Ctf, view, ..Default::default() };
    // An eye inside the engine with a wide field: rays of both plane orders.
    let inside = RenderParams {
        projection: perspective(140.0, Some([120.0, 110.0, 60.0]), Some([200.0, 130.0, 90.0])),
        view: ViewSpec::Oblique(Camera { size: Some((200, 120)), ..Camera::new([0.0, 0.0, 1.0]) }),
        correction: Correction::Classic,
        oversample: 3,
        ert: false,
        ..base.clone()
    };
    cpu_vs_vulkan_rays(&[
        ("default eye", RenderParams { projection: perspective(30.0, None, None), ert: false, ..base.clone() }),
        ("default eye, ERT", RenderParams { projection: perspective(45.0, None, None), ert: true, ..base.clone() }),
        ("eye inside, both orders", inside),
    ]);
}

#[test]
fn cpu_and_vulkan_agree_on_cut_views_and_projection_modes_of_the_engine() {
    let view = ViewSpec::Oblique(Camera::new([0.45, -1.0, 0.3]));
    let base = RenderParams { oversample: 3, correction: Correction::Classic, ert: false, view, ..Default::default() };
    let cuts = Cuts {
        crop: Some([20.3, 230.6, 10.2, 240.7, 5.4, 120.1]),
        planes: vec![[128.0, 128.0, 64.0, 0.6, 0.3, -0.7]],
        slab: None,
        crop_ras: None,
    };
    cpu_vs_vulkan_rays(&[
        ("clipped", RenderParams { cuts: cuts.clone(), correction: Correction::Ctf, ..base.clone() }),
        ("mip", RenderParams { blend: Blend::Mip, ..base.clone() }),
        (
            "perspective minip, clipped",
            RenderParams {
                blend: Blend::Minip,
                cuts: cuts.clone(),
                // The engine's air is transparent: a low `lo` puts the
                // smallest values where the TF has opacity.
                lo: Some(-1000.0),
                projection: perspective(40.0, None, None),
                ..base.clone()
            },
        ),
        (
            "perspective average",
            RenderParams {
                blend: Blend::Average,
                projection: perspective(35.0, None, None),
                lo: Some(-300.0),
                ..base.clone()
            },
        ),
    ]);
}

/// Per-ray skipping (transparent composite cells, mip / minip cells that
/// cannot change the running value) never changes a bit, on either
/// pipeline.
#[test]
fn per_ray_gpu_skipping_never_changes_a_bit() {
    let vol = ocray::volume::phantom::figure1([40, 36, 32]);
    let tf = ocray::tf::preset("phantom").unwrap();
    for mode in [GpuMode::Fused, GpuMode::Slices] {
        let mut be = backend_in(mode);
        for blend in Blend::ALL {
            let p = RenderParams {
                oversample: 3,
                correction: Correction::Ctf,
                view: oblique([0.5, 1.0, 0.4]),
                projection: perspective(40.0, None, None),
                blend,
                ..Default::default()
            };
            let on = be.render(&vol, &tf, &p).unwrap();
            let off = be.render(&vol, &tf, &RenderParams { skipping: false, ..p.clone() }).unwrap();
            assert!(on.image == off.image, "{mode:?} {blend}: skipping changed the image");
        }
    }
}

/// The slice pipeline's profile of a perspective frame: a timestamp pair
/// around its plans, every slice's upload, gradients and resampling, every
/// cell's interpolation and composite; with rays of both plane orders a
/// second sweep, each ray composited in one of them.
#[test]
fn slice_pipeline_profile_of_a_perspective_frame_has_every_stage() {
    let vol = ocray::volume::phantom::figure1([20, 18, 16]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let mut be = backend_in(GpuMode::Slices);
    let count = |prof: &ocray::profile::Profile, s: &str| {
        prof.totals().iter().find(|t| t.stage == s).map(|t| t.count).unwrap_or(0)
    };
    let p = RenderParams {
        oversample: 3,
        view: oblique([0.3, 0.2, -1.0]),
        projection: perspective(30.0, None, None),
        ..Default::default()
    };
    let prof = be.render(&vol, &tf, &p).unwrap().profile.unwrap();
    // 16 slices, 15 cells, one sweep.
    for (stage, n) in [
        ("clear", 1),
        ("plan", 1),
        ("upload", 16),
        ("gradient", 16),
        ("resample", 16),
        ("interpolate", 15),
        ("composite", 15),
        ("readback", 1),
    ] {
        assert_eq!(count(&prof, stage), n, "{stage}");
    }
    assert!(prof.events.iter().all(|e| e.duration_ns > 0.0), "zero-length stage");
    let sum: f64 = prof.totals().iter().map(|t| t.total_s).sum();
    assert!(sum <= prof.wall_s, "stages {sum} s > wall {} s", prof.wall_s);

    // The eye inside, both orders: each sweep from the eye's planes on.
    let (cam, proj) = reversed_view(REVERSED_EYE);
    let p = RenderParams {
        oversample: 2,
        view: ViewSpec::Oblique(cam.clone()),
        projection: proj.clone(),
        blend: Blend::Mip,
        ..Default::default()
    };
    let r = ray_setup(&cam, &proj, &Cuts::default(), Blend::Mip, vol.dims(), [1.0; 3]);
    let (w, h) = r.image_size();
    let mut sweeps = std::collections::BTreeMap::new();
    for j in 0..h {
        for i in 0..w {
            let plan = r.plan(i, j);
            if plan.cells > 0 {
                sweeps.insert(plan.step, plan.cells);
            }
        }
    }
    assert_eq!(sweeps.len(), 2, "{sweeps:?}");
    let prof = be.render(&vol, &tf, &p).unwrap().profile.unwrap();
    assert_eq!(count(&prof, "composite"), sweeps.values().sum::<usize>());
    assert_eq!(count(&prof, "plan"), 1);
    assert_eq!(count(&prof, "resolve"), 1);
    let want = CpuBackend::new().render(&vol, &tf, &p).unwrap();
    assert!(want.image.pixels.iter().any(|px| px[3] > 0.05), "an empty image");
    let fused = backend_in(GpuMode::Fused).render(&vol, &tf, &p).unwrap();
    let got = be.render(&vol, &tf, &p).unwrap();
    assert!(
        got.image == fused.image,
        "slices and fused differ by {}",
        max_diff(&got.image.pixels, &fused.image.pixels)
    );
    assert!(max_diff(&want.image.pixels, &got.image.pixels) <= 1e-5);
}

/// A per-ray view streamed under ever smaller memory budgets (so ever
/// smaller batches: the ring starts afresh at each sweep's first batch,
/// several batches a sweep) gives the fused image bit for bit, with rays
/// of both plane orders and the eye inside (each sweep from the eye's
/// planes, its ghost slice before them where shading); a budget too small
/// even for one cell a batch is refused with what it needs.
#[test]
fn per_ray_streaming_under_small_budgets_matches_the_fused_image() {
    let vol = ocray::volume::phantom::figure1([96, 90, 16]);
    let tf = ocray::tf::preset("phantom").unwrap();
    let (cam, proj) = reversed_view([44.0, 42.0, 7.3]);
    let mut fused = backend_in(GpuMode::Fused);
    let mut slices = backend_in(GpuMode::Slices);
    for blend in [Blend::Composite, Blend::Mip] {
        let p = RenderParams {
            oversample: 2,
            view: ViewSpec::Oblique(cam.clone()),
            projection: proj.clone(),
            blend,
            ..Default::default()
        };
        let want = fused.render(&vol, &tf, &p).unwrap();
        assert!(want.image.pixels.iter().any(|px| px[3] > 0.05), "{blend}: an empty image");
        let (mut budget, mut rendered) = (1u64 << 20, 0);
        loop {
            slices.set_memory_budget(Some(budget));
            match slices.render(&vol, &tf, &p) {
                Ok(f) => {
                    assert!(
                        f.image == want.image,
                        "{blend} budget {budget}: {}",
                        max_diff(&f.image.pixels, &want.image.pixels)
                    );
                    rendered += 1;
                }
                Err(e) => {
                    assert!(e.to_string().contains("too small"), "{e}");
                    break;
                }
            }
            budget = budget * 9 / 10;
        }
        assert!(rendered >= 5, "{blend}: only {rendered} budgets rendered");
    }
}

/// What a projection partial's count says: `average`'s is its number of
/// kept samples; a `mip` or `minip` count only says whether the ray kept
/// a sample at all (rank 0 combines only the partials that did), and the
/// backends' differ (the CPU reduces a fully kept cell by its two end
/// samples, the shaders by all N).
fn counted(blend: Blend, count: f32) -> f32 {
    if blend == Blend::Average {
        count
    } else {
        (count > 0.0) as u8 as f32
    }
}

/// Sort-last partials of the projection modes (`RenderParams::partial`:
/// `[s*, count]`, `[sum, count]`) from both pipelines are the CPU's: the
/// counts exactly (`mip` / `minip`: whether there is one, [`counted`]), the
/// values within SPEC 9 (sums relative to their size).
#[test]
fn projection_partials_match_the_cpu() {
    use ocray::render::{Blend, Projection};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join("../shared/data/engine_256x256x128_uint8.raw"), &Default::default())
        .expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join("../shared/peers/tfs/engine.json"), lo, hi).expect("tf");
    let mut cpu = CpuBackend::new();
    for blend in [Blend::Mip, Blend::Minip, Blend::Average] {
        for projection in [Projection::Orthographic, Projection::Perspective(Default::default())] {
            let view = ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0]));
            let p = RenderParams {
                oversample: 3,
                view,
                blend,
                projection: projection.clone(),
                partial: true,
                ..Default::default()
            };
            let (w, h) = image_size(&vol, &p);
            let p = RenderParams { region: Some(Region { x: 0, y: h / 2 - 4, width: w, height: 8 }), ..p };
            let a = cpu.render(&vol, &tf, &p).unwrap();
            assert!(a.image.pixels.iter().any(|px| px[1] > 0.0), "{blend}: no samples");
            for mode in [GpuMode::Fused, GpuMode::Slices] {
                let b = backend_in(mode).render(&vol, &tf, &p).unwrap();
                for (x, y) in a.image.pixels.iter().zip(&b.image.pixels) {
                    assert_eq!(counted(blend, x[1]), counted(blend, y[1]), "{blend} {mode:?} {projection:?}: counts");
                    let tol = 1e-5 + 1e-6 * x[0].abs();
                    assert!((x[0] - y[0]).abs() <= tol, "{blend} {mode:?} {projection:?}: {} vs {}", x[0], y[0]);
                }
            }
        }
    }
}

/// Sort-last slabs of per-ray views on both pipelines: the engine cut into
/// three slabs along the view's principal axis (each slab volume its cells'
/// planes and the ghost beside each end, placed in the whole lattice by
/// `RenderParams::slab`, its lattice cells in `RenderParams::cells`): a
/// perspective view from the default eye, one from an eye inside the
/// volume with rays crossing the planes both ways, a clipped orthographic
/// view, and projection partials (`partial`: an orthographic clipped MIP,
/// a perspective average). Each slab gives the CPU's partial within 1e-5
/// (counts exactly, [`counted`]); the composite partials composited per pixel in its
/// own ray's order give the pipeline's whole render within 1e-5 (early
/// termination off), the projection partials combine as rank 0 does to the
/// whole one (counts and sums add up, maxima give its maximum); the whole lattice as one slab
/// is the plain render bit for bit, and a slab without a ghost plane its
/// gradients read is a parameter error.
#[test]
fn per_ray_slabs_on_vulkan_match_the_cpu_and_composite_to_the_whole_render() {
    use ocray::render::{Setup, SlabPlacement};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join("../shared/data/engine_256x256x128_uint8.raw"), &Default::default())
        .expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join("../shared/peers/tfs/engine.json"), lo, hi).expect("tf");
    let dims = vol.dims();
    let mut gpus = [("fused", backend_in(GpuMode::Fused)), ("slices", backend_in(GpuMode::Slices))];
    let mut cpu = CpuBackend::new();
    let base = RenderParams {
        oversample: 3,
        correction: Correction::Ctf,
        ert: false,
        view: ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0])),
        ..Default::default()
    };
    let cuts = Cuts {
        crop: Some([20.3, 230.6, 10.2, 240.7, 5.4, 120.1]),
        planes: vec![[128.0, 128.0, 64.0, 0.6, 0.3, -0.7]],
        slab: None,
        crop_ras: None,
    };
    let views = [
        ("default eye", RenderParams { projection: perspective(30.0, None, None), ..base.clone() }),
        (
            "eye inside, both orders",
            RenderParams {
                projection: perspective(140.0, Some([120.0, 110.0, 60.0]), Some([200.0, 130.0, 90.0])),
                view: ViewSpec::Oblique(Camera { size: Some((200, 120)), ..Camera::new([0.0, 0.0, 1.0]) }),
                correction: Correction::Classic,
                ..base.clone()
            },
        ),
        (
            "clipped",
            RenderParams {
                view: ViewSpec::Oblique(Camera::new([0.45, -1.0, 0.3])),
                cuts: cuts.clone(),
                oversample: 2,
                ..base.clone()
            },
        ),
        (
            "clipped mip partials",
            RenderParams {
                view: ViewSpec::Oblique(Camera::new([-0.45, 1.0, -0.3])),
                cuts: cuts.clone(),
                blend: Blend::Mip,
                partial: true,
                ..base.clone()
            },
        ),
        (
            "perspective average partials",
            RenderParams {
                blend: Blend::Average,
                projection: perspective(35.0, None, None),
                lo: Some(-300.0),
                partial: true,
                ..base.clone()
            },
        ),
    ];
    for (vi, (name, p)) in views.iter().enumerate() {
        let (w, h) = image_size(&vol, p);
        let band = Region { x: 0, y: h / 2 - 4, width: w, height: 8 };
        let p = RenderParams { region: Some(band), ..p.clone() };
        let Ok(Setup::Rays(r)) = ocray::render::prepare(&vol, &p) else { panic!("{name}: a per-ray view") };
        let axis = r.o.axis;
        let steps: Vec<isize> =
            (0..band.width * band.height).map(|i| r.step(band.x + i % band.width, band.y + i / band.width)).collect();
        if name.contains("both orders") {
            assert!(steps.contains(&1) && steps.contains(&-1), "{name}: rays of one plane order only");
        }
        // Three slabs of lattice cells along the principal axis, each with
        // the ghost plane beside each end.
        let len = dims[axis];
        // Inside: the eye (x = 120) in the middle slab, from which rays go
        // both ways into the slabs beside it.
        let ends = if vi == 1 { [0, 116, 135, len - 1] } else { [0, (len - 1) / 3, 2 * (len - 1) / 3 + 1, len - 1] };
        let slabs: Vec<(ocray::volume::Volume, RenderParams)> = ends
            .windows(2)
            .map(|e| {
                let (lo, hi) = (e[0].saturating_sub(1), (e[1] + 1).min(len - 1));
                let placed = Some(SlabPlacement { lattice: dims, plane0: lo });
                (vol.crop(axis, lo, hi).unwrap(), RenderParams { slab: placed, cells: Some((e[0], e[1])), ..p.clone() })
            })
            .collect();
        let wants: Vec<Vec<[f32; 4]>> =
            slabs.iter().map(|(v, q)| cpu.render(v, &tf, q).unwrap().image.pixels).collect();
        let composite = p.blend == Blend::Composite;
        for (mode, gpu) in gpus.iter_mut() {
            let whole = gpu.render(&vol, &tf, &p).unwrap().image.pixels;
            let seen = |px: &[f32; 4]| if composite { px[3] > 0.05 } else { px[1] > 0.0 };
            assert!(whole.iter().any(seen), "{name} {mode}: an empty band");
            if vi == 0 {
                let q = RenderParams { slab: Some(SlabPlacement { lattice: dims, plane0: 0 }), ..p.clone() };
                assert!(gpu.render(&vol, &tf, &q).unwrap().image.pixels == whole, "{name} {mode}: one slab of all");
                // The middle slab without its first ghost plane.
                let (v, q) = &slabs[1];
                let plane0 = q.slab.unwrap().plane0;
                let cut = vol.crop(axis, plane0 + 1, plane0 + v.dims()[axis] - 1).unwrap();
                let q = RenderParams { slab: Some(SlabPlacement { lattice: dims, plane0: plane0 + 1 }), ..q.clone() };
                let e = gpu.render(&cut, &tf, &q).unwrap_err();
                assert!(matches!(e, ocray::render::RenderError::Params(_)), "{name} {mode}: {e}");
            }
            let mut parts = vec![];
            for ((v, q), want) in slabs.iter().zip(&wants) {
                let frame = gpu.render(v, &tf, q).unwrap();
                let cells = q.cells.unwrap();
                if *mode == "slices" && vi == 0 {
                    // One sweep from outside the lattice: only the slab's
                    // cells, their planes and the ghost beside each end.
                    let totals = frame.profile.unwrap().totals();
                    let count = |s: &str| totals.iter().find(|t| t.stage == s).map(|t| t.count).unwrap_or(0);
                    assert_eq!(count("upload"), v.dims()[axis], "{name} cells {cells:?}: planes streamed");
                    assert_eq!(count("composite"), cells.1 - cells.0, "{name} cells {cells:?}: cells composited");
                }
                if vi == 1 {
                    let alpha = |sgn: isize| {
                        frame
                            .image
                            .pixels
                            .iter()
                            .zip(&steps)
                            .filter(|(_, &st)| st == sgn)
                            .map(|(px, _)| px[3])
                            .fold(0.0f32, f32::max)
                    };
                    // Rays back from the eye reach the first slab, both
                    // ways see the eye's slab, forward ones the last.
                    let (fwd, back) = (alpha(1), alpha(-1));
                    let seen = [(0.0, 0.01), (0.1, 0.1), (0.1, 0.0)][parts.len()];
                    assert!(
                        fwd >= seen.0 && back >= seen.1,
                        "{mode} cells {cells:?}: alpha {fwd} ahead, {back} behind"
                    );
                }
                let part = frame.image.pixels;
                if composite {
                    let d = max_diff(&part, want);
                    println!("{name} {mode} cells {cells:?}: vs the CPU {d:e}");
                    assert!(d <= 1e-5, "{name} {mode} cells {cells:?}: the slab differs from the CPU's by {d}");
                } else {
                    for (x, y) in want.iter().zip(&part) {
                        assert_eq!(
                            counted(p.blend, x[1]),
                            counted(p.blend, y[1]),
                            "{name} {mode} cells {cells:?}: counts"
                        );
                        let tol = 1e-5 + 1e-6 * x[0].abs();
                        assert!((x[0] - y[0]).abs() <= tol, "{name} {mode} cells {cells:?}: {} vs {}", x[0], y[0]);
                    }
                }
                parts.push(part);
            }
            if composite {
                // Front to back in each pixel's own ray's order.
                let mut d = 0.0f32;
                for (i, want) in whole.iter().enumerate() {
                    let order: Vec<&Vec<[f32; 4]>> =
                        if steps[i] > 0 { parts.iter().collect() } else { parts.iter().rev().collect() };
                    let (mut c, mut t) = ([0.0f32; 3], 1.0f32);
                    for part in order {
                        for k in 0..3 {
                            c[k] = t.mul_add(part[i][k], c[k]);
                        }
                        t *= 1.0 - part[i][3];
                    }
                    let got = [c[0], c[1], c[2], 1.0 - t];
                    d = (0..4).map(|k| (got[k] - want[k]).abs()).fold(d, f32::max);
                }
                println!("{name} {mode}: slabs composited vs the whole render {d:e}");
                assert!(d <= 1e-5, "{name} {mode}: the slabs composited differ from the whole render by {d}");
            } else {
                for (i, want) in whole.iter().enumerate() {
                    let count: f32 = parts.iter().map(|part| counted(p.blend, part[i][1])).sum();
                    let count = if p.blend == Blend::Average { count } else { count.min(1.0) };
                    assert_eq!(count, counted(p.blend, want[1]), "{name} {mode}: the slabs' counts vs the whole one's");
                    // rank 0's combination: the slabs' maxima (those with a
                    // sample), their sums within float64 rounding.
                    if p.blend == Blend::Average {
                        let sum: f32 = parts.iter().map(|part| part[i][0]).sum();
                        let d = (sum - want[0]).abs();
                        assert!(
                            d <= 1e-5 + 1e-6 * want[0].abs(),
                            "{name} {mode}: the slabs' sums vs the whole one's {d}"
                        );
                    } else if want[1] > 0.0 {
                        let best =
                            parts.iter().filter(|part| part[i][1] > 0.0).map(|part| part[i][0]).fold(0.0, f32::max);
                        assert_eq!(best, want[0], "{name} {mode}: the slabs' maxima vs the whole one's");
                    }
                }
            }
        }
    }
}

/// Renders a band of 8 rows across `p`'s image with and without the
/// gradient volume (`without` has it off): not empty, the same bits, and
/// no gradient pass without it. Returns the frame with it.
fn same_band_with_and_without(
    with: &mut VulkanBackend,
    without: &mut VulkanBackend,
    vol: &ocray::volume::Volume,
    tf: &ocray::tf::TransferFunction,
    p: RenderParams,
    what: &str,
) -> ocray::render::Frame {
    let (w, h) = image_size(vol, &p);
    let p = RenderParams { region: Some(Region { x: 0, y: h / 2 - 4, width: w, height: 8 }), ..p };
    let a = with.render(vol, tf, &p).unwrap();
    let b = without.render(vol, tf, &p).unwrap();
    assert!(a.image.pixels.iter().any(|px| px[3] > 0.01), "{what}: an empty band");
    assert!(a.image == b.image, "{what}: differs by {}", max_diff(&a.image.pixels, &b.image.pixels));
    assert!(!stage_names(&b).contains(&"gradients".to_string()), "{what}: a gradient pass without it");
    a
}

/// The fused path's gradient volume (shaded axis views) gives the
/// cell-by-cell central differences' image bit for bit: every axis view
/// both ways, with the exact tables and per sample, an 8-bit, a 16-bit and
/// a float volume; it is computed on the first shaded frame, kept for the
/// next and computed again for a new normalisation.
#[test]
fn the_gradient_volume_gives_the_per_cell_gradients_bits() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sets = [
        ("../shared/data/engine_256x256x128_uint8.raw", "../shared/peers/tfs/engine.json"),
        ("../shared/data/headsq_64x64x93_uint16.raw", "../shared/peers/tfs/engine.json"),
        ("../shared/data/hydrogen3d_64x64x64_float32.raw", "../shared/conformance/tfs/ramp.json"),
    ];
    for (path, tf) in sets {
        let vol = ocray::volume::load(&root.join(path), &Default::default()).expect("volume");
        let (lo, hi) = vol.default_lo_hi();
        let tf = ocray::tf::load(&root.join(tf), lo, hi).expect("tf");
        for tables in [true, false] {
            let mut with = backend_in(GpuMode::Fused);
            let mut without = backend_in(GpuMode::Fused);
            with.set_tables(tables);
            without.set_tables(tables);
            without.set_gradient_volume(false);
            for (i, view) in View::ALL.into_iter().enumerate() {
                let p = RenderParams { view: ViewSpec::Axis(view), shading: true, ..Default::default() };
                let a = same_band_with_and_without(
                    &mut with,
                    &mut without,
                    &vol,
                    &tf,
                    p,
                    &format!("{path} {view:?} tables {tables}"),
                );
                let computed = stage_names(&a).contains(&"gradients".to_string());
                assert_eq!(computed, i == 0, "{path}: computed once for the volume, {:?}", stage_names(&a));
            }
            // An unshaded frame keeps them; a new normalisation computes them again.
            with.render(&vol, &tf, &RenderParams { shading: false, ..Default::default() }).unwrap();
            let kept = with.render(&vol, &tf, &RenderParams { shading: true, ..Default::default() }).unwrap();
            assert!(!stage_names(&kept).contains(&"gradients".to_string()), "kept: {:?}", stage_names(&kept));
            let p = RenderParams { shading: true, hi: Some(hi * 0.5 + lo * 0.5), ..Default::default() };
            let again = with.render(&vol, &tf, &p).unwrap();
            assert!(stage_names(&again).contains(&"gradients".to_string()), "a new normalisation: new gradients");
        }
    }
}

/// Oblique and per-ray views (perspective, a crop box) of the whole
/// lattice read their crossings' gradients from the gradient volume: the
/// lattice gradients' image bit for bit, and a sort-last slab, whose
/// gradients are the whole lattice's, takes them tap by tap.
#[test]
fn oblique_and_per_ray_views_read_the_gradient_volume_bit_for_bit() {
    use ocray::render::{Cuts, Projection, SlabPlacement};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = ocray::volume::load(&root.join("../shared/data/engine_256x256x128_uint8.raw"), &Default::default())
        .expect("volume");
    let (lo, hi) = vol.default_lo_hi();
    let tf = ocray::tf::load(&root.join("../shared/peers/tfs/engine.json"), lo, hi).expect("tf");
    let crop = Cuts { crop: Some([20.0, 230.0, 0.0, 255.0, 20.0, 110.0]), ..Default::default() };
    let views = [
        (Projection::Orthographic, Cuts::default(), [1.0, 0.6, 2.0]),
        (Projection::Perspective(Default::default()), Cuts::default(), [0.2, -0.4, -1.0]),
        (Projection::Orthographic, crop, [-0.3, 1.0, 0.2]),
    ];
    let mut with = backend_in(GpuMode::Fused);
    let mut without = backend_in(GpuMode::Fused);
    without.set_gradient_volume(false);
    for (projection, cuts, dir) in views {
        let p = RenderParams {
            oversample: 2,
            shading: true,
            view: ViewSpec::Oblique(Camera::new(dir)),
            projection: projection.clone(),
            cuts,
            ..Default::default()
        };
        same_band_with_and_without(&mut with, &mut without, &vol, &tf, p, &format!("{dir:?} {projection:?}"));
    }
    // A slab of planes 40..=80 along z placed in the lattice: no gradient volume.
    let slab = vol.crop(2, 40, 80).unwrap();
    let cam = Camera { size: Some((64, 64)), ..Camera::new([0.2, -0.3, 1.0]) };
    let p = RenderParams {
        shading: true,
        view: ViewSpec::Oblique(cam),
        cells: Some((41, 79)),
        slab: Some(SlabPlacement { lattice: vol.dims(), plane0: 40 }),
        ..Default::default()
    };
    let mut fresh = backend_in(GpuMode::Fused);
    let a = fresh.render(&slab, &tf, &p).unwrap();
    assert!(!stage_names(&a).contains(&"gradients".to_string()), "a slab: {:?}", stage_names(&a));
    assert!(a.image == without.render(&slab, &tf, &p).unwrap().image);
}
