//! Anatomical views (`--view anterior` ...): a marker at the patient's
//! left-anterior-superior corner must appear in the image corner 3D
//! Slicer's 3D-view buttons show it in, whatever the file's index order and
//! handedness, on the CPU and the reference alike, with physical aspect.

use glam::DVec3;
use ocray::cpu::CpuBackend;
use ocray::render::{render_frame, Anatomical, Camera, Region, RenderParams, ViewSpec};
use ocray::tf::{ControlPoint, TransferFunction};
use ocray::volume::{Transform, Volume, Voxels};

/// Slicer's table (RAS+): view direction, up, and the image's right.
fn table(view: Anatomical) -> ([f64; 3], [f64; 3], [f64; 3]) {
    match view {
        Anatomical::Anterior => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]),
        Anatomical::Posterior => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        Anatomical::Left => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]),
        Anatomical::Right => ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        Anatomical::Superior => ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
        Anatomical::Inferior => ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]),
    }
}

/// The marker's direction from the centre: patient left, anterior,
/// superior.
const LAS: [f64; 3] = [-1.0, 1.0, 1.0];

/// A volume of `dims` and `spacing` whose index space maps into RAS+
/// through `columns` (signed axis permutations), zero except a cube at the
/// patient's left-anterior-superior corner.
fn marked(dims: [usize; 3], spacing: [f64; 3], columns: [DVec3; 3]) -> Volume {
    let cols = [0, 1, 2].map(|a| columns[a] * spacing[a]);
    let t = Transform::from_columns(cols, DVec3::new(-40.0, 12.0, 7.0));
    let mut v = vec![0u8; dims[0] * dims[1] * dims[2]];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let idx = [x, y, z];
                // Position relative to the box centre, in RAS+ mm.
                let mut p = DVec3::ZERO;
                for a in 0..3 {
                    p += cols[a] * (idx[a] as f64 - (dims[a] - 1) as f64 / 2.0);
                }
                let half: [f64; 3] = std::array::from_fn(|r| {
                    (0..3).map(|a| (cols[a][r] * (dims[a] - 1) as f64 / 2.0).abs()).sum::<f64>()
                });
                // The outer 30% of the box along each patient axis.
                if (0..3).all(|r| p[r] * LAS[r] > 0.4 * half[r]) {
                    v[x + dims[0] * (y + dims[1] * z)] = 200;
                }
            }
        }
    }
    Volume::new(dims, spacing, Voxels::U8(v)).expect("volume").with_transform(Some(t))
}

fn opaque() -> TransferFunction {
    let pts =
        [[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 1.0, 1.0, 1.0, 0.0], [0.7, 1.0, 1.0, 1.0, 0.9], [1.0, 1.0, 1.0, 1.0, 0.9]];
    TransferFunction::from_points(
        pts.iter().map(|p| ControlPoint { s: p[0], rgba: [p[1], p[2], p[3], p[4]] }).collect(),
    )
    .expect("tf")
}

fn params(view: Anatomical) -> RenderParams {
    RenderParams {
        shading: false,
        view: ViewSpec::Anatomical(view, Camera::new([0.0, 0.0, 1.0])),
        threads: Some(2),
        ..RenderParams::default()
    }
}

/// The alpha-weighted centre of the image, relative to its middle, with y
/// up: where the marker is seen.
fn marker_at(img: &ocray::image::Image) -> (f64, f64) {
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for y in 0..img.height {
        for x in 0..img.width {
            let a = img.pixels[y * img.width + x][3] as f64;
            sx += a * x as f64;
            sy += a * y as f64;
            sw += a;
        }
    }
    assert!(sw > 1.0, "the marker is seen");
    let (w, h) = ((img.width - 1) as f64, (img.height - 1) as f64);
    (sx / sw - w / 2.0, h / 2.0 - sy / sw)
}

/// Index orders: RAS, LPS (DICOM's), left-handed ones (NIfTI qfac −1's
/// kind: i → L, j → A, k → S; a sagittal stack i → A, j → I, k → R), and a
/// right-handed permutation.
fn orders() -> Vec<(&'static str, [DVec3; 3])> {
    vec![
        ("RAS", [DVec3::X, DVec3::Y, DVec3::Z]),
        ("LPS", [-DVec3::X, -DVec3::Y, DVec3::Z]),
        ("left-handed LAS", [-DVec3::X, DVec3::Y, DVec3::Z]),
        ("left-handed sagittal AIR", [DVec3::Y, -DVec3::Z, DVec3::X]),
        ("PSL", [-DVec3::Y, DVec3::Z, -DVec3::X]),
    ]
}

#[test]
fn a_left_anterior_superior_marker_appears_where_slicer_shows_it() {
    let mut cpu = CpuBackend::new();
    for (name, cols) in orders() {
        let vol = marked([18, 14, 12], [1.0, 1.3, 1.6], cols);
        assert_eq!(vol.transform().unwrap().is_left_handed(), name.starts_with("left"), "{name}");
        for view in Anatomical::ALL {
            let frame = render_frame(&mut cpu, &vol, &opaque(), &params(view)).expect("render");
            let (x, y) = marker_at(&frame.image);
            let (_, up, right) = table(view);
            let dot = |a: [f64; 3]| a[0] * LAS[0] + a[1] * LAS[1] + a[2] * LAS[2];
            let (want_x, want_y) = (dot(right).signum(), dot(up).signum());
            assert!(
                x.signum() == want_x && y.signum() == want_y && x.abs() > 1.0 && y.abs() > 1.0,
                "{name}, {}: marker at ({x:.1}, {y:.1}) from the centre (y up); want signs ({want_x}, {want_y})",
                view.name()
            );
        }
    }
}

#[test]
fn anatomical_views_keep_physical_aspect_and_regions_are_crops() {
    let mut cpu = CpuBackend::new();
    // A box of 17 × 26 × 8 mm (spacing 1, 2, 0.5) in a left-handed order.
    let vol = marked([18, 14, 17], [1.0, 2.0, 0.5], [-DVec3::X, DVec3::Y, DVec3::Z]);
    let whole = render_frame(&mut cpu, &vol, &opaque(), &params(Anatomical::Anterior)).unwrap();
    // Anterior: image right is the patient's left (x, 17 mm), up S (z, 8 mm);
    // pixels are 1 mm (the finest spacing along each image axis is 1 and 0.5).
    let (w, h) = (whole.image.width, whole.image.height);
    assert_eq!((w, h), (18, 17), "17 mm by 8 mm at 1 mm and 0.5 mm pixels");
    // A region of the mirrored picture is the same crop of the whole one.
    let r = Region { x: 3, y: 2, width: 9, height: 11 };
    let p = RenderParams { region: Some(r), ..params(Anatomical::Anterior) };
    let part = render_frame(&mut cpu, &vol, &opaque(), &p).unwrap();
    assert_eq!(part.region, r);
    for y in 0..r.height {
        for x in 0..r.width {
            assert_eq!(part.image.pixels[y * r.width + x], whole.image.pixels[(y + r.y) * w + x + r.x], "({x}, {y})");
        }
    }
    // Without a transform an anatomical view is a one-line error.
    let raw = Volume::new([4, 4, 4], [1.0; 3], Voxels::U8(vec![0; 64])).unwrap();
    let e = render_frame(&mut cpu, &raw, &opaque(), &params(Anatomical::Left)).unwrap_err().to_string();
    assert!(e.contains("states no orientation") && !e.contains('\n'), "{e}");
}

#[test]
fn the_reference_agrees_with_the_cpu_on_anatomical_views() {
    let mut cpu = CpuBackend::new();
    let mut reference = ocray::backends::make_backend("reference", &Default::default()).expect("reference");
    let vol = marked([12, 10, 9], [1.0, 1.5, 1.2], [-DVec3::Y, DVec3::Z, -DVec3::X]);
    for view in Anatomical::ALL {
        let a = render_frame(&mut cpu, &vol, &opaque(), &params(view)).unwrap();
        let b = render_frame(reference.as_mut(), &vol, &opaque(), &params(view)).unwrap();
        let d = a
            .image
            .pixels
            .iter()
            .zip(&b.image.pixels)
            .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0f32, f32::max);
        assert!(d <= 1e-5, "{}: {d}", view.name());
    }
}

/// The files of `tests/fixtures/anatomy/` (written by nibabel, pynrrd and
/// pydicom; `scripts/anatomy_fixtures.py`): a block at the patient's
/// left-anterior-superior corner, in RAS, LPS, left-handed and permuted
/// index orders; each loads with its writer's orientation and shows the
/// block where Slicer does in all six views.
#[test]
fn files_written_by_nibabel_pynrrd_and_pydicom_show_the_marker_where_slicer_does() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/anatomy");
    let cases: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cases.json")).expect("cases.json")).expect("JSON");
    let mut cpu = CpuBackend::new();
    let mut formats = std::collections::BTreeSet::new();
    for case in cases["cases"].as_array().expect("cases") {
        let file = case["file"].as_str().unwrap();
        formats.insert(file.split('_').next().unwrap().to_string());
        let vol = ocray::volume::load(&dir.join(file), &Default::default()).unwrap_or_else(|e| panic!("{file}: {e}"));
        let t = vol.transform().unwrap_or_else(|| panic!("{file}: no transform"));
        assert_eq!(t.code(), case["code"].as_str().unwrap(), "{file}");
        assert_eq!(t.is_left_handed(), case["left_handed"].as_bool().unwrap(), "{file}");
        for view in Anatomical::ALL {
            let frame = render_frame(&mut cpu, &vol, &opaque(), &params(view)).expect("render");
            let (x, y) = marker_at(&frame.image);
            let (_, up, right) = table(view);
            let dot = |a: [f64; 3]| a[0] * LAS[0] + a[1] * LAS[1] + a[2] * LAS[2];
            assert!(
                x.signum() == dot(right).signum() && y.signum() == dot(up).signum(),
                "{file}, {}: marker at ({x:.1}, {y:.1}) from the centre (y up)",
                view.name()
            );
        }
    }
    assert_eq!(formats.into_iter().collect::<Vec<_>>(), ["dicom", "nifti", "nrrd"]);
}
