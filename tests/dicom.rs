//! DICOM through dicom-rs, on files pydicom wrote (`scripts/dicom_fixtures.py`):
//! Enhanced and classic multi-frame, RLE and JPEG 2000, files without
//! preamble or meta group, a DICOMDIR folder, two series in one folder,
//! uneven spacing. Every voxel, the dims, type, spacing, scaling and the
//! index-to-RAS+ transform (to 1e-9) must match what pydicom reads back
//! (`tests/fixtures/dicom/expected.json`); then the refusals.

mod common;
use common::{f64s, stored_values, TempDir, TempFile};
use ocray::volume::{load, load_with_warnings, LoadOptions};
use serde_json::Value;
use std::path::Path;

const FIXTURES: &str = "tests/fixtures/dicom";

fn expected() -> Value {
    let text = std::fs::read_to_string(Path::new(FIXTURES).join("expected.json"))
        .unwrap_or_else(|e| panic!("expected.json: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("expected.json: {e}"))
}

/// The cases for `file` (a folder may have several, one per option set).
fn cases(file: &str) -> Vec<Value> {
    let all = expected()["cases"].as_array().cloned().unwrap_or_default();
    let picked: Vec<Value> = all.into_iter().filter(|c| c["file"].as_str() == Some(file)).collect();
    assert!(!picked.is_empty(), "no case for {file}");
    picked
}

fn options(case: &Value) -> LoadOptions {
    LoadOptions {
        series: case["opts"]["series"].as_str().map(str::to_owned),
        allow_uneven: case["opts"]["allow_uneven"].as_bool().unwrap_or(false),
        ..LoadOptions::default()
    }
}

/// Loads every case of `file` and compares everything it records.
fn check(file: &str) {
    for case in cases(file) {
        let path = Path::new(FIXTURES).join(file);
        let (v, warnings) = load_with_warnings(&path, &options(&case)).unwrap_or_else(|e| panic!("{e}"));
        let dims: Vec<usize> = f64s(&case["dims"]).iter().map(|&d| d as usize).collect();
        assert_eq!(v.dims().to_vec(), dims, "{file}: dims");
        assert_eq!(v.dtype().name(), case["dtype"].as_str().unwrap_or_default(), "{file}: type");
        let sp = f64s(&case["spacing"]);
        for a in 0..3 {
            assert!((v.spacing()[a] - sp[a]).abs() < 1e-9, "{file}: spacing {:?} != {sp:?}", v.spacing());
        }
        let want = f64s(&case["voxels"]);
        let got = stored_values(&v);
        assert_eq!(got.len(), want.len(), "{file}: voxel count");
        // Lossy codecs: another decoder's IDCT may round differently.
        let tol = case["tolerance"].as_f64().unwrap_or(0.0);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((g - w).abs() <= tol, "{file}: voxel {i}: {g} vs {w}");
        }
        match case["scaling"].as_array() {
            None => assert!(v.scaling().is_none(), "{file}: scaling {:?} where none is stated", v.scaling()),
            Some(s) => {
                let got = v.scaling().unwrap_or_else(|| panic!("{file}: no scaling"));
                let want = f64s(&Value::Array(s.clone()));
                assert_eq!([got.slope as f64, got.inter as f64], [want[0], want[1]], "{file}: scaling");
            }
        }
        let t = v.transform().unwrap_or_else(|| panic!("{file}: no transform"));
        let got = t.rows();
        let rows = case["affine"].as_array().cloned().unwrap_or_default();
        assert_eq!(rows.len(), 4, "{file}: affine");
        for (r, row) in rows.iter().enumerate() {
            for (c, want) in f64s(row).iter().enumerate() {
                assert!((got[r][c] - want).abs() < 1e-9, "{file}: transform [{r}][{c}]\n got {got:?}\nwant {rows:?}");
            }
        }
        match case["warning"].as_str() {
            None => assert!(warnings.is_empty(), "{file}: unexpected warnings {warnings:?}"),
            Some(w) => assert!(
                warnings.len() == 1 && warnings[0].contains(w) && warnings[0].contains(file),
                "{file}: warnings {warnings:?} lack '{w}'"
            ),
        }
    }
}

/// The error loading `file` with `opts`: one line, naming the file and
/// every needle.
fn refused(file: &str, opts: &LoadOptions, needles: &[&str]) -> String {
    let path = Path::new(FIXTURES).join(file);
    let err = match load(&path, opts) {
        Ok(v) => panic!("{file} loaded ({:?}) but should fail", v.dims()),
        Err(e) => e.to_string(),
    };
    assert!(!err.contains('\n'), "a multi-line error: {err}");
    let name = file.rsplit('/').next().unwrap_or(file);
    assert!(err.contains(name), "error does not name {name}: {err}");
    for n in needles {
        assert!(err.contains(n), "error lacks '{n}': {err}");
    }
    err
}

#[test]
fn enhanced_mr_frames_are_slices_ordered_along_the_normal() {
    check("enhanced_mr.dcm");
}

#[test]
fn classic_multiframe_is_spaced_by_spacing_between_slices_with_a_warning() {
    check("classic_mf.dcm");
}

#[test]
fn rle_series_signed_16_with_rescale() {
    check("rle");
}

#[test]
fn jpeg_2000_lossless() {
    check("j2k.dcm");
}

/// JPEG baseline, 8-bit (Pillow's libjpeg encoded it; pydicom's Pillow
/// decode is the expectation, within 2 grey levels).
#[test]
fn jpeg_baseline_8_bit() {
    check("jpeg.dcm");
}

#[test]
fn files_without_preamble_or_meta_group() {
    check("nopreamble.dcm");
    check("bare.dcm");
}

#[test]
fn dicomdir_folder() {
    check("dicomdir");
    // The DICOMDIR itself, given as the file, loads its folder.
    let folder = load(&Path::new(FIXTURES).join("dicomdir"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let file =
        load(&Path::new(FIXTURES).join("dicomdir/DICOMDIR"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(file.voxels().to_le_bytes(), folder.voxels().to_le_bytes());
    assert_eq!(file.transform(), folder.transform());
}

#[test]
fn two_series_need_series_and_each_loads_with_it() {
    let json = expected();
    let (a, b) = (json["series_a"].as_str().unwrap_or_default(), json["series_b"].as_str().unwrap_or_default());
    refused("two_series", &LoadOptions::default(), &["2 series", "--series", a, b, "axial A", "2 slices", "3 slices"]);
    check("two_series");
    let opts = LoadOptions { series: Some("1.2.3.4".into()), ..LoadOptions::default() };
    refused("two_series", &opts, &["no series 1.2.3.4", a, b]);
}

#[test]
fn uneven_spacing_is_refused_unless_allowed() {
    refused("uneven", &LoadOptions::default(), &["uneven slice spacing", "--allow-uneven", "mean 2.3333"]);
    check("uneven");
}

#[test]
fn palette_colour_is_refused_by_name() {
    refused("palette.dcm", &LoadOptions::default(), &["PALETTE COLOR"]);
}

/// A fixture copied to a fresh temporary folder with one change.
/// An edited copy of a fixture in a directory of its own (tests run in
/// parallel: a shared one let one test's copy overwrite another's), removed
/// when dropped.
fn edited(file: &str, edit: impl Fn(&mut Vec<u8>)) -> TempFile {
    let dir = TempDir::new("dicom");
    let mut bytes = std::fs::read(Path::new(FIXTURES).join(file)).unwrap_or_else(|e| panic!("{e}"));
    edit(&mut bytes);
    let path = dir.join(file.rsplit('/').next().unwrap_or(file));
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{e}"));
    TempFile { dir, path }
}

#[test]
fn corrupt_compressed_and_multiframe_files_error_in_one_line() {
    for file in ["enhanced_mr.dcm", "j2k.dcm", "rle/im001.dcm", "classic_mf.dcm", "nopreamble.dcm"] {
        let len = std::fs::metadata(Path::new(FIXTURES).join(file)).map(|m| m.len() as usize).unwrap_or(0);
        for cut in [len - 40, len / 2, 300, 133, 20] {
            let path = edited(file, |b| b.truncate(cut));
            let err =
                load(&path, &LoadOptions::default()).err().unwrap_or_else(|| panic!("{file} cut at {cut} loaded"));
            let text = err.to_string();
            assert!(!text.contains('\n') && text.contains(&*path.to_string_lossy()), "{file} cut at {cut}: {text}");
        }
    }
}

#[test]
fn bits_above_bits_stored_are_masked() {
    // enhanced_mr.dcm: 12 bits stored in 16, 4 frames of 6x5 pixels, its
    // pixel data the file's last 240 bytes; set every sample's top 4 bits.
    let clean =
        load(&Path::new(FIXTURES).join("enhanced_mr.dcm"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let path = edited("enhanced_mr.dcm", |b| {
        let n = b.len();
        b[n - 240..].iter_mut().skip(1).step_by(2).for_each(|hi| *hi |= 0xF0);
    });
    let dirty = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(dirty.voxels().to_le_bytes(), clean.voxels().to_le_bytes());
    // The edit did reach the pixels: unmasked they would differ.
    let raw = std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(raw[raw.len() - 240..].iter().skip(1).step_by(2).all(|hi| hi & 0xF0 == 0xF0));
}
