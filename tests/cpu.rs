//! The CPU renderer against the f64 reference, and its exactness properties:
//! skipping and thread count never change a bit, regions are crops, ERT's
//! bound (SPEC 9).

use ocray::correction::Correction;
use ocray::cpu::{CpuBackend, Isa};
use ocray::reference::render_f64;
use ocray::render::{Backend, Camera, Region, RenderParams, View, ViewSpec};
use ocray::tf::{ControlPoint, TransferFunction};
use ocray::volume::{DType, Peek, Scaling, Volume, Voxels};

fn lcg(st: &mut u64) -> f64 {
    *st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*st >> 11) as f64 / (1u64 << 53) as f64
}

/// A smooth blob with noise, values in [0, 1].
fn field(dims: [usize; 3], seed: u64) -> Vec<f64> {
    let mut st = seed;
    let c = dims.map(|d| (d as f64 - 1.0) / 2.0);
    let mut out = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let d = ((x as f64 - c[0]) / dims[0] as f64).powi(2)
                    + ((y as f64 - c[1]) / dims[1] as f64).powi(2)
                    + ((z as f64 - c[2]) / dims[2] as f64).powi(2);
                let v = (1.0 - 3.0 * d).clamp(0.0, 1.0) * 0.85 + 0.15 * lcg(&mut st);
                out.push(v.clamp(0.0, 1.0));
            }
        }
    }
    out
}

fn volume(kind: &str, dims: [usize; 3]) -> Volume {
    let f = field(dims, 7);
    let vox = match kind {
        "u8" => Voxels::U8(f.iter().map(|v| (v * 255.0).round() as u8).collect()),
        "u16" => Voxels::U16(f.iter().map(|v| (v * 3000.0).round() as u16).collect()),
        "i16" => Voxels::I16(f.iter().map(|v| (v * 2000.0 - 1000.0).round() as i16).collect()),
        _ => Voxels::F32(f.iter().map(|v| *v as f32 * 4.0 - 1.0).collect()),
    };
    Volume::new(dims, [1.0, 0.8, 1.3], vox).unwrap()
}

fn tf() -> TransferFunction {
    let p = |s: f64, r: f64, g: f64, b: f64, a: f64| ControlPoint { s, rgba: [r, g, b, a] };
    TransferFunction::from_points(vec![
        p(0.0, 0.0, 0.0, 0.0, 0.0),
        p(0.3, 0.0, 0.0, 0.0, 0.0),
        p(0.45, 0.9, 0.4, 0.2, 0.05),
        p(0.6, 0.2, 0.8, 0.3, 0.3),
        p(0.6, 0.3, 0.3, 0.9, 0.1),
        p(0.8, 1.0, 1.0, 1.0, 0.6),
        p(1.0, 1.0, 0.9, 0.8, 0.9),
    ])
    .unwrap()
}

/// Asserts `got` within `tol` of the f64 reference `want` in every
/// channel, naming the worst pixel.
fn assert_near_reference(what: &str, got: &ocray::image::Image, want: &ocray::image::Image, tol: f32) {
    let e = max_diff(&got.pixels, &want.pixels);
    if e > tol {
        let d = |i: usize| (0..4).map(|c| (got.pixels[i][c] - want.pixels[i][c]).abs()).fold(0.0f32, f32::max);
        let i = (0..want.pixels.len()).max_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap_or(0);
        panic!(
            "{what}: {e} from the f64 reference at {i} (w {}): {:?} vs {:?}",
            want.width, got.pixels[i], want.pixels[i]
        );
    }
}

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).flat_map(|(x, y)| (0..4).map(move |c| (x[c] - y[c]).abs())).fold(0.0, f32::max)
}

#[test]
fn cpu_matches_f64_reference_all_types_modes_views() {
    let tf = tf();
    let mut be = CpuBackend::new();
    for kind in ["u8", "u16", "i16", "f32"] {
        let vol = volume(kind, [13, 11, 9]);
        for view in View::ALL {
            for mode in Correction::ALL {
                for (n, shading) in [(1, false), (3, true), (5, false)] {
                    let p = RenderParams {
                        oversample: n,
                        correction: mode,
                        shading,
                        ert: false,
                        view: view.into(),
                        ..Default::default()
                    };
                    let got = be.render(&vol, &tf, &p).unwrap();
                    let want = render_f64(&vol, &tf, &p).unwrap();
                    let d = max_diff(&got.image.pixels, &want.pixels);
                    let tol = if mode == Correction::Ctf { 2e-5 } else { 1e-5 };
                    assert!(d <= tol, "{kind} {view} {mode} N={n} shading={shading}: {d}");
                }
            }
        }
    }
}

#[test]
fn skipping_and_threads_never_change_a_bit() {
    let tf = tf();
    for kind in ["u8", "u16", "f32"] {
        let vol = volume(kind, [70, 40, 24]);
        // N = 1 and 2 also take the wide tiles (skipping off, shaded or not),
        // N = 1 the entry-value cell table.
        for (mode, n) in
            [(Correction::Classic, 4), (Correction::Ctf, 4), (Correction::Ctf, 2), (Correction::Classic, 1)]
        {
            // Every view: the bricks the march skips are found along each
            // axis, either way.
            for (shading, view) in [false, true].into_iter().flat_map(|s| View::ALL.map(|v| (s, v))) {
                let base =
                    RenderParams { oversample: n, correction: mode, shading, view: view.into(), ..Default::default() };
                let a = CpuBackend::new().render(&vol, &tf, &base).unwrap();
                let b = CpuBackend::new().render(&vol, &tf, &RenderParams { skipping: false, ..base.clone() }).unwrap();
                let c =
                    CpuBackend::new().render(&vol, &tf, &RenderParams { threads: Some(1), ..base.clone() }).unwrap();
                let d =
                    CpuBackend::new().render(&vol, &tf, &RenderParams { threads: Some(3), ..base.clone() }).unwrap();
                assert!(a.stats.cells_skipped > 0, "the test volume should have empty cells");
                assert_eq!(b.stats.cells_skipped, 0);
                assert!(a.image == b.image, "{kind} {mode} {view}: skipping changed the image");
                assert!(
                    a.image == c.image && a.image == d.image,
                    "{kind} {mode} {view}: thread count changed the image"
                );
            }
        }
    }
}

/// The march's AVX-512 build and its baseline give the same bits, on axis
/// and oblique views of every stored type (on a CPU without AVX-512 both
/// run the baseline).
#[test]
fn the_instruction_set_never_changes_a_bit() {
    eprintln!("best instruction set here: {}", Isa::best_available());
    let tf = tf();
    for kind in ["u8", "u16", "f32"] {
        let vol = volume(kind, [70, 40, 24]);
        for (mode, n) in
            [(Correction::Classic, 4), (Correction::Ctf, 3), (Correction::CtfQuadratic, 2), (Correction::None, 1)]
        {
            for shading in [false, true] {
                for view in [
                    ViewSpec::Axis(View::PosZ),
                    ViewSpec::Axis(View::NegX),
                    ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0])),
                    ViewSpec::Oblique(Camera::new([-2.0, 0.3, -0.5])),
                ] {
                    let p = RenderParams { oversample: n, correction: mode, shading, view, ..Default::default() };
                    let a = CpuBackend::with_isa(Isa::Best).render(&vol, &tf, &p).unwrap();
                    let b = CpuBackend::with_isa(Isa::Baseline).render(&vol, &tf, &p).unwrap();
                    assert!(
                        a.image == b.image,
                        "{kind} {mode} N={n} shading {shading} {:?}: the instruction set changed the image",
                        p.view
                    );
                }
            }
        }
    }
}

#[test]
fn region_is_a_crop_of_the_full_image() {
    let tf = tf();
    let vol = volume("u8", [50, 37, 20]);
    let full = CpuBackend::new().render(&vol, &tf, &RenderParams::default()).unwrap();
    let r = Region { x: 7, y: 5, width: 33, height: 19 };
    let part = CpuBackend::new().render(&vol, &tf, &RenderParams { region: Some(r), ..Default::default() }).unwrap();
    for y in 0..r.height {
        for x in 0..r.width {
            assert_eq!(part.image.pixels[y * r.width + x], full.image.pixels[(y + r.y) * 50 + x + r.x]);
        }
    }
    let bad = RenderParams { region: Some(Region { x: 40, y: 0, width: 20, height: 5 }), ..Default::default() };
    assert!(CpuBackend::new().render(&vol, &tf, &bad).is_err());
}

#[test]
fn ert_stays_within_spec_bound() {
    // Dense and opaque: rays terminate early.
    let p = |s: f64, a: f64| ControlPoint { s, rgba: [1.0, 0.8, 0.6, a] };
    let tf = TransferFunction::from_points(vec![p(0.0, 0.2), p(1.0, 0.9)]).unwrap();
    let vol = volume("u8", [24, 20, 40]);
    for mode in Correction::ALL {
        for shading in [false, true] {
            let base = RenderParams { oversample: 3, correction: mode, shading, ..Default::default() };
            let on = CpuBackend::new().render(&vol, &tf, &base).unwrap();
            let off = CpuBackend::new().render(&vol, &tf, &RenderParams { ert: false, ..base.clone() }).unwrap();
            // max |C|: rgb ≤ 1 times (ka + kd) plus ks.
            let cmax = if shading { 1.2 } else { 1.0 };
            let d = max_diff(&on.image.pixels, &off.image.pixels);
            assert!(d <= 1e-4 * cmax + 1e-6, "{mode} shading={shading}: {d}");
            assert!(d > 0.0 || mode == Correction::None, "ERT should have changed something");
            let reference = render_f64(&vol, &tf, &base).unwrap();
            let dr = max_diff(&on.image.pixels, &reference.pixels);
            assert!(dr <= 2e-5 + 1e-4 * cmax, "{mode}: vs f64 with ERT {dr}");
        }
    }
}

#[test]
fn single_slice_is_background() {
    let vol = Volume::new([4, 3, 1], [1.0; 3], Voxels::U8(vec![200; 12])).unwrap();
    let f = CpuBackend::new().render(&vol, &tf(), &RenderParams::default()).unwrap();
    assert!(f.image.pixels.iter().all(|p| *p == [0.0; 4]));
    assert_eq!(f.stats.samples, 0);
}

#[test]
fn n_zero_is_an_error() {
    let vol = volume("u8", [4, 4, 4]);
    let e = CpuBackend::new().render(&vol, &tf(), &RenderParams { oversample: 0, ..Default::default() });
    assert!(e.unwrap_err().to_string().contains("at least 1"));
}

/// A tiny volume at a huge N renders per sample (its 256² pair tables at
/// N = 1000 would cost far more than its 12 rays), and matches the f64
/// reference there in every correction.
#[test]
fn a_tiny_volume_at_a_huge_n_matches_the_reference() {
    let mut st = 5u64;
    let vox: Vec<u8> = (0..60).map(|_| (lcg(&mut st) * 255.0) as u8).collect();
    let vol = ocray::volume::Volume::new([3, 4, 5], [1.0; 3], ocray::volume::Voxels::U8(vox)).unwrap();
    let tf = ocray::tf::preset("grey-ramp").unwrap();
    let mut cpu = CpuBackend::new();
    for correction in Correction::ALL {
        for shading in [false, true] {
            let p = RenderParams { oversample: 1000, correction, shading, ert: false, ..Default::default() };
            let a = cpu.render(&vol, &tf, &p).unwrap().image;
            let b = ocray::reference::render_f64(&vol, &tf, &p).unwrap();
            let d = a
                .pixels
                .iter()
                .zip(&b.pixels)
                .flat_map(|(x, y)| (0..4).map(move |k| (x[k] - y[k]).abs()))
                .fold(0.0, f32::max);
            let tol = if correction == Correction::Ctf { 2e-5 } else { 1e-5 };
            assert!(d <= tol, "{correction} shading {shading}: {d}");
        }
    }
}

/// The peek of an unscaled u8 file.
const U8_PEEK: Peek = Peek { dtype: DType::U8, scaling: None };

#[test]
fn tables_made_ahead_are_taken_and_change_no_bit() {
    let tf = tf();
    let vol = volume("u8", [70, 40, 24]);
    for (mode, n, shading) in [
        (Correction::Classic, 5, false),
        (Correction::Ctf, 5, false),
        (Correction::Ctf, 4, true),
        (Correction::Classic, 1, false),
        (Correction::None, 3, false),
    ] {
        for view in [View::PosZ, View::NegX] {
            let p = RenderParams { oversample: n, correction: mode, shading, view: view.into(), ..Default::default() };
            let mut fresh = CpuBackend::new();
            let want = fresh.render(&vol, &tf, &p).unwrap();
            assert_eq!(fresh.tables_built(), 1);
            let mut ahead = CpuBackend::new();
            ahead.prefetch(&U8_PEEK, &tf, &p);
            let got = ahead.render(&vol, &tf, &p).unwrap();
            assert!(got.image == want.image, "{mode} N={n} shading {shading} {view}: the image changed");
            assert_eq!(ahead.tables_built(), 0, "{mode} N={n} {view}: the render built its own tables");
        }
    }
}

#[test]
fn tables_made_ahead_for_something_else_are_not_taken() {
    let tf = tf();
    let other_tf = TransferFunction::from_points(vec![
        ControlPoint { s: 0.0, rgba: [1.0, 0.0, 0.0, 0.0] },
        ControlPoint { s: 1.0, rgba: [0.0, 1.0, 0.0, 0.5] },
    ])
    .unwrap();
    let u8_vol = volume("u8", [40, 30, 20]);
    let u16_vol = volume("u16", [40, 30, 20]);
    let p = RenderParams { oversample: 5, correction: Correction::Ctf, shading: false, ..Default::default() };
    let scaled = Peek { dtype: DType::U8, scaling: Some(Scaling { slope: 2.0, inter: 1.0 }) };
    // (what was made ahead: peek, TF, parameters; the volume rendered)
    let cases: Vec<(&str, Peek, &TransferFunction, RenderParams, &Volume)> = vec![
        ("another TF", U8_PEEK, &other_tf, p.clone(), &u8_vol),
        ("another N", U8_PEEK, &tf, RenderParams { oversample: 4, ..p.clone() }, &u8_vol),
        ("another correction", U8_PEEK, &tf, RenderParams { correction: Correction::Classic, ..p.clone() }, &u8_vol),
        ("another lo", U8_PEEK, &tf, RenderParams { lo: Some(10.0), ..p.clone() }, &u8_vol),
        ("a u16 volume", U8_PEEK, &tf, p.clone(), &u16_vol),
        ("a scaled peek (no default lo, hi)", scaled, &tf, p.clone(), &u8_vol),
        ("one thread", U8_PEEK, &tf, RenderParams { threads: Some(1), ..p.clone() }, &u8_vol),
        (
            "an oblique view",
            U8_PEEK,
            &tf,
            RenderParams { view: ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0])), ..p.clone() },
            &u8_vol,
        ),
    ];
    for (what, peek, ahead_tf, ahead_p, vol) in cases {
        // The render's own parameters: `p`, or one thread where the case
        // is about threads (what was made ahead differs only in the named way).
        let render_p = RenderParams { threads: ahead_p.threads, ..p.clone() };
        let want = CpuBackend::new().render(vol, &tf, &render_p).unwrap();
        let mut be = CpuBackend::new();
        be.prefetch(&peek, ahead_tf, &ahead_p);
        let got = be.render(vol, &tf, &render_p).unwrap();
        assert!(got.image == want.image, "{what}: the image changed");
        assert_eq!(be.tables_built(), 1, "{what}: the render took tables made for something else");
    }
}

/// The axis projections' column march gives the per-ray march's image
/// (forced by a slab placement that is the whole lattice): bit for bit for
/// `mip` and `minip` of integer volumes, within float32 rounding for
/// floats and for `average`; with and
/// without a crop box, every axis view, every voxel type, an inverted
/// ramp (`hi < lo`) and N = 1 and 3; and the f64 reference within SPEC 9.
#[test]
fn axis_projections_match_the_per_ray_march() {
    use ocray::render::{Blend, Cuts, SlabPlacement};
    let tf = tf();
    let mut be = CpuBackend::new();
    for kind in ["u8", "u16", "i16", "f32"] {
        let vol = volume(kind, [11, 9, 7]);
        let (lo, hi) = vol.default_lo_hi();
        for view in View::ALL {
            for (n, blend) in
                [(1, Blend::Mip), (3, Blend::Mip), (3, Blend::Minip), (2, Blend::Average), (1, Blend::Average)]
            {
                for (crop, flip) in [(None, false), (Some([1.5, 8.2, 0.0, 6.6, 1.2, 5.5]), false), (None, true)] {
                    let p = RenderParams {
                        oversample: n,
                        view: ViewSpec::Axis(view),
                        blend,
                        cuts: Cuts { crop, ..Cuts::default() },
                        lo: flip.then_some(hi),
                        hi: flip.then_some(lo),
                        ..RenderParams::default()
                    };
                    let fast = be.render(&vol, &tf, &p).unwrap();
                    let placed =
                        RenderParams { slab: Some(SlabPlacement { lattice: vol.dims(), plane0: 0 }), ..p.clone() };
                    let rays = be.render(&vol, &tf, &placed).unwrap();
                    let d = max_diff(&fast.image.pixels, &rays.image.pixels);
                    let what = format!("{kind} {view} N={n} {blend} crop {crop:?} flip {flip}");
                    // A float volume's per-ray crossings may miss the lattice
                    // point by 1e-15 (a weight of 1 - 1e-15 rounds to 1, and
                    // v0 + (v1 - v0) to an ulp off v1); integers are exact.
                    if blend == Blend::Average || kind == "f32" {
                        assert!(d <= 1e-6, "{what}: {d}");
                    } else {
                        if fast.image.pixels != rays.image.pixels {
                            let i = (0..fast.image.pixels.len())
                                .find(|&i| fast.image.pixels[i] != rays.image.pixels[i])
                                .unwrap();
                            panic!(
                                "{what}: {d} at {i} ({}x{}): {:?} vs {:?}",
                                fast.image.width, fast.image.height, fast.image.pixels[i], rays.image.pixels[i]
                            );
                        }
                    }
                    assert_near_reference(&what, &fast.image, &render_f64(&vol, &tf, &p).unwrap(), 1e-5);
                }
            }
        }
    }
}

/// An axis view through a crop box (the axis march between the cells the
/// box cuts, the per-ray march on those) gives the per-ray march's image
/// (forced by a whole-lattice slab placement) within float32 rounding, and
/// the f64 reference's within SPEC 9: every axis view, boxes that cut cells
/// at both ends, one thinner than a cell, one outside the lattice.
#[test]
fn axis_crops_match_the_per_ray_march() {
    use ocray::render::{Cuts, SlabPlacement};
    let tf = tf();
    let mut be = CpuBackend::new();
    let boxes = [
        [1.5, 8.2, 0.0, 6.6, 1.2, 5.5],
        [0.0, 10.0, 2.3, 8.0, 2.1, 2.6],
        [-3.0, 4.4, -1.0, 20.0, 0.0, 6.0],
        [20.0, 30.0, 0.0, 8.0, 0.0, 6.0],
    ];
    for kind in ["u8", "i16"] {
        let vol = volume(kind, [11, 9, 7]);
        for view in View::ALL {
            for (n, correction, shading) in [
                (1, Correction::Ctf, true),
                (3, Correction::Classic, false),
                (4, Correction::Ctf, true),
                (2, Correction::CtfQuadratic, false),
            ] {
                for crop in boxes {
                    let p = RenderParams {
                        oversample: n,
                        correction,
                        shading,
                        ert: false,
                        view: ViewSpec::Axis(view),
                        cuts: Cuts { crop: Some(crop), ..Cuts::default() },
                        ..RenderParams::default()
                    };
                    let fast = be.render(&vol, &tf, &p).unwrap();
                    let placed =
                        RenderParams { slab: Some(SlabPlacement { lattice: vol.dims(), plane0: 0 }), ..p.clone() };
                    let rays = be.render(&vol, &tf, &placed).unwrap();
                    let what = format!("{kind} {view} N={n} {correction} crop {crop:?}");
                    let d = max_diff(&fast.image.pixels, &rays.image.pixels);
                    assert!(d <= 2e-6, "{what}: {d} from the per-ray march");
                    assert_near_reference(&what, &fast.image, &render_f64(&vol, &tf, &p).unwrap(), 1e-5);
                }
            }
        }
    }
}

/// Per-ray views (perspective from inside the volume, cuts, every
/// projection mode) are bit-identical for any thread count and region.
#[test]
fn per_ray_views_are_bit_identical_for_any_thread_count() {
    use ocray::render::{Blend, Cuts, Pinhole, Projection};
    let tf = tf();
    let vol = volume("u16", [23, 19, 17]);
    let inside = Pinhole { fov: 100.0, eye: Some([4.0, 3.0, 8.0]), look_at: Some([18.0, 16.0, 9.0]) };
    for blend in Blend::ALL {
        let p = RenderParams {
            oversample: 3,
            projection: Projection::Perspective(inside.clone()),
            cuts: Cuts {
                crop: Some([1.5, 20.0, 0.0, 17.2, 0.5, 15.0]),
                planes: vec![[10.0, 9.0, 8.0, 1.0, -0.3, 0.2]],
                ..Cuts::default()
            },
            blend,
            ..RenderParams::default()
        };
        let mut be = CpuBackend::new();
        let one = be.render(&vol, &tf, &RenderParams { threads: Some(1), ..p.clone() }).unwrap();
        for threads in [2, 3] {
            let f = be.render(&vol, &tf, &RenderParams { threads: Some(threads), ..p.clone() }).unwrap();
            assert!(f.image.pixels == one.image.pixels, "{blend}: {threads} threads");
        }
        let r = Region { x: 3, y: 5, width: 11, height: 7 };
        let part = be.render(&vol, &tf, &RenderParams { region: Some(r), ..p.clone() }).unwrap();
        for row in 0..r.height {
            let w = one.image.width;
            let want = &one.image.pixels[(r.y + row) * w + r.x..(r.y + row) * w + r.x + r.width];
            assert!(&part.image.pixels[row * r.width..(row + 1) * r.width] == want, "{blend}: region row {row}");
        }
        let want = render_f64(&vol, &tf, &RenderParams { ert: false, ..p.clone() }).unwrap();
        let got = be.render(&vol, &tf, &RenderParams { ert: false, ..p.clone() }).unwrap();
        let d = max_diff(&got.image.pixels, &want.pixels);
        assert!(d <= 2e-5, "{blend}: {d} from the f64 reference");
    }
}

/// A perspective view whose rays all cross the planes in order (the eye
/// before the lattice) takes the oblique march with per-ray crossings, `L`
/// and light: within float32 rounding of the per-ray march (forced by a
/// whole-lattice slab placement) and SPEC 9 of the f64 reference, every
/// correction, N = 1, 3 and 5, shading off and on, three voxel types.
#[test]
fn perspective_by_the_oblique_march_matches_the_per_ray_march() {
    use ocray::render::{Pinhole, Projection, SlabPlacement};
    let tf = tf();
    let mut be = CpuBackend::new();
    let eyes = [
        (Some([1.0, 0.6, 2.0]), Pinhole { fov: 40.0, eye: None, look_at: None }),
        (Some([-0.3, 1.0, -0.2]), Pinhole { fov: 25.0, eye: None, look_at: None }),
        (None, Pinhole { fov: 50.0, eye: Some([30.0, -12.0, 4.0]), look_at: Some([9.0, 8.0, 6.0]) }),
    ];
    for kind in ["u8", "u16", "f32"] {
        let vol = volume(kind, [19, 17, 13]);
        for (dir, pin) in &eyes {
            for (n, correction, shading) in [
                (1, Correction::Ctf, true),
                (3, Correction::Classic, false),
                (5, Correction::Ctf, true),
                (3, Correction::CtfQuadratic, true),
                (2, Correction::None, false),
            ] {
                let view = ViewSpec::Oblique(Camera::new(dir.unwrap_or([0.0, 0.0, 1.0])));
                let p = RenderParams {
                    oversample: n,
                    correction,
                    shading,
                    ert: false,
                    view,
                    projection: Projection::Perspective(pin.clone()),
                    ..RenderParams::default()
                };
                let fast = be.render(&vol, &tf, &p).unwrap();
                let placed = RenderParams { slab: Some(SlabPlacement { lattice: vol.dims(), plane0: 0 }), ..p.clone() };
                let rays = be.render(&vol, &tf, &placed).unwrap();
                let what = format!("{kind} {dir:?} {pin:?} N={n} {correction} shading {shading}");
                let d = max_diff(&fast.image.pixels, &rays.image.pixels);
                assert!(d <= 2e-6, "{what}: {d} from the per-ray march");
                let want = render_f64(&vol, &tf, &p).unwrap();
                let e = max_diff(&fast.image.pixels, &want.pixels);
                let tol = if correction == Correction::Ctf { 2e-5 } else { 1e-5 };
                assert!(e <= tol, "{what}: {e} from the f64 reference");
                let mean_alpha: f32 =
                    fast.image.pixels.iter().map(|p| p[3]).sum::<f32>() / fast.image.pixels.len() as f32;
                assert!(mean_alpha > 0.01, "{what}: an empty picture proves nothing");
            }
        }
    }
}

/// Cut views (crop boxes, clip planes) by the oblique march with per-ray
/// kept intervals, orthographic and perspective: within float32 rounding of
/// the per-ray march and SPEC 9 of the f64 reference.
#[test]
fn cut_views_by_the_oblique_march_match_the_per_ray_march() {
    use ocray::render::{Cuts, Pinhole, Projection, SlabPlacement};
    let tf = tf();
    let mut be = CpuBackend::new();
    let cuts = [
        Cuts { crop: Some([2.5, 15.2, 1.7, 14.0, 2.1, 11.3]), ..Cuts::default() },
        Cuts { planes: vec![[9.0, 8.0, 7.0, 1.0, -0.4, 0.3]], ..Cuts::default() },
        Cuts {
            crop: Some([0.0, 12.6, 3.3, 16.0, 0.0, 12.0]),
            planes: vec![[9.0, 8.0, 7.0, -0.2, 0.1, 1.0], [4.0, 4.0, 4.0, 1.0, 1.0, 0.0]],
            ..Cuts::default()
        },
    ];
    for kind in ["u8", "f32"] {
        let vol = volume(kind, [19, 17, 13]);
        for projection in
            [Projection::Orthographic, Projection::Perspective(Pinhole { fov: 35.0, eye: None, look_at: None })]
        {
            for cut in &cuts {
                for (n, correction, shading) in
                    [(1, Correction::Ctf, true), (3, Correction::Classic, false), (4, Correction::Ctf, true)]
                {
                    let p = RenderParams {
                        oversample: n,
                        correction,
                        shading,
                        ert: false,
                        view: ViewSpec::Oblique(Camera::new([1.0, 0.6, 2.0])),
                        projection: projection.clone(),
                        cuts: cut.clone(),
                        ..RenderParams::default()
                    };
                    let fast = be.render(&vol, &tf, &p).unwrap();
                    let placed =
                        RenderParams { slab: Some(SlabPlacement { lattice: vol.dims(), plane0: 0 }), ..p.clone() };
                    let rays = be.render(&vol, &tf, &placed).unwrap();
                    let what = format!("{kind} {projection:?} {cut:?} N={n} {correction}");
                    let d = max_diff(&fast.image.pixels, &rays.image.pixels);
                    assert!(d <= 2e-6, "{what}: {d} from the per-ray march");
                    let want = render_f64(&vol, &tf, &p).unwrap();
                    let e = max_diff(&fast.image.pixels, &want.pixels);
                    assert!(e <= 2e-5, "{what}: {e} from the f64 reference");
                }
            }
        }
    }
}
