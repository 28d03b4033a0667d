//! Fixtures written by independent libraries (`scripts/fixtures.py`:
//! nibabel, pynrrd, SimpleITK, pydicom): every voxel, the dims, stored
//! type, spacing, the index-to-RAS+ transform (to 1e-9) and its axis
//! codes must match what those libraries report (`expected.json`). Then
//! the refusals of bad input.

mod common;
use common::{f64s, stored_values, TempDir};
use ocray::volume::{frame_count, load, LoadError, LoadErrorKind, LoadOptions, Voxels};
use serde_json::Value;
use std::path::{Path, PathBuf};

const FIXTURES: &str = "tests/fixtures";

/// The cases of `expected.json` whose file name starts with `prefix`.
fn cases(prefix: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(Path::new(FIXTURES).join("expected.json"))
        .unwrap_or_else(|e| panic!("expected.json: {e}"));
    let json: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("expected.json: {e}"));
    let all = json["cases"].as_array().cloned().unwrap_or_default();
    let picked: Vec<Value> =
        all.into_iter().filter(|c| c["file"].as_str().is_some_and(|f| f.starts_with(prefix))).collect();
    assert!(!picked.is_empty(), "no fixtures named {prefix}*");
    picked
}

/// Loads one case and compares everything it records.
fn check(case: &Value) {
    let name = case["file"].as_str().unwrap_or_default();
    let path = Path::new(FIXTURES).join(name);
    let frame = case["frame"].as_u64().map(|f| f as usize);
    let opts = LoadOptions { frame, ..LoadOptions::default() };
    let v = load(&path, &opts).unwrap_or_else(|e| panic!("{e}"));
    let dims: Vec<usize> = f64s(&case["dims"]).iter().map(|&d| d as usize).collect();
    assert_eq!(v.dims().to_vec(), dims, "{name}: dims");
    assert_eq!(v.dtype().name(), case["dtype"].as_str().unwrap_or_default(), "{name}: type");
    let sp = f64s(&case["spacing"]);
    for a in 0..3 {
        assert!((v.spacing()[a] - sp[a]).abs() < 1e-9, "{name}: spacing {:?} != {sp:?}", v.spacing());
    }
    let want = f64s(&case["voxels"]);
    let got = stored_values(&v);
    assert_eq!(got.len(), want.len(), "{name}: voxel count");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g, w, "{name}: voxel {i}");
    }
    match case["affine"].as_array() {
        None => assert!(v.transform().is_none(), "{name}: a transform where the file states none"),
        Some(rows) => {
            let t = v.transform().unwrap_or_else(|| panic!("{name}: no transform"));
            let got = t.rows();
            for (r, row) in rows.iter().enumerate() {
                for (c, want) in f64s(row).iter().enumerate() {
                    assert!(
                        (got[r][c] - want).abs() < 1e-9,
                        "{name}: transform [{r}][{c}] {} != {want}\n got {got:?}\nwant {rows:?}",
                        got[r][c]
                    );
                }
            }
            assert_eq!(t.code(), case["code"].as_str().unwrap_or_default(), "{name}: axis codes");
        }
    }
    if let Some(n) = case["frames"].as_u64() {
        assert_eq!(frame_count(&path).unwrap_or_else(|e| panic!("{e}")), n as usize, "{name}: frames");
    }
}

#[test]
fn metaimage_fixtures() {
    cases("mi_").iter().for_each(check);
}

#[test]
fn nifti_fixtures() {
    cases("nifti").iter().for_each(check);
}

#[test]
fn nrrd_fixtures() {
    cases("nrrd").iter().for_each(check);
}

#[test]
fn dicom_fixtures() {
    cases("dicom").iter().for_each(check);
}

#[test]
fn single_frame_files_count_one() {
    assert_eq!(frame_count(&Path::new(FIXTURES).join("nifti1_sform_i16.nii")).ok(), Some(1));
    assert_eq!(frame_count(&Path::new(FIXTURES).join("mi_u16.mhd")).ok(), Some(1));
}

// ----------------------------------------------------------------- refusals

/// A fresh folder in the system temp dir.
fn temp_dir() -> TempDir {
    TempDir::new("formats")
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", p.display()));
    p
}

/// Copies fixtures into a fresh folder (to damage them).
fn copy_fixtures(names: &[&str]) -> TempDir {
    let dir = temp_dir();
    for n in names {
        std::fs::copy(Path::new(FIXTURES).join(n), dir.join(n)).unwrap_or_else(|e| panic!("copy {n}: {e}"));
    }
    dir
}

/// Expects a one-line `Invalid` error naming the file and saying `needles`.
fn refused(path: &Path, opts: &LoadOptions, needles: &[&str]) {
    let err: LoadError = match load(path, opts) {
        Ok(v) => panic!("{} loaded ({:?}) but should fail", path.display(), v.dims()),
        Err(e) => e,
    };
    let text = err.to_string();
    assert!(matches!(err.kind, LoadErrorKind::Invalid(_)), "not an Invalid error: {text}");
    assert!(!text.contains('\n'), "more than one line: {text}");
    let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    assert!(text.contains(&file), "error does not name {file}: {text}");
    for n in needles {
        assert!(text.contains(n), "error lacks '{n}': {text}");
    }
}

const MHD: &str = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n";
const MHD_UNTYPED: &str = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\n";

#[test]
fn metaimage_refusals() {
    let dir = temp_dir();
    let o = LoadOptions::default();
    let p = write(&dir, "short.mha", format!("{MHD}ElementDataFile = LOCAL\n1234567").as_bytes());
    refused(&p, &o, &["truncated", "expected 8 bytes", "found 7"]);
    let p = write(&dir, "long.mha", format!("{MHD}ElementDataFile = LOCAL\n123456789").as_bytes());
    refused(&p, &o, &["trailing data"]);
    let p =
        write(&dir, "type.mha", format!("{MHD_UNTYPED}ElementType = MET_DOUBLE\nElementDataFile = LOCAL\n").as_bytes());
    refused(&p, &o, &["MET_DOUBLE"]);
    let p =
        write(&dir, "what.mha", format!("{MHD_UNTYPED}ElementType = MET_BOGUS\nElementDataFile = LOCAL\n").as_bytes());
    refused(&p, &o, &["unknown MetaImage ElementType 'MET_BOGUS'"]);
    let h =
        "NDims = 4\nDimSize = 2 2 2 3\nElementNumberOfChannels = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    let p = write(&dir, "rgb.mha", h.as_bytes());
    refused(&p, &o, &["ElementNumberOfChannels 3"]);
    let h = "NDims = 4\nDimSize = 2 2 2 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    refused(&write(&dir, "t.mha", h.as_bytes()), &o, &["NDims 4"]);
    // NDims 4 with a last dim of 1 is one volume.
    let h = "NDims = 4\nDimSize = 2 2 2 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    let mut b = h.as_bytes().to_vec();
    b.extend(1..=8u8);
    assert_eq!(load(&write(&dir, "t1.mha", &b), &o).map(|v| v.dims()).ok(), Some([2, 2, 2]));
    let p = write(&dir, "list.mhd", format!("{MHD}ElementDataFile = LIST\na.raw\n").as_bytes());
    refused(&p, &o, &["LIST", "names 1 files", "need 2"]);
    let p = write(&dir, "gone.mhd", format!("{MHD}ElementDataFile = gone.raw\n").as_bytes());
    refused(&p, &o, &["gone.raw", "cannot read the data file"]);
    let p =
        write(&dir, "zlib.mha", format!("{MHD}CompressedData = True\nElementDataFile = LOCAL\nnot zlib").as_bytes());
    refused(&p, &o, &["corrupt compressed data"]);
    let p = write(&dir, "nofile.mha", MHD.as_bytes());
    refused(&p, &o, &["without ElementDataFile"]);
    // Data outside the header's folder needs --allow-external-data.
    let inner = dir.join("inner");
    std::fs::create_dir_all(&inner).unwrap_or_else(|e| panic!("{e}"));
    write(&dir, "out.raw", &[0u8; 8]);
    let p = write(&inner, "ext.mhd", format!("{MHD}ElementDataFile = ../out.raw\n").as_bytes());
    refused(&p, &o, &["outside the header's folder"]);
    let allow = LoadOptions { allow_external_data: true, ..LoadOptions::default() };
    assert!(load(&p, &allow).is_ok());
}

#[test]
fn metaimage_header_size_minus_one_reads_the_end() {
    let dir = temp_dir();
    let mut data = b"some header bytes".to_vec();
    data.extend(10..18u8);
    write(&dir, "d.raw", &data);
    let p = write(&dir, "h.mhd", format!("{MHD}HeaderSize = -1\nElementDataFile = d.raw\n").as_bytes());
    let v = load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.voxels().to_le_bytes(), (10..18u8).collect::<Vec<_>>());
    assert!(v.transform().is_some_and(|t| t.code() == "LPS"));
}

#[test]
fn nifti_refusals() {
    let o = LoadOptions::default();
    // A pair needs both halves.
    let dir = copy_fixtures(&["nifti1_pair_f32.hdr"]);
    refused(&dir.join("nifti1_pair_f32.hdr"), &o, &["no .img beside this .hdr"]);
    // Given the .img directly, the .hdr beside it is used; a short .img is
    // truncated.
    let dir = copy_fixtures(&["nifti1_pair_f32.hdr", "nifti1_pair_f32.img"]);
    let img = dir.join("nifti1_pair_f32.img");
    assert!(load(&img, &o).is_ok());
    let bytes = std::fs::read(&img).unwrap_or_default();
    std::fs::write(&img, &bytes[..bytes.len() - 3]).unwrap_or_else(|e| panic!("{e}"));
    refused(&img, &o, &["image file", "truncated", "expected 240 bytes"]);
    // A NIfTI-2 header cut short.
    let n2 = std::fs::read(Path::new(FIXTURES).join("nifti2_i16.nii")).unwrap_or_default();
    let tmp = temp_dir();
    let p = write(&tmp, "cut2.nii", &n2[..400]);
    refused(&p, &o, &["truncated", "NIfTI-2 header needs 540 bytes"]);
    // A pair's header named as a single file's magic.
    let mut h = std::fs::read(Path::new(FIXTURES).join("nifti1_pair_f32.hdr")).unwrap_or_default();
    h[344..348].copy_from_slice(b"n+1\0");
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    let dir = temp_dir();
    write(&dir, "x.img", &[0u8; 240]);
    refused(&write(&dir, "x.hdr", &h), &o, &["single file"]);
    // Out-of-range frame.
    let p = Path::new(FIXTURES).join("nifti1_4d_u8.nii");
    refused(&p, &LoadOptions { frame: Some(3), ..o.clone() }, &["frame 3 does not exist"]);
}

const NHDR: &str = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";

#[test]
fn nrrd_refusals() {
    let dir = temp_dir();
    let o = LoadOptions::default();
    write(&dir, "s0.raw", &[1, 2, 3, 4]);
    write(&dir, "s1.raw", &[5, 6, 7]);
    let p = write(&dir, "one.nhdr", format!("{NHDR}data file: LIST\ns0.raw\n").as_bytes());
    refused(&p, &o, &["data file list names 1 files", "need 2"]);
    let p = write(&dir, "short.nhdr", format!("{NHDR}data file: LIST\ns0.raw\ns1.raw\n").as_bytes());
    refused(&p, &o, &["s1.raw", "truncated", "expected 4 bytes", "found 3"]);
    let p = write(&dir, "pat.nhdr", format!("{NHDR}data file: s%d.raw 0 1 1\n").as_bytes());
    refused(&p, &o, &["s1.raw", "truncated"]);
    let p = write(&dir, "pat2.nhdr", format!("{NHDR}data file: s%d.raw 0 2 1\n").as_bytes());
    refused(&p, &o, &["names 3 files", "need 2"]);
    let p = write(&dir, "sub.nhdr", format!("{NHDR}data file: LIST 4\ns0.raw\n").as_bytes());
    refused(&p, &o, &["subdim must be 1 to 3"]);
    let ascii = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 1\nencoding: ascii\n\n";
    refused(&write(&dir, "a.nrrd", format!("{ascii}1 2 3").as_bytes()), &o, &["expected 4 ASCII values, found 3"]);
    refused(&write(&dir, "b.nrrd", format!("{ascii}1 2 3 4 5").as_bytes()), &o, &["trailing data"]);
    refused(&write(&dir, "c.nrrd", format!("{ascii}1 2 40000 4").as_bytes()), &o, &["'40000' is not a i16"]);
    let v = load(&write(&dir, "d.nrrd", format!("{ascii}1, -2\n3 4\n").as_bytes()), &o);
    assert_eq!(
        v.map(|v| v.voxels().to_le_bytes()).ok(),
        Some([1i16, -2, 3, 4].iter().flat_map(|x| x.to_le_bytes()).collect())
    );
    let bz = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\nnot bzip2";
    refused(&write(&dir, "bz.nrrd", bz.as_bytes()), &o, &["corrupt bzip2 data"]);
    // A LIST naming a file outside the header's folder.
    let inner = dir.join("inner");
    std::fs::create_dir_all(&inner).unwrap_or_else(|e| panic!("{e}"));
    let p = write(&inner, "ext.nhdr", format!("{NHDR}data file: LIST\n../s0.raw\n../s0.raw\n").as_bytes());
    refused(&p, &o, &["outside the header's folder"]);
    let allow = LoadOptions { allow_external_data: true, ..LoadOptions::default() };
    assert_eq!(load(&p, &allow).map(|v| v.voxels().to_le_bytes()).ok(), Some(vec![1, 2, 3, 4, 1, 2, 3, 4]));
    // Without an anatomical space, no transform.
    let p = write(
        &dir,
        "nospace.nhdr",
        format!("{NHDR}space directions: (1,0,0) (0,1,0) (0,0,1)\ndata file: LIST\ns0.raw\ns0.raw\n").as_bytes(),
    );
    assert!(load(&p, &o).is_ok_and(|v| v.transform().is_none()));
}

/// The real sagittal series: its transform as pydicom's values give it
/// (computed once by hand from ImageOrientationPatient, PixelSpacing and
/// the first and last ImagePositionPatient, LPS to RAS).
#[test]
fn real_dicom_series_is_sagittal() {
    let v =
        load(Path::new("../shared/data/mr_t1_sag_dicom"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let t = v.transform().unwrap_or_else(|| panic!("no transform"));
    let want = [
        [0.0, 0.0, -4.799999910242, 81.599998474121],
        [-1.015625, 0.0, 0.0, 130.0],
        [0.0, -1.015625, 0.0, 130.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for (r, row) in want.iter().enumerate() {
        for (c, w) in row.iter().enumerate() {
            assert!((t.rows()[r][c] - w).abs() < 1e-9, "[{r}][{c}]: {:?}", t.rows());
        }
    }
    assert_eq!(t.code(), "PIL");
}

/// `--spacing` rescales the file's transform, keeping its directions.
#[test]
fn spacing_override_rescales_the_transform() {
    for name in ["mi_u16.mhd", "nifti1_qform_u8.nii.gz", "nrrd_raw_u16_lps.nrrd", "dicom_sag"] {
        let p = Path::new(FIXTURES).join(name);
        let plain = load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let opts = LoadOptions { spacing: Some([1.0, 2.0, 3.0]), ..LoadOptions::default() };
        let v = load(&p, &opts).unwrap_or_else(|e| panic!("{e}"));
        let (t, t0) =
            (v.transform().unwrap_or_else(|| panic!("{name}")), plain.transform().unwrap_or_else(|| panic!("{name}")));
        for (a, s) in t.spacing().iter().zip([1.0, 2.0, 3.0]) {
            assert!((a - s).abs() < 1e-12, "{name}: {:?}", t.spacing());
        }
        assert_eq!(t.code(), t0.code(), "{name}");
        assert_eq!(t.rows()[0][3], t0.rows()[0][3], "{name}: origin");
    }
}

/// Every fixture cut at many lengths, and with bytes flipped, loads or
/// fails with a one-line error: never a panic.
#[test]
fn damaged_fixtures_never_panic() {
    let mut names: Vec<String> = std::fs::read_dir(FIXTURES)
        .unwrap_or_else(|e| panic!("{e}"))
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".json") && !n.ends_with(".raw") && !n.ends_with(".img") && !n.ends_with(".img.gz"))
        .filter(|n| Path::new(FIXTURES).join(n).is_file())
        .collect();
    names.sort();
    // Detached data stays whole (copied beside), the header is damaged.
    let all: Vec<String> = std::fs::read_dir(FIXTURES)
        .unwrap_or_else(|e| panic!("{e}"))
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| Path::new(FIXTURES).join(n).is_file())
        .collect();
    let dir = copy_fixtures(&all.iter().map(String::as_str).collect::<Vec<_>>());
    for name in &names {
        let bytes = std::fs::read(Path::new(FIXTURES).join(name)).unwrap_or_default();
        let target = dir.join(name);
        let mut cuts: Vec<usize> = (0..bytes.len().min(700)).collect();
        cuts.extend((700..bytes.len()).step_by(13));
        let mut variants: Vec<Vec<u8>> = cuts.iter().map(|&c| bytes[..c].to_vec()).collect();
        for at in (0..bytes.len()).step_by(3) {
            let mut b = bytes.clone();
            b[at] ^= 0xA5;
            variants.push(b);
        }
        for b in variants {
            std::fs::write(&target, &b).unwrap_or_else(|e| panic!("{e}"));
            if let Err(e) = load(&target, &LoadOptions::default()) {
                assert!(!e.to_string().contains('\n'), "{name}: {e}");
            }
        }
        std::fs::write(&target, &bytes).unwrap_or_else(|e| panic!("{e}"));
    }
}

/// A 2-D MetaImage is one slice; its 2×2 matrix turns the plane.
#[test]
fn metaimage_2d_is_one_slice() {
    let h = "NDims = 2\nDimSize = 2 3\nElementSpacing = 0.5 2\nTransformMatrix = 0 1 -1 0\nOffset = 1 2\n\
             ElementType = MET_CHAR\nElementDataFile = LOCAL\n";
    let mut b = h.as_bytes().to_vec();
    b.extend([0x80u8, 0xFF, 0, 1, 2, 0x7F]);
    let tmp = temp_dir();
    let p = write(&tmp, "flat.mha", &b);
    let v = load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dims(), [2, 3, 1]);
    assert_eq!(v.spacing(), [0.5, 2.0, 1.0]);
    let Voxels::I16(got) = v.voxels() else { panic!("expected i16") };
    assert_eq!(got, &[-128, -1, 0, 1, 2, 127]);
    // i → LPS (0, 0.5): RAS (0, -0.5); j → LPS (-2, 0): RAS (2, 0).
    let t = v.transform().unwrap_or_else(|| panic!("no transform")).rows();
    assert_eq!(t[0], [0.0, 2.0, 0.0, -1.0]);
    assert_eq!(t[1], [-0.5, 0.0, 0.0, -2.0]);
    assert_eq!(t[2], [0.0, 0.0, 1.0, 0.0]);
}

/// `sources` names every file a load reads, from the headers alone: the
/// header and its data files (one, a list, a pattern), both halves of a
/// NIfTI pair given by either, a series folder's DICOM files, a DICOMDIR
/// and the files of its folder.
#[test]
fn sources_name_every_file_a_load_reads() {
    let f = |name: &str| Path::new(FIXTURES).join(name);
    let sources = |p: PathBuf| ocray::volume::sources(&p).unwrap_or_else(|e| panic!("{e}"));
    let nrrd_slices = || (0..3).map(|i| f(&format!("nrrd_slice{i:03}.raw")));
    assert_eq!(sources(f("nrrd_raw_u16_lps.nrrd")), [f("nrrd_raw_u16_lps.nrrd")]);
    let list: Vec<PathBuf> = std::iter::once(f("nrrd_list.nhdr")).chain(nrrd_slices()).collect();
    assert_eq!(sources(f("nrrd_list.nhdr")), list);
    let pattern: Vec<PathBuf> = std::iter::once(f("nrrd_pattern.nhdr")).chain(nrrd_slices()).collect();
    assert_eq!(sources(f("nrrd_pattern.nhdr")), pattern);
    assert_eq!(sources(f("mi_u16.mhd")), [f("mi_u16.mhd"), f("mi_u16.raw")]);
    let list: Vec<PathBuf> =
        std::iter::once(f("mi_list.mhd")).chain((0..3).map(|i| f(&format!("mi_slice{i}.raw")))).collect();
    assert_eq!(sources(f("mi_list.mhd")), list);
    assert_eq!(sources(f("mi_char.mha")), [f("mi_char.mha")]);
    let pair = [f("nifti1_pair_f32.hdr"), f("nifti1_pair_f32.img")];
    assert_eq!(sources(f("nifti1_pair_f32.hdr")), pair);
    assert_eq!(sources(f("nifti1_pair_f32.img")), pair);
    assert_eq!(sources(f("nifti1_sform_i16.nii")), [f("nifti1_sform_i16.nii")]);
    let rle: Vec<PathBuf> = (1..=3).map(|i| f(&format!("dicom/rle/im00{i}.dcm"))).collect();
    assert_eq!(sources(f("dicom/rle")), rle);
    // Every series of a folder: each has its header read.
    assert_eq!(sources(f("dicom/two_series")).len(), 5);
    let dd = sources(f("dicom/dicomdir/DICOMDIR"));
    assert_eq!(dd.len(), 4, "{dd:?}");
    assert_eq!(dd[0], f("dicom/dicomdir/DICOMDIR"));
    assert!(dd[1..].iter().all(|p| p.starts_with(f("dicom/dicomdir/PT000000"))), "{dd:?}");
    // A data file not there is listed (the load names it); a header that
    // cannot be read is the load's own error.
    let dir = TempDir::new("sources");
    let h = dir.join("h.nhdr");
    std::fs::write(&h, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: gone.raw\n")
        .unwrap();
    assert_eq!(sources(h.clone()), [h.clone(), dir.join("gone.raw")]);
    std::fs::write(&h, "NRRD0004\ntype: double\n").unwrap();
    let (a, b) = (ocray::volume::sources(&h).unwrap_err(), load(&h, &LoadOptions::default()).unwrap_err());
    assert_eq!(a.to_string(), b.to_string());
}
