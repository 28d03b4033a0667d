//! Oblique views (SPEC 7) on the CPU backend and the f64 reference: axis
//! directions reproduce the axis views, a homogeneous slab gives the
//! analytic opacity for its path length, opacity does not change with N on
//! a real volume, and the exactness properties (skipping, thread count,
//! regions) hold off the axes too.

mod common;

use ocray::correction::Correction;
use ocray::cpu::CpuBackend;
use ocray::reference::{render_f64, render_f64_region};
use ocray::render::camera::{oblique, prepare_general, SLICE_EPS};
use ocray::render::{prepare, Backend, Camera, Region, RenderParams, Setup, View};
use ocray::tf::{ControlPoint, TransferFunction};
use ocray::volume::{self, Volume, Voxels};
use std::path::Path;

fn shared(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel)
}

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    a.iter().zip(b).flat_map(|(x, y)| (0..4).map(move |k| (x[k] - y[k]).abs())).fold(0.0, f32::max)
}

/// The conformance phantom (40×36×32 u8) and its TF.
fn phantom() -> (Volume, TransferFunction) {
    let opts = volume::LoadOptions { dims: Some([40, 36, 32]), dtype: Some(volume::DType::U8), ..Default::default() };
    let vol = volume::load(&shared("conformance/volumes/phantom_40x36x32_u8.raw"), &opts).expect("phantom");
    let tf = ocray::tf::load(&shared("conformance/tfs/phantom.json"), 0.0, 255.0).expect("tf");
    (vol, tf)
}

/// The engine CT and its peer TF.
fn engine() -> (Volume, TransferFunction) {
    let vol = volume::load(&shared("data/engine_256x256x128_uint8.raw"), &Default::default()).expect("engine");
    let tf = ocray::tf::load(&shared("peers/tfs/engine.json"), 0.0, 255.0).expect("tf");
    (vol, tf)
}

fn params(n: usize, correction: Correction, shading: bool, cam: Camera) -> RenderParams {
    RenderParams { oversample: n, correction, shading, ert: false, view: cam.into(), ..RenderParams::default() }
}

#[test]
fn axis_directions_give_the_axis_images() {
    let (vol, tf) = phantom();
    let mut cpu = CpuBackend::new();
    for view in View::ALL {
        for (n, corr, shading) in [(3, Correction::Ctf, true), (2, Correction::Classic, false)] {
            let axis = RenderParams {
                oversample: n,
                correction: corr,
                shading,
                ert: false,
                view: view.into(),
                ..Default::default()
            };
            let want = cpu.render(&vol, &tf, &axis).unwrap().image;
            let p = params(n, corr, shading, Camera::of_view(view));
            // The camera takes the axis fast path: the very same bits.
            assert!(matches!(prepare(&vol, &p).unwrap(), Setup::Axis(_)));
            let routed = cpu.render(&vol, &tf, &p).unwrap().image;
            assert_eq!(routed.pixels, want.pixels, "{view}");
            // The oblique march on the same camera.
            let general = prepare_general(&vol, &p).unwrap();
            assert!(matches!(general, Setup::Oblique(_)));
            let march = cpu.render_with(&vol, &tf, &p, &general).unwrap().image;
            assert_eq!((march.width, march.height), (want.width, want.height));
            let d = max_diff(&march.pixels, &want.pixels);
            println!("{view} N={n} {corr}: oblique march vs axis path {d:e}");
            assert!(d <= 1e-6, "{view} N={n} {corr}: {d}");
            // The f64 reference evaluates SPEC 7 per ray for the camera.
            let r7 = render_f64(&vol, &tf, &p).unwrap();
            let r3 = render_f64(&vol, &tf, &axis).unwrap();
            assert!(max_diff(&r7.pixels, &r3.pixels) <= 1e-6, "{view}: reference SPEC 7 vs SPEC 3");
        }
    }
}

/// A homogeneous volume: every sample has the same opacity, so each ray's
/// alpha is `1 - (1 - α)^(path / u)` with the path its contributing cells'
/// length.
#[test]
fn a_homogeneous_slab_gives_the_analytic_opacity_of_its_path() {
    let dims = [20, 24, 16];
    let spacing = [1.0, 1.2, 0.9];
    let vol = Volume::new(dims, spacing, Voxels::U8(vec![200; dims.iter().product()])).unwrap();
    let alpha = 0.3;
    let tf = TransferFunction::from_points(vec![ControlPoint { s: 0.0, rgba: [1.0, 0.8, 0.5, alpha] }]).unwrap();
    let mut cpu = CpuBackend::new();
    let dirs = [[1.0, 0.6, 2.0], [-0.7, 1.9, 0.4], [2.3, -0.5, -0.8], [0.3, 0.2, -1.7]];
    for dir in dirs {
        for unit in [None, Some(1.7)] {
            let mut cam = Camera::new(dir);
            cam.unit_distance = unit;
            let o = oblique(&cam, dims, spacing).unwrap();
            let cell = spacing[o.axis] / o.dir[o.axis].abs();
            let u = unit.unwrap_or(spacing[o.axis]);
            // Contributing cells per ray, from the f64 crossings.
            let (nu, nv) = o.plane_dims();
            let on = |(a, b): (f64, f64)| {
                a >= -SLICE_EPS
                    && a <= (nu - 1) as f64 + SLICE_EPS
                    && b >= -SLICE_EPS
                    && b <= (nv - 1) as f64 + SLICE_EPS
            };
            for corr in [Correction::Classic, Correction::Ctf] {
                for n in [1, 2, 5, 8] {
                    let img = cpu.render(&vol, &tf, &params(n, corr, false, cam.clone())).unwrap().image;
                    let mut worst = 0.0f64;
                    let mut hit = 0;
                    for j in 0..o.height {
                        for i in 0..o.width {
                            let cells = (0..o.slices() - 1)
                                .filter(|&k| {
                                    on(o.crossing_f64(o.plane(k), i, j)) && on(o.crossing_f64(o.plane(k + 1), i, j))
                                })
                                .count();
                            hit += (cells > 0) as usize;
                            let want = 1.0 - (1.0 - alpha).powf(cells as f64 * cell / u);
                            let got = img.pixels[j * o.width + i][3] as f64;
                            worst = worst.max((got - want).abs());
                        }
                    }
                    assert!(hit > o.width * o.height / 4, "{dir:?}: too few rays hit the slab");
                    assert!(worst <= 1e-5, "{dir:?} u={unit:?} {corr} N={n}: alpha off by {worst}");
                }
            }
        }
    }
}

/// Mean image alpha of the engine seen obliquely, N = 1 vs N = 8: CTF keeps
/// it, classic nearly, none over-composites.
#[test]
fn opacity_does_not_change_with_n_on_an_oblique_view() {
    let (vol, tf) = engine();
    let mut cpu = CpuBackend::new();
    let mean = |cpu: &mut CpuBackend, n: usize, corr: Correction| {
        let p = params(n, corr, false, Camera::new([1.0, 0.6, 2.0]));
        let img = cpu.render(&vol, &tf, &p).unwrap().image;
        img.pixels.iter().map(|p| p[3] as f64).sum::<f64>() / img.pixels.len() as f64
    };
    let mut gain = std::collections::HashMap::new();
    for corr in [Correction::None, Correction::Classic, Correction::Ctf] {
        let (a1, a8) = (mean(&mut cpu, 1, corr), mean(&mut cpu, 8, corr));
        println!("engine along 1,0.6,2, {corr}: mean alpha N=1 {a1:.6}, N=8 {a8:.6}, change {:+.6}", a8 - a1);
        gain.insert(corr.name(), a8 - a1);
    }
    let none = gain["none"];
    assert!(none > 0.01, "none must over-composite: {none}");
    assert!(gain["ctf"].abs() < 1e-5, "ctf changed the mean alpha by {}", gain["ctf"]);
    assert!(gain["classic"].abs() < none / 5.0, "classic {} vs none {none}", gain["classic"]);
}

#[test]
fn cpu_matches_the_f64_reference_with_every_camera_option() {
    let (vol, tf) = phantom();
    let mut cpu = CpuBackend::new();
    let cams = [
        Camera {
            dir: [0.45, -0.8, 1.1],
            up: Some([0.0, 1.0, 1.0]),
            size: Some((37, 41)),
            pixel_spacing: Some(0.8),
            unit_distance: Some(1.5),
        },
        Camera { dir: [-1.3, 0.35, -0.55], up: None, size: None, pixel_spacing: None, unit_distance: None },
        Camera {
            dir: [0.3, 1.4, -0.45],
            up: Some([1.0, 0.0, 0.0]),
            size: Some((20, 60)),
            pixel_spacing: None,
            unit_distance: None,
        },
    ];
    for cam in cams {
        for corr in Correction::ALL {
            let p = params(3, corr, true, cam.clone());
            let a = cpu.render(&vol, &tf, &p).unwrap().image;
            let b = render_f64(&vol, &tf, &p).unwrap();
            let d = max_diff(&a.pixels, &b.pixels);
            let tol = if corr == Correction::Ctf { 2e-5 } else { 1e-5 };
            assert!(d <= tol, "{:?} {corr}: {d}", cam.dir);
        }
    }
}

#[test]
fn skipping_and_thread_count_never_change_a_bit_off_the_axes() {
    let (vol, tf) = engine();
    let mut cpu = CpuBackend::new();
    for dir in [[1.0, 0.6, 2.0], [-2.0, 0.3, 0.5], [0.4, -1.5, -0.7]] {
        for (n, corr, shading, ert) in [
            (2, Correction::Ctf, true, true),
            (2, Correction::Classic, false, false),
            (1, Correction::Ctf, true, false),
        ] {
            let mut p = params(n, corr, shading, Camera::new(dir));
            p.ert = ert;
            let base = cpu.render(&vol, &tf, &p).unwrap().image;
            let mut q = p.clone();
            q.skipping = false;
            assert_eq!(cpu.render(&vol, &tf, &q).unwrap().image.pixels, base.pixels, "{dir:?} skipping");
            let mut q = p.clone();
            q.threads = Some(1);
            assert_eq!(cpu.render(&vol, &tf, &q).unwrap().image.pixels, base.pixels, "{dir:?} 1 thread");
            q.threads = Some(3);
            assert_eq!(cpu.render(&vol, &tf, &q).unwrap().image.pixels, base.pixels, "{dir:?} 3 threads");
        }
    }
}

#[test]
fn oblique_regions_are_crops_on_the_cpu_and_the_reference() {
    let (vol, tf) = phantom();
    let mut cpu = CpuBackend::new();
    let mut p = params(2, Correction::Ctf, true, Camera::new([0.7, -0.4, 1.2]));
    let full = cpu.render(&vol, &tf, &p).unwrap();
    let reference = render_f64(&vol, &tf, &p).unwrap();
    for r in [Region { x: 3, y: 5, width: 17, height: 9 }, Region { x: 0, y: 0, width: 1, height: 1 }] {
        p.region = Some(r);
        let part = cpu.render(&vol, &tf, &p).unwrap();
        assert_eq!((part.full_width, part.full_height), (full.image.width, full.image.height));
        let refpart = render_f64_region(&vol, &tf, &p).unwrap();
        for row in 0..r.height {
            let src = (r.y + row) * full.image.width + r.x;
            assert_eq!(&part.image.pixels[row * r.width..(row + 1) * r.width], &full.image.pixels[src..src + r.width]);
            assert_eq!(&refpart.pixels[row * r.width..(row + 1) * r.width], &reference.pixels[src..src + r.width]);
        }
    }
}

#[test]
fn bad_cameras_are_parameter_errors() {
    let (vol, tf) = phantom();
    let mut cpu = CpuBackend::new();
    let bad = [
        Camera::new([0.0, 0.0, 0.0]),
        Camera::new([f64::INFINITY, 0.0, 1.0]),
        Camera { up: Some([0.0, 0.0, -3.0]), ..Camera::new([0.0, 0.0, 1.0]) },
        Camera { pixel_spacing: Some(-1.0), ..Camera::new([1.0, 1.0, 1.0]) },
        Camera { unit_distance: Some(0.0), ..Camera::new([1.0, 1.0, 1.0]) },
        Camera { size: Some((0, 10)), ..Camera::new([1.0, 1.0, 1.0]) },
        Camera { pixel_spacing: Some(1e-9), ..Camera::new([1.0, 1.0, 1.0]) },
    ];
    for cam in bad {
        let e = cpu.render(&vol, &tf, &params(1, Correction::Ctf, false, cam.clone())).unwrap_err();
        assert!(matches!(e, ocray::render::RenderError::Params(_)), "{cam:?}: {e}");
        assert!(!e.to_string().contains('\n'));
    }
}

/// How much moving every slice bound by ±1e-4 index units changes the f64
/// image of `p` (SPEC 9's boundary sensitivity).
fn boundary_change(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> f32 {
    let at = |eps: f64| ocray::reference::render_f64_with_bounds(vol, tf, p, eps).expect("render");
    let base = at(SLICE_EPS);
    [SLICE_EPS + 1e-4, SLICE_EPS - 1e-4].iter().map(|&e| max_diff(&base.pixels, &at(e).pixels)).fold(0.0, f32::max)
}

/// SPEC 9 for the directions CPU and Vulkan are compared along
/// (tests/vulkan.rs): moving every slice bound by ±1e-4 index units leaves
/// the f64 image of the compared band unchanged (within a quarter of the
/// 1e-5 tolerance), so no cell there is a hair from being dropped or kept
/// and float32 renderers must agree on it. The check itself sees hairline
/// cells: an opaque slab seen a hair off its axis has them.
#[test]
fn the_cpu_vs_vulkan_directions_have_no_hairline_cells() {
    let dims = [20, 24, 16];
    let slab = Volume::new(dims, [1.0; 3], Voxels::U8(vec![200; dims.iter().product()])).unwrap();
    let grey = TransferFunction::from_points(vec![ControlPoint { s: 0.0, rgba: [1.0, 0.8, 0.5, 0.3] }]).unwrap();
    let p = params(2, Correction::Ctf, false, Camera::new([5e-6, 5e-6, 1.0]));
    let d = boundary_change(&slab, &grey, &p);
    assert!(d > 1e-3, "a slab a hair off its axis must have hairline cells, changed by {d}");
    let sets = [
        ("data/engine_256x256x128_uint8.raw", "peers/tfs/engine.json", common::ENGINE_OBLIQUE_DIRS),
        ("data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz", "peers/tfs/brain.json", common::MNI_OBLIQUE_DIRS),
    ];
    for (path, tf, dirs) in sets {
        let vol = volume::load(&shared(path), &Default::default()).expect("volume");
        let (lo, hi) = vol.default_lo_hi();
        let tf = ocray::tf::load(&shared(tf), lo, hi).expect("tf");
        for &dir in dirs {
            let view = ocray::render::ViewSpec::Oblique(Camera::new(dir));
            let band = common::oblique_band(&vol, &view);
            let p = RenderParams {
                oversample: 2,
                correction: Correction::Ctf,
                ert: false,
                view,
                region: Some(band),
                ..Default::default()
            };
            let d = boundary_change(&vol, &tf, &p);
            println!("{path} {dir:?}: slice bounds moved by ±1e-4: max change {d:.2e}");
            assert!(d <= 2.5e-6, "{path} {dir:?}: moving the slice bounds by ±1e-4 changed the image by {d}");
        }
    }
}

/// Regression: at N = 1 along −a, a cell's entry plane can be the last
/// plane, `n − 1`; where `n − 1` is a multiple of the brick size the brick
/// index once ran one past the last brick (a panic along z, a neighbour's
/// flag, so a wrongly skipped cell, along x or y).
#[test]
fn skipping_is_exact_when_the_entry_plane_is_the_last_one() {
    // Every axis has n − 1 a multiple of 4; blobs leave bricks empty.
    let dims = [9, 13, 17];
    let mut v = vec![0u8; dims[0] * dims[1] * dims[2]];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let near_top = x + 1 >= dims[0] || y + 1 >= dims[1] || z + 1 >= dims[2];
                v[x + dims[0] * (y + dims[1] * z)] = if near_top && (x + y + z) % 3 != 0 { 220 } else { 0 };
            }
        }
    }
    let vol = Volume::new(dims, [1.0, 0.8, 1.1], Voxels::U8(v)).unwrap();
    let tf = TransferFunction::from_points(vec![
        ControlPoint { s: 0.0, rgba: [0.0; 4] },
        ControlPoint { s: 0.5, rgba: [0.0; 4] },
        ControlPoint { s: 0.8, rgba: [1.0, 0.5, 0.2, 0.6] },
        ControlPoint { s: 1.0, rgba: [1.0, 0.5, 0.2, 0.6] },
    ])
    .unwrap();
    let mut cpu = CpuBackend::new();
    for dir in [[-1.0, 0.2, 0.3], [0.25, -1.0, -0.3], [0.2, 0.3, -1.0], [-1.0, -0.1, -0.2]] {
        for n in [1, 2] {
            let p = params(n, Correction::Ctf, false, Camera::new(dir));
            let base = cpu.render(&vol, &tf, &p).unwrap().image;
            assert!(base.pixels.iter().any(|px| px[3] > 0.0), "{dir:?}: something is seen");
            let q = RenderParams { skipping: false, ..p.clone() };
            assert_eq!(cpu.render(&vol, &tf, &q).unwrap().image.pixels, base.pixels, "{dir:?} N={n}");
        }
    }
}

/// The slabs of sort-last rendering without MPI: each slab volume (its
/// cells' planes and one beside them on each side) placed in the whole
/// lattice by `RenderParams::slab`, its view-order cells marched, and the
/// partials composited front to back, give the whole render within 1e-5
/// (early termination off), for principal axes x, y and z, positive and
/// negative, the f64 reference's parts within SPEC 9's tolerance of the
/// CPU's; the whole lattice as one slab is bit-identical; a slab
/// without its ghost plane is a parameter error.
#[test]
fn oblique_slabs_composite_to_the_whole_render() {
    let (vol, tf) = phantom();
    let dims = vol.dims();
    for (dir, n, correction) in [
        ([1.0, 0.6, 2.0], 2, Correction::Ctf),
        ([-0.3, 1.0, 0.4], 5, Correction::Classic),
        ([-2.0, 0.5, 0.3], 3, Correction::CtfQuadratic),
        ([0.4, -0.2, -1.0], 1, Correction::None),
    ] {
        let p = params(n, correction, true, Camera::new(dir));
        let Setup::Oblique(o) = prepare(&vol, &p).unwrap() else { panic!("{dir:?}: not oblique") };
        let whole = CpuBackend::new().render(&vol, &tf, &p).unwrap().image.pixels;
        let (a, len) = (o.axis, dims[o.axis]);
        // The whole lattice as one slab placed at plane 0.
        let q = RenderParams { slab: Some(ocray::render::SlabPlacement { lattice: dims, plane0: 0 }), ..p.clone() };
        assert_eq!(CpuBackend::new().render(&vol, &tf, &q).unwrap().image.pixels, whole, "{dir:?}");
        let cuts = [0, (len - 1) / 3, 2 * (len - 1) / 3 + 1, len - 1];
        let mut parts = vec![];
        for w in cuts.windows(2) {
            let (c0, c1) = (w[0], w[1]);
            let (lo, hi) = (c0.saturating_sub(1), (c1 + 1).min(len - 1));
            let slab = vol.crop(a, lo, hi).unwrap();
            let cells = if o.positive { (c0, c1) } else { (len - 1 - c1, len - 1 - c0) };
            let placed = Some(ocray::render::SlabPlacement { lattice: dims, plane0: lo });
            let q = RenderParams { slab: placed, cells: Some(cells), ..p.clone() };
            let part = CpuBackend::new().render(&slab, &tf, &q).unwrap().image.pixels;
            // The f64 reference renders the same part.
            let d = max_diff(&part, &render_f64(&slab, &tf, &q).unwrap().pixels);
            assert!(d <= 2e-5, "{dir:?} cells {c0}..{c1}: the reference's part differs by {d}");
            parts.push(part);
            // Without the ghost plane its first cell's gradients read.
            if lo > 0 {
                let short = vol.crop(a, lo + 1, hi).unwrap();
                let q =
                    RenderParams { slab: Some(ocray::render::SlabPlacement { lattice: dims, plane0: lo + 1 }), ..q };
                assert!(CpuBackend::new().render(&short, &tf, &q).is_err(), "{dir:?}");
            }
        }
        if !o.positive {
            parts.reverse();
        }
        let d = max_diff(&common::over(&parts), &whole);
        assert!(d <= 1e-5, "{dir:?}: slabs differ by {d}");
    }
}
