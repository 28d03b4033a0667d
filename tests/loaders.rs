//! Loader tests: voxel checksums of the real data sets against
//! `../shared/data/README.md` and `../shared/conformance/cases.json`, the
//! phantom generator, and the error messages for bad input.

mod common;
use common::{TempDir, TempFile};
use flate2::write::GzEncoder;
use flate2::Compression;
use ocray::volume::{load, phantom, DType, Endian, LoadError, LoadOptions, Volume, Voxels};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};

const DATA: &str = "../shared/data";
const CONFORMANCE: &str = "../shared/conformance";

/// SHA-256 (hex) of the stored voxels, little-endian.
fn voxel_sha(v: &Volume) -> String {
    let digest = Sha256::digest(v.voxels().to_le_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

fn load_data(name: &str) -> Volume {
    let path = Path::new(DATA).join(name);
    load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_close(a: [f64; 3], b: [f64; 3], tol: f64) {
    for i in 0..3 {
        assert!((a[i] - b[i]).abs() <= tol, "spacing {a:?} != {b:?}");
    }
}

/// A file path in a fresh directory of its own, removed when dropped.
fn temp_path(name: &str) -> TempFile {
    let dir = TempDir::new("loaders");
    TempFile { path: dir.join(name), dir }
}

fn write_temp(name: &str, bytes: &[u8]) -> TempFile {
    let p = temp_path(name);
    std::fs::write(&p.path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", p.display()));
    p
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = GzEncoder::new(Vec::new(), Compression::default());
    enc.write_all(bytes).unwrap_or_else(|e| panic!("gzip: {e}"));
    enc.finish().unwrap_or_else(|e| panic!("gzip: {e}"))
}

/// Loads `path`, expecting a failure whose message names the file and
/// contains every one of `needles`.
fn expect_err(path: &Path, opts: &LoadOptions, needles: &[&str]) -> LoadError {
    let err = match load(path, opts) {
        Ok(v) => panic!("{} loaded ({:?}) but should fail", path.display(), v.dims()),
        Err(e) => e,
    };
    let text = err.to_string();
    let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    assert!(text.contains(&file), "error does not name the file {file}: {text}");
    for n in needles {
        assert!(text.contains(n), "error lacks '{n}': {text}");
    }
    err
}

// ---------------------------------------------------------------- real data

#[test]
fn engine_raw_from_name() {
    let v = load_data("engine_256x256x128_uint8.raw");
    assert_eq!(v.dims(), [256, 256, 128]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.spacing(), [1.0; 3]);
    assert_eq!(voxel_sha(&v), "15cf29cdde69cd6c8b5ab9eeef4d1bb21f276056da4111cb5069ebfbe5b6ff90");
}

#[test]
fn tooth_nrrd_attached() {
    let v = load_data("tooth.nrrd");
    assert_eq!(v.dims(), [103, 94, 161]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.spacing(), [1.0; 3]);
    assert_eq!(voxel_sha(&v), "1ae7d4681ad9b58c3778af0742f3c585354625a6aed232a181c93c669522172e");
}

#[test]
fn nucleon_nrrd_detached() {
    let v = load_data("nucleon.nrrd");
    assert_eq!(v.dims(), [41, 41, 41]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.spacing(), [1.0; 3]);
    assert_eq!(voxel_sha(&v), "6fe2992a994f6150d7300c3c5a143ba9e8aa4bb9f38c77ce0d9b512ebd286c60");
}

#[test]
fn mni_nifti_gz() {
    let v = load_data("mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz");
    assert_eq!(v.dims(), [197, 233, 189]);
    assert_eq!(v.dtype(), DType::U8);
    assert_close(v.spacing(), [1.0; 3], 1e-6);
    assert!(v.scaling().is_none());
    assert_eq!(voxel_sha(&v), "93f07d06eb443f305f93ecce3d695d2c02c1928dde60047fec3144656f4b55f7");
}

#[test]
fn ct_avm_nifti_scaled() {
    let v = load_data("CT_AVM.nii.gz");
    assert_eq!(v.dims(), [256, 242, 154]);
    assert_eq!(v.dtype(), DType::U8);
    assert_close(v.spacing(), [0.7199, 0.7209, 1.0], 1e-4);
    assert_eq!(voxel_sha(&v), "a629f906cde0ff1916e62fb487e3975f6bbbc4c190fa329e306bf8fc5d11b71e");
    let s = v.scaling().unwrap_or_else(|| panic!("CT_AVM has scl_slope 2.2086"));
    assert!((s.slope - 2.2086).abs() < 1e-4, "slope {}", s.slope);
    assert_eq!(s.inter, 0.0);
    // Stored 0..255, so values 0..255·slope.
    let (lo, hi) = v.value_range();
    assert_eq!(lo, 0.0);
    assert!((hi - 255.0 * s.slope as f64).abs() < 1e-3, "hi {hi}");
    assert_eq!(v.default_lo_hi(), (lo, hi));
}

#[test]
fn t2w_nifti_int16() {
    let v = load_data("T2w.nii.gz");
    assert_eq!(v.dims(), [224, 224, 60]);
    assert_eq!(v.dtype(), DType::I16);
    assert_close(v.spacing(), [1.0, 1.0, 2.0], 1e-4);
    assert!(v.scaling().is_none());
    assert_eq!(v.value_range(), (0.0, 4095.0));
    assert_eq!(voxel_sha(&v), "70351051a53d5416121cb054e0275d063f411caafa3736d06d8618093946c733");
}

/// The remaining files of `data/` with a voxel checksum in its README.
#[test]
fn other_data_files() {
    let table: [(&str, [usize; 3], DType, &str); 14] = [
        (
            "neghip_64x64x64_uint8.raw",
            [64, 64, 64],
            DType::U8,
            "72cfeacbc7e5d6612198a169a3f2d6df09d78f67506ffa83b0f34498d9d85872",
        ),
        (
            "headsq_64x64x93_uint16.raw",
            [64, 64, 93],
            DType::U16,
            "74011a3339b1a56ca85c8c6920a46c0f80bddcc660bd9f78512888e06c496ce3",
        ),
        (
            "cthead_256x256x113_uint16.raw",
            [256, 256, 113],
            DType::U16,
            "7ce8199e34d638e028c9c26b2792932465c713749dd51c9341e473d6431216ba",
        ),
        (
            "brainsmall_128x128x84_uint8.raw",
            [128, 128, 84],
            DType::U8,
            "fc152775a71953ec853c18c76c19c5865309163f78f0930ea7f6ca671e8db207",
        ),
        (
            "headmrvolume_48x62x42_uint8.raw",
            [48, 62, 42],
            DType::U8,
            "714ff5b2db59d3867675d0f2419c24a71ed234985b39dc1ea83ee7d72110de4b",
        ),
        (
            "ironprot_68x68x68_uint8.raw",
            [68, 68, 68],
            DType::U8,
            "e55377a16495bebf926293ad9b79205b6c47ce45f73186dfeb79c980de58899f",
        ),
        (
            "hydrogen3d_64x64x64_float32.raw",
            [64, 64, 64],
            DType::F32,
            "789756a94c4e8b43d04f7f89455f568d2fdb8dcb2d2170b75e078edc1b56d0b2",
        ),
        (
            "chris_t1.nii.gz",
            [188, 256, 190],
            DType::U8,
            "3cbd43bedee296279873520fe6a5edbebacbb8a7aa3ad00bb92454af18b10742",
        ),
        (
            "Iguana.nii.gz",
            [210, 256, 179],
            DType::U8,
            "eeaf934b88e1032fb85c4e6b1d309d933fb215d23ba8fe7e682abe01435826c7",
        ),
        (
            "inia19-t1-brain.nii.gz",
            [168, 206, 128],
            DType::F32,
            "34841b19cac5b768811debeaddaa4f174b41679ec65475db145b6bfcf84b4a6a",
        ),
        (
            "fuel-zfplossy_64x64x64_uint8.raw",
            [64, 64, 64],
            DType::U8,
            "27c41cf079e7bd8d2f5f3fd98a2a5629146a96e0f3f2fec776b54f1933628054",
        ),
        (
            "hydrogen_atom-zfplossy_128x128x128_uint8.raw",
            [128, 128, 128],
            DType::U8,
            "c23704f51c9977e75afceda66ec23ffdf965e36901d14f821fa1051b419f4f11",
        ),
        (
            "silicium-zfplossy_98x34x34_uint8.raw",
            [98, 34, 34],
            DType::U8,
            "cbb1ca167f0e6d5a9a9a2e0205c01df92e7a0cab7c6ef164445c0bf8e72e1ec8",
        ),
        (
            "lobster-zfplossy_301x324x56_uint8.raw",
            [301, 324, 56],
            DType::U8,
            "0ac44e383806f88cdc634b5b2b2073854425d7c06e70dcf0d7a89c8d65286913",
        ),
    ];
    for (name, dims, dtype, sha) in table {
        let v = load_data(name);
        assert_eq!((v.dims(), v.dtype()), (dims, dtype), "{name}");
        assert_eq!(voxel_sha(&v), sha, "{name}");
    }
    assert_close(load_data("Iguana.nii.gz").spacing(), [0.1018; 3], 1e-4);
    assert_close(load_data("inia19-t1-brain.nii.gz").spacing(), [0.5; 3], 1e-6);
}

#[test]
fn spacing_override_applies_to_every_format() {
    let opts = LoadOptions { spacing: Some([0.5, 2.0, 3.0]), ..Default::default() };
    for name in ["tooth.nrrd", "CT_AVM.nii.gz", "neghip_64x64x64_uint8.raw"] {
        let v = load(&Path::new(DATA).join(name), &opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(v.spacing(), [0.5, 2.0, 3.0], "{name}");
    }
}

/// Every conformance volume (u8, u16, i16, f32) loads from its name alone
/// with the listed dims, type and checksum.
#[test]
fn conformance_volumes() {
    let text = std::fs::read_to_string(Path::new(CONFORMANCE).join("cases.json"))
        .unwrap_or_else(|e| panic!("cases.json: {e}"));
    let cases: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("cases.json: {e}"));
    let vols = cases["volumes"].as_object().unwrap_or_else(|| panic!("cases.json has no volumes"));
    let mut seen = Vec::new();
    for (name, meta) in vols {
        let path = Path::new(CONFORMANCE).join(meta["path"].as_str().unwrap_or_default());
        let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let dims: Vec<usize> = meta["dims"]
            .as_array()
            .map(|a| a.iter().filter_map(|d| d.as_u64()).map(|d| d as usize).collect())
            .unwrap_or_default();
        assert_eq!(v.dims().to_vec(), dims, "{name}");
        assert_eq!(v.dtype().name(), meta["dtype"].as_str().unwrap_or_default(), "{name}");
        assert_eq!(v.spacing(), [1.0; 3], "{name}: raw files carry no spacing");
        assert_eq!(voxel_sha(&v), meta["sha256"].as_str().unwrap_or_default(), "{name}");
        seen.push(v.dtype());
    }
    for t in [DType::U8, DType::U16, DType::I16, DType::F32] {
        assert!(seen.contains(&t), "no conformance volume of type {t}");
    }
}

#[test]
fn conformance_i16_has_negative_values() {
    let v = load(&Path::new(CONFORMANCE).join("volumes/signed_24x20x16_i16.raw"), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(v.value_range().0 < 0.0);
}

// ------------------------------------------------------------------ phantom

#[test]
fn phantom_256_matches_data_file() {
    let v = phantom::figure1([256, 256, 256]);
    assert_eq!(v.dims(), [256; 3]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(voxel_sha(&v), "f8b65821d196050b9a2daccfdb61fb11dd4eb1af1e565e32f72807c06f156a06");
}

#[test]
fn phantom_40x36x32_matches_conformance() {
    let v = phantom::figure1([40, 36, 32]);
    assert_eq!(voxel_sha(&v), "ae110710b6f2353d23757ce3bb59ab40fccf0b54bfee8821289dea1c882bd124");
}

#[test]
fn phantom_values() {
    let v = phantom::figure1([64, 64, 64]);
    let Voxels::U8(d) = v.voxels() else { panic!("phantom is u8") };
    assert_eq!(d[v.index(0, 0, 0)], 0, "corner is background");
    assert!(d.contains(&100) && d.contains(&200));
}

// -------------------------------------------------------------- raw options

fn u16_bytes(vals: &[u16], endian: Endian) -> Vec<u8> {
    vals.iter()
        .flat_map(|v| match endian {
            Endian::Little => v.to_le_bytes(),
            Endian::Big => v.to_be_bytes(),
        })
        .collect()
}

#[test]
fn raw_big_endian_u16_round_trip() {
    let vals: Vec<u16> = (0..2 * 3 * 4).map(|i| (i * 2749 + 1) as u16).collect();
    let path = write_temp("be.raw", &u16_bytes(&vals, Endian::Big));
    let opts =
        LoadOptions { dims: Some([2, 3, 4]), dtype: Some(DType::U16), endian: Endian::Big, ..Default::default() };
    let v = load(&path, &opts).unwrap_or_else(|e| panic!("{e}"));
    let Voxels::U16(got) = v.voxels() else { panic!("expected u16") };
    assert_eq!(got, &vals);
    // The same bytes read little-endian are byte-swapped.
    let le = load(&path, &LoadOptions { endian: Endian::Little, ..opts }).unwrap_or_else(|e| panic!("{e}"));
    let Voxels::U16(swapped) = le.voxels() else { panic!("expected u16") };
    assert_eq!(swapped[1], vals[1].swap_bytes());
}

#[test]
fn raw_header_skip() {
    let mut bytes = b"HEADER!".to_vec();
    bytes.extend(0u8..27);
    let path = write_temp("skip_3x3x3_u8.raw", &bytes);
    let v = load(&path, &LoadOptions { header: 7, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let Voxels::U8(got) = v.voxels() else { panic!("expected u8") };
    assert_eq!(got, &(0u8..27).collect::<Vec<_>>());
}

#[test]
fn raw_options_override_name() {
    let path = write_temp("vol_4x4x4_u8.raw", &[7u8; 64]);
    let opts = LoadOptions { dtype: Some(DType::U16), ..Default::default() };
    expect_err(&path, &opts, &["truncated", "expected 128 bytes", "found 64", "4x4x4 u16"]);
    let opts = LoadOptions { dims: Some([2, 4, 8]), ..Default::default() };
    assert_eq!(load(&path, &opts).map(|v| v.dims()).unwrap_or_else(|e| panic!("{e}")), [2, 4, 8]);
    let opts = LoadOptions { dims: Some([4, 4, 2]), dtype: Some(DType::I16), ..Default::default() };
    assert_eq!(load(&path, &opts).map(|v| v.dtype()).unwrap_or_else(|e| panic!("{e}")), DType::I16);
}

#[test]
fn raw_short_type_names() {
    let path = write_temp("f_2x2x2_f32.raw", &[0u8; 32]);
    assert_eq!(load(&path, &LoadOptions::default()).map(|v| v.dtype()).unwrap_or_else(|e| panic!("{e}")), DType::F32);
    let path = write_temp("s_2x2x2_int16.raw", &[0u8; 16]);
    assert_eq!(load(&path, &LoadOptions::default()).map(|v| v.dtype()).unwrap_or_else(|e| panic!("{e}")), DType::I16);
}

// --------------------------------------------------------------- raw errors

#[test]
fn raw_truncated() {
    let path = write_temp("trunc_4x4x4_u8.raw", &[0u8; 60]);
    expect_err(&path, &LoadOptions::default(), &["truncated", "expected 64 bytes after a 0-byte header", "found 60"]);
}

#[test]
fn raw_oversized() {
    let path = write_temp("big_4x4x4_u16.raw", &[0u8; 130]);
    expect_err(&path, &LoadOptions::default(), &["oversized", "expected 128 bytes", "found 130"]);
}

#[test]
fn raw_dims_not_matching() {
    let path = write_temp("nodims.raw", &[0u8; 64]);
    let opts = LoadOptions { dims: Some([5, 5, 5]), dtype: Some(DType::U8), ..Default::default() };
    expect_err(&path, &opts, &["truncated", "expected 125 bytes", "found 64", "5x5x5"]);
    let opts = LoadOptions { dims: Some([2, 2, 2]), dtype: Some(DType::U8), ..Default::default() };
    expect_err(&path, &opts, &["oversized", "expected 8 bytes", "found 64"]);
}

#[test]
fn raw_missing_dims_or_type() {
    let path = write_temp("plain.raw", &[0u8; 8]);
    expect_err(&path, &LoadOptions::default(), &["--dims"]);
    let opts = LoadOptions { dims: Some([2, 2, 2]), ..Default::default() };
    expect_err(&path, &opts, &["--dtype"]);
}

#[test]
fn raw_unknown_dtype() {
    let path = write_temp("vol_2x2x2_float64.raw", &[0u8; 64]);
    expect_err(&path, &LoadOptions::default(), &["unknown dtype 'float64'"]);
}

#[test]
fn raw_header_beyond_end() {
    let path = write_temp("hdr_2x2x2_u8.raw", &[0u8; 8]);
    expect_err(&path, &LoadOptions { header: 100, ..Default::default() }, &["header of 100 bytes", "beyond the end"]);
}

#[test]
fn raw_missing_file() {
    let path = temp_path("absent_2x2x2_u8.raw");
    expect_err(&path, &LoadOptions::default(), &["cannot read"]);
}

#[test]
fn raw_nan_rejected() {
    let mut vals = [0.5f32; 8];
    vals[5] = f32::NAN; // (1, 0, 1) in a 2x2x2 volume
    let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = write_temp("nan_2x2x2_float32.raw", &bytes);
    expect_err(&path, &LoadOptions::default(), &["voxel (1, 0, 1) is NaN"]);
    let mut vals = [0.5f32; 8];
    vals[2] = f32::INFINITY;
    let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = write_temp("inf_2x2x2_f32.raw", &bytes);
    expect_err(&path, &LoadOptions::default(), &["voxel (0, 1, 0) is inf"]);
}

// -------------------------------------------------------------------- NIfTI

/// A minimal NIfTI-1 single-file header (352 bytes, vox_offset 352).
fn nifti_header(dims: [i16; 3], datatype: i16, bitpix: i16, pixdim: [f32; 3], slope: f32, big: bool) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    let put = |h: &mut Vec<u8>, at: usize, b: &[u8]| h[at..at + b.len()].copy_from_slice(b);
    let i32b = |v: i32| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let i16b = |v: i16| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let f32b = |v: f32| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    put(&mut h, 0, &i32b(348));
    let dim = [3, dims[0], dims[1], dims[2], 1, 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        put(&mut h, 40 + 2 * i, &i16b(*d));
    }
    put(&mut h, 70, &i16b(datatype));
    put(&mut h, 72, &i16b(bitpix));
    let pix = [1.0, pixdim[0], pixdim[1], pixdim[2], 0.0, 0.0, 0.0, 0.0];
    for (i, p) in pix.iter().enumerate() {
        put(&mut h, 76 + 4 * i, &f32b(*p));
    }
    put(&mut h, 108, &f32b(352.0));
    put(&mut h, 112, &f32b(slope));
    put(&mut h, 344, b"n+1\0");
    h
}

#[test]
fn nifti_big_endian_u16_plain() {
    let vals: Vec<u16> = (0..24).map(|i| i * 1000 + 3).collect();
    let mut bytes = nifti_header([2, 3, 4], 512, 16, [0.5, -1.0, f32::NAN], 0.0, true);
    bytes.extend(u16_bytes(&vals, Endian::Big));
    let path = write_temp("be.nii", &bytes);
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dims(), [2, 3, 4]);
    assert_eq!(v.spacing(), [0.5, 1.0, 1.0], "non-positive or NaN pixdim becomes 1");
    assert!(v.scaling().is_none(), "slope 0 means no scaling");
    let Voxels::U16(got) = v.voxels() else { panic!("expected u16") };
    assert_eq!(got, &vals);
}

#[test]
fn nifti_f32_gz_with_scaling() {
    let vals: Vec<f32> = (0..8).map(|i| i as f32 * 0.25).collect();
    let mut bytes = nifti_header([2, 2, 2], 16, 32, [1.0, 1.0, 1.0], 2.0, false);
    bytes.extend(vals.iter().flat_map(|v| v.to_le_bytes()));
    let path = write_temp("f.nii.gz", &gzip(&bytes));
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dtype(), DType::F32);
    assert_eq!(v.scaling().map(|s| s.slope), Some(2.0));
    assert_eq!(v.value_range(), (0.0, 3.5));
}

#[test]
fn nifti_scaling_that_overflows_float32_is_an_error() {
    // scl_slope 1e38 on stored values up to 200: the scaled values are
    // infinite, which SPEC 1 forbids (as NaN in a float volume).
    let mut bytes = nifti_header([2, 2, 2], 2, 8, [1.0; 3], 1e38, false);
    bytes.extend([0u8, 10, 20, 50, 100, 150, 180, 200]);
    let path = write_temp("overflow.nii", &bytes);
    expect_err(&path, &LoadOptions::default(), &["overflow.nii", "scaled values must be finite", "200"]);
    // A scaling that stays finite still loads.
    let mut bytes = nifti_header([2, 2, 2], 2, 8, [1.0; 3], 1e36, false);
    bytes.extend([0u8, 10, 20, 50, 100, 150, 180, 200]);
    let path = write_temp("big.nii", &bytes);
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert!(v.value_range().1.is_finite());
}

#[test]
fn nifti_corrupt_gzip() {
    let mut bytes = nifti_header([4, 4, 4], 2, 8, [1.0; 3], 1.0, false);
    bytes.extend((0..64).map(|i| (i * 7) as u8));
    let mut gz = gzip(&bytes);
    // Damage the CRC in the trailer: the inflated data is fine, the check
    // is not.
    let n = gz.len();
    gz[n - 8] ^= 0xff;
    let path = write_temp("crc.nii.gz", &gz);
    expect_err(&path, &LoadOptions::default(), &["corrupt gzip data"]);
    // Garbage in the deflate stream itself.
    let mut gz = gzip(&bytes);
    for b in &mut gz[10..20] {
        *b = 0xff;
    }
    let path = write_temp("garbage.nii.gz", &gz);
    expect_err(&path, &LoadOptions::default(), &["corrupt gzip data"]);
}

#[test]
fn nifti_truncated_gzip_stream() {
    let mut bytes = nifti_header([4, 4, 4], 2, 8, [1.0; 3], 1.0, false);
    bytes.extend([9u8; 64]);
    let gz = gzip(&bytes);
    let path = write_temp("cut.nii.gz", &gz[..gz.len() - 20]);
    let err = expect_err(&path, &LoadOptions::default(), &[]);
    assert!(err.message().contains("corrupt gzip data") || err.message().contains("truncated"), "{err}");
}

#[test]
fn nifti_truncated_data() {
    let mut bytes = nifti_header([4, 4, 4], 4, 16, [1.0; 3], 1.0, false);
    bytes.extend([0u8; 100]);
    let path = write_temp("short.nii", &bytes);
    expect_err(&path, &LoadOptions::default(), &["truncated", "expected 128 bytes", "found 100"]);
    let path = write_temp("short.nii.gz", &gzip(&bytes));
    expect_err(&path, &LoadOptions::default(), &["truncated", "expected 128 bytes", "found 100"]);
}

#[test]
fn nifti_bad_magic() {
    let mut bytes = nifti_header([2, 2, 2], 2, 8, [1.0; 3], 1.0, false);
    bytes[344..348].copy_from_slice(b"xyz\0");
    bytes.extend([0u8; 8]);
    let path = write_temp("magic.nii", &bytes);
    expect_err(&path, &LoadOptions::default(), &["bad NIfTI magic", "xyz"]);
}

#[test]
fn nifti_not_nifti() {
    let path = write_temp("text.nii", &[b'a'; 400]);
    expect_err(&path, &LoadOptions::default(), &["sizeof_hdr"]);
}

#[test]
fn nifti_unsupported_datatype() {
    let mut bytes = nifti_header([2, 2, 2], 64, 64, [1.0; 3], 1.0, false);
    bytes.extend([0u8; 64]);
    let path = write_temp("f64.nii", &bytes);
    expect_err(&path, &LoadOptions::default(), &["unsupported NIfTI datatype 64 (float64)"]);
}

#[test]
fn nifti_4d_frames() {
    let mut bytes = nifti_header([2, 2, 2], 2, 8, [1.0; 3], 1.0, false);
    bytes[40..42].copy_from_slice(&4i16.to_le_bytes());
    bytes[48..50].copy_from_slice(&3i16.to_le_bytes());
    bytes.extend(0..24u8);
    let path = write_temp("4d.nii", &bytes);
    assert_eq!(ocray::volume::frame_count(&path).ok(), Some(3));
    let first = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(first.voxels().to_le_bytes(), (0..8u8).collect::<Vec<_>>());
    let last = load(&path, &LoadOptions { frame: Some(2), ..LoadOptions::default() }).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(last.voxels().to_le_bytes(), (16..24u8).collect::<Vec<_>>());
    let opts = LoadOptions { frame: Some(3), ..LoadOptions::default() };
    expect_err(&path, &opts, &["frame 3 does not exist", "3 frame(s)"]);
    // A fifth dimension other than 1 is refused.
    bytes[40..42].copy_from_slice(&5i16.to_le_bytes());
    bytes[50..52].copy_from_slice(&2i16.to_le_bytes());
    let path = write_temp("5d.nii", &bytes);
    expect_err(&path, &LoadOptions::default(), &["only 3-D volumes and 4-D frames"]);
}

// --------------------------------------------------------------------- NRRD

fn nrrd(header: &str, payload: &[u8]) -> Vec<u8> {
    let mut b = header.as_bytes().to_vec();
    b.extend_from_slice(payload);
    b
}

#[test]
fn nrrd_gzip_big_endian_i16() {
    let vals: Vec<i16> = (0..24).map(|i| (i - 12) * 1111).collect();
    let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    let header = "NRRD0004\n# made by a test\ntype: signed short\ndimension: 3\nsizes: 2 3 4\n\
                  space directions: (0.5,0,0) (0,2,0) (0,0,3)\nendian: big\nencoding: gzip\n\n";
    let path = write_temp("gz.nrrd", &nrrd(header, &gzip(&be)));
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dims(), [2, 3, 4]);
    assert_eq!(v.spacing(), [0.5, 2.0, 3.0]);
    let Voxels::I16(got) = v.voxels() else { panic!("expected i16") };
    assert_eq!(got, &vals);
}

#[test]
fn nrrd_detached_with_skips() {
    let mut data = b"line one\nline two\nXXXX".to_vec();
    data.extend(0u8..8);
    let data_path = write_temp("payload.bin", &data);
    let file = data_path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let header = format!(
        "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1 2 nan\n\
         data file: {file}\nline skip: 2\nbyte skip: 4\nencoding: raw\n"
    );
    let path = data_path.with_file_name("d.nhdr");
    std::fs::write(&path, header).unwrap_or_else(|e| panic!("{e}"));
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.spacing(), [1.0, 2.0, 1.0]);
    let Voxels::U8(got) = v.voxels() else { panic!("expected u8") };
    assert_eq!(got, &(0u8..8).collect::<Vec<_>>());
}

#[test]
fn nrrd_corrupt_gzip() {
    let mut gz = gzip(&[5u8; 64]);
    let n = gz.len();
    gz[n - 8] ^= 0xff;
    let header = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gz\n\n";
    let path = write_temp("crc.nrrd", &nrrd(header, &gz));
    expect_err(&path, &LoadOptions::default(), &["corrupt gzip data"]);
}

#[test]
fn nrrd_truncated_and_trailing() {
    let header = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n";
    let path = write_temp("short.nrrd", &nrrd(header, &[0u8; 50]));
    expect_err(&path, &LoadOptions::default(), &["truncated", "expected 64 bytes", "found 50"]);
    let path = write_temp("long.nrrd", &nrrd(header, &[0u8; 70]));
    expect_err(&path, &LoadOptions::default(), &["trailing data", "6 bytes"]);
    let path = write_temp("longgz.nrrd", &nrrd(&header.replace("raw", "gzip"), &gzip(&[0u8; 70])));
    expect_err(&path, &LoadOptions::default(), &["trailing data", "6 bytes"]);
}

#[test]
fn nrrd_header_errors() {
    let cases: [(&str, &str); 7] = [
        ("NRRD0004\ntype: double\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n", "unsupported NRRD type 'double'"),
        ("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: hex\n\n", "unsupported NRRD encoding 'hex'"),
        ("NRRD0004\ntype: uchar\ndimension: 2\nsizes: 1 1\nencoding: raw\n\n", "unsupported NRRD dimension 2"),
        ("NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n\n", "missing required NRRD field 'sizes'"),
        ("NRRD0004\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n", "missing required NRRD field 'type'"),
        ("NRRD0004\ntype: short\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n", "missing NRRD field 'endian'"),
        ("P5\n2 2\n255\n", "not a NRRD file"),
    ];
    for (i, (header, needle)) in cases.iter().enumerate() {
        let path = write_temp(&format!("bad{i}.nrrd"), &nrrd(header, &[0u8; 2]));
        expect_err(&path, &LoadOptions::default(), &[needle]);
    }
}

#[test]
fn nrrd_missing_data_file() {
    let header = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\ndatafile: nowhere.raw\n";
    let path = write_temp("lost.nhdr", header.as_bytes());
    expect_err(&path, &LoadOptions::default(), &["cannot read the data file"]);
}

// -------------------------------------------------------------------- DICOM

const DICOM_SERIES: &str = "mr_t1_sag_dicom";

/// The series' files, sorted by name (0001_... to 0035_..., InstanceNumber order).
fn dicom_files() -> Vec<PathBuf> {
    let dir = Path::new(DATA).join(DICOM_SERIES);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap_or_else(|e| panic!("{e}")).path())
        .collect();
    files.sort();
    files
}

#[test]
fn dicom_series_matches_readme() {
    let v = load_data(DICOM_SERIES);
    assert_eq!(v.dims(), [256, 256, 35]);
    assert_eq!(v.dtype(), DType::U16);
    assert_close(v.spacing(), [1.015625, 1.015625, 4.8], 1e-6);
    assert!(v.scaling().is_none());
    assert_eq!(v.stored_range(), (0.0, 1948.0));
    assert_eq!(voxel_sha(&v), "1b26bcfe523f38f9ab404b416214af8a8e2b5e212ebbf5e1a55bad79b73d4ede");
}

#[test]
fn dicom_series_spacing_override() {
    let opts = LoadOptions { spacing: Some([1.0, 2.0, 3.0]), ..LoadOptions::default() };
    let v = load(&Path::new(DATA).join(DICOM_SERIES), &opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.spacing(), [1.0, 2.0, 3.0]);
}

#[test]
fn dicom_single_file_is_one_slice() {
    let files = dicom_files();
    let v = load(&files[0], &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dims(), [256, 256, 1]);
    assert_eq!(v.dtype(), DType::U16);
    // One slice: z falls back to SpacingBetweenSlices.
    assert_close(v.spacing(), [1.015625, 1.015625, 4.8], 1e-6);
    let series = load_data(DICOM_SERIES);
    let n = 256 * 256 * 2;
    assert_eq!(v.voxels().to_le_bytes(), series.voxels().to_le_bytes()[..n]);
}

#[test]
fn dicom_truncated_file_errors() {
    let bytes = std::fs::read(&dicom_files()[0]).unwrap_or_else(|e| panic!("{e}"));
    for cut in [bytes.len() / 2, 2000, 140, 130] {
        let path = write_temp("truncated.dcm", &bytes[..cut]);
        expect_err(&path, &LoadOptions::default(), &[]);
    }
    // Cut inside the pixel data (the last 1000 bytes are pixels).
    let path = write_temp("truncated.dcm", &bytes[..bytes.len() - 1000]);
    expect_err(&path, &LoadOptions::default(), &["truncated", "(7FE0,0010)"]);
}

/// The byte offset just after the first occurrence of `needle`.
fn find(bytes: &[u8], needle: &[u8]) -> usize {
    bytes.windows(needle.len()).position(|w| w == needle).unwrap_or_else(|| panic!("{needle:?} not found"))
        + needle.len()
}

#[test]
fn dicom_bogus_element_length_errors() {
    let bytes = std::fs::read(&dicom_files()[0]).unwrap_or_else(|e| panic!("{e}"));
    // PixelData (7FE0,0010) OW: 2 reserved bytes, then the 4-byte length.
    let mut bad = bytes.clone();
    let at = find(&bad, &[0xE0, 0x7F, 0x10, 0x00, b'O', b'W']) + 2;
    bad[at..at + 4].copy_from_slice(&0x7FFF_FFF0u32.to_le_bytes());
    let path = write_temp("bogus_pixels.dcm", &bad);
    expect_err(&path, &LoadOptions::default(), &["(7FE0,0010)", "2147483632"]);
    // Rows (0028,0010) US with a 2-byte length of 0xFFF0: the parser lands
    // mid-file and must report corruption, not panic.
    let mut bad = bytes.clone();
    let at = find(&bad, &[0x28, 0x00, 0x10, 0x00, b'U', b'S']);
    bad[at..at + 2].copy_from_slice(&0xFFF0u16.to_le_bytes());
    let path = write_temp("bogus_rows.dcm", &bad);
    expect_err(&path, &LoadOptions::default(), &[]);
    // Every 4-byte window of the header overwritten with 0xFF: never a panic.
    let pixel_start = find(&bytes, &[0xE0, 0x7F, 0x10, 0x00, b'O', b'W']);
    for at in (132..pixel_start).step_by(7) {
        let mut bad = bytes[..pixel_start + 64].to_vec();
        bad[at..at + 4].copy_from_slice(&[0xFF; 4]);
        let path = write_temp("fuzz.dcm", &bad);
        let _ = load(&path, &LoadOptions::default());
    }
}

#[test]
fn dicom_folder_without_dicom_files_errors() {
    let guard = temp_path("x");
    let dir = guard.parent().map(Path::to_path_buf).unwrap_or_else(|| panic!("no parent"));
    std::fs::write(dir.join("notes.txt"), b"not DICOM").unwrap_or_else(|e| panic!("{e}"));
    let err = load(&dir, &LoadOptions::default()).unwrap_err().to_string();
    let name = dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    assert!(err.contains(&name) && err.contains("no DICOM files"), "{err}");
}

/// One data element, explicit or implicit VR little endian.
fn element(explicit: bool, group: u16, elem: u16, vr: &str, value: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend(group.to_le_bytes());
    out.extend(elem.to_le_bytes());
    let len = if value.is_empty() && vr == "SQ" { u32::MAX } else { value.len() as u32 };
    if explicit {
        out.extend(vr.as_bytes());
        if matches!(vr, "OB" | "OW" | "SQ" | "UN" | "UT") {
            out.extend([0, 0]);
            out.extend(len.to_le_bytes());
        } else {
            out.extend((len as u16).to_le_bytes());
        }
    } else {
        out.extend(len.to_le_bytes());
    }
    out.extend(value);
    out
}

/// A text value padded to even length.
fn padded(s: &str, pad: u8) -> Vec<u8> {
    let mut v = s.as_bytes().to_vec();
    if v.len() % 2 == 1 {
        v.push(pad);
    }
    v
}

/// A small synthetic signed 16-bit DICOM file with an undefined-length
/// sequence (nested item) before the image fields.
fn synthetic_dicom(syntax: &str, cols: u16, rows: u16, instance: i32, pixels: &[i16]) -> Vec<u8> {
    let explicit = syntax != "1.2.840.10008.1.2";
    let mut out = vec![0u8; 128];
    out.extend(b"DICM");
    // A conformant file meta group (dicom-rs wants its group length and
    // the SOP UIDs): group length, version, SOP class, SOP instance, syntax.
    let mut meta = element(true, 0x0002, 0x0001, "OB", &[0, 1]);
    meta.extend(element(true, 0x0002, 0x0002, "UI", &padded("1.2.840.10008.5.1.4.1.1.4", 0)));
    meta.extend(element(true, 0x0002, 0x0003, "UI", &padded(&format!("1.2.3.{instance}"), 0)));
    meta.extend(element(true, 0x0002, 0x0010, "UI", &padded(syntax, 0)));
    out.extend(element(true, 0x0002, 0x0000, "UL", &(meta.len() as u32).to_le_bytes()));
    out.extend(meta);
    let e = |g, el, vr, v: &[u8]| element(explicit, g, el, vr, v);
    // (0008,1140) SQ, undefined length: one undefined-length item holding a
    // nested undefined-length sequence with one defined-length item.
    out.extend(e(0x0008, 0x1140, "SQ", &[]));
    out.extend([0xFE, 0xFF, 0x00, 0xE0, 0xFF, 0xFF, 0xFF, 0xFF]);
    out.extend(e(0x0008, 0x1150, "UI", &padded("1.2.3", 0)));
    out.extend(e(0x0008, 0x1199, "SQ", &[]));
    let inner = e(0x0008, 0x1155, "UI", &padded("1.2.3.4", 0));
    out.extend([0xFE, 0xFF, 0x00, 0xE0]);
    out.extend((inner.len() as u32).to_le_bytes());
    out.extend(inner);
    out.extend([0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0]);
    out.extend([0xFE, 0xFF, 0x0D, 0xE0, 0, 0, 0, 0]);
    out.extend([0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0]);
    out.extend(e(0x0018, 0x0050, "DS", &padded("2.5", b' ')));
    out.extend(e(0x0020, 0x0013, "IS", &padded(&instance.to_string(), b' ')));
    out.extend(e(0x0020, 0x0032, "DS", &padded(&format!("0\\0\\{}", 3 * instance), b' ')));
    out.extend(e(0x0028, 0x0002, "US", &1u16.to_le_bytes()));
    out.extend(e(0x0028, 0x0010, "US", &rows.to_le_bytes()));
    out.extend(e(0x0028, 0x0011, "US", &cols.to_le_bytes()));
    out.extend(e(0x0028, 0x0030, "DS", &padded("0.5\\0.25", b' ')));
    out.extend(e(0x0028, 0x0100, "US", &16u16.to_le_bytes()));
    out.extend(e(0x0028, 0x0103, "US", &1u16.to_le_bytes()));
    out.extend(e(0x0028, 0x1052, "DS", &padded("-1024", b' ')));
    out.extend(e(0x0028, 0x1053, "DS", &padded("2", b' ')));
    let data: Vec<u8> = pixels.iter().flat_map(|p| p.to_le_bytes()).collect();
    out.extend(e(0x7FE0, 0x0010, "OW", &data));
    out
}

#[test]
fn dicom_synthetic_implicit_and_explicit_with_sequences() {
    let pixels = [-5i16, 0, 7, 100, -300, 32767];
    for syntax in ["1.2.840.10008.1.2", "1.2.840.10008.1.2.1"] {
        let path = write_temp("synthetic.dcm", &synthetic_dicom(syntax, 3, 2, 1, &pixels));
        let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{syntax}: {e}"));
        assert_eq!(v.dims(), [3, 2, 1]);
        assert_close(v.spacing(), [0.25, 0.5, 2.5], 1e-12);
        match v.voxels() {
            Voxels::I16(got) => assert_eq!(got, &pixels),
            other => panic!("{syntax}: expected i16, got {:?}", other.dtype()),
        }
        let s = v.scaling().unwrap_or_else(|| panic!("{syntax}: no scaling"));
        assert_eq!((s.slope, s.inter), (2.0, -1024.0));
    }
}

#[test]
fn dicom_synthetic_series_sorted_by_instance_and_spaced_by_position() {
    let path = temp_path("b.dcm");
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| panic!("no parent"));
    // File names in the opposite order of InstanceNumber.
    std::fs::write(dir.join("b.dcm"), synthetic_dicom("1.2.840.10008.1.2", 2, 1, 1, &[1, 2])).unwrap();
    std::fs::write(dir.join("a.dcm"), synthetic_dicom("1.2.840.10008.1.2.1", 2, 1, 2, &[3, 4])).unwrap();
    std::fs::write(dir.join("readme.txt"), b"ignored").unwrap();
    let v = load(&dir, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(v.dims(), [2, 1, 2]);
    assert_close(v.spacing(), [0.25, 0.5, 3.0], 1e-12);
    match v.voxels() {
        Voxels::I16(got) => assert_eq!(got, &[1, 2, 3, 4]),
        other => panic!("expected i16, got {:?}", other.dtype()),
    }
    // A slice of another size is named in the error.
    std::fs::write(dir.join("c.dcm"), synthetic_dicom("1.2.840.10008.1.2.1", 1, 2, 3, &[5, 6])).unwrap();
    let err = load(&dir, &LoadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("c.dcm") && err.contains("1x2"), "{err}");
}

#[test]
fn dicom_compressed_transfer_syntax_is_named() {
    // JPEG-LS: no decoder built in (CharLS is C++).
    let path = write_temp("jls.dcm", &synthetic_dicom("1.2.840.10008.1.2.4.80", 2, 1, 1, &[1, 2]));
    expect_err(&path, &LoadOptions::default(), &["unsupported DICOM transfer syntax 1.2.840.10008.1.2.4.80 (JPEG-LS)"]);
    let path = write_temp("big.dcm", &synthetic_dicom("1.2.840.10008.1.2.2", 2, 1, 1, &[1, 2]));
    expect_err(&path, &LoadOptions::default(), &["1.2.840.10008.1.2.2 (Explicit VR Big Endian)"]);
}

/// `LoadOptions::planes`: a raw file's planes along any axis are read
/// alone, and equal the same planes cropped from the whole volume (every
/// format: tests/slabs.rs).
#[test]
fn a_slab_of_planes_equals_the_crop_of_the_whole_volume() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance/volumes/cthead_48x44x24_u16.raw");
    let whole = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    for (axis, lo, hi) in [(2, 0, 0), (2, 5, 11), (2, 20, 23), (0, 3, 40), (1, 0, 43)] {
        let opts = LoadOptions { planes: Some((axis, lo, hi)), ..Default::default() };
        let slab = load(&path, &opts).unwrap_or_else(|e| panic!("{e}"));
        let crop = whole.crop(axis, lo, hi).unwrap();
        assert_eq!(slab.dims(), crop.dims());
        assert_eq!(slab.voxels().to_le_bytes(), crop.voxels().to_le_bytes(), "axis {axis} planes {lo}..={hi}");
    }
    let bad = LoadOptions { planes: Some((2, 10, 24)), ..Default::default() };
    assert!(load(&path, &bad).is_err());
}

#[test]
fn peek_says_what_the_load_finds() {
    // Every data file: where `peek` answers (raw by its name, NIfTI by its
    // header), the loaded volume has that type and scaling.
    let mut answered = vec![];
    for entry in std::fs::read_dir(DATA).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if name.ends_with(".md") {
            continue;
        }
        let opts = LoadOptions::default();
        let Some(peek) = ocray::volume::peek(&path, &opts) else { continue };
        let vol = load(&path, &opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((peek.dtype, peek.scaling), (vol.dtype(), vol.scaling()), "{name}");
        assert_eq!(peek.default_lo_hi().unwrap_or(vol.default_lo_hi()), vol.default_lo_hi(), "{name}");
        answered.push(name);
    }
    answered.sort();
    // A raw file by name, a u8 NIfTI, a scaled NIfTI (CT_AVM).
    for name in ["engine_256x256x128_uint8.raw", "mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz", "CT_AVM.nii.gz"] {
        assert!(answered.iter().any(|a| a == name), "no peek of {name}: {answered:?}");
    }
    assert!(ocray::volume::peek(&Path::new(DATA).join("tooth.nrrd"), &LoadOptions::default()).is_none());
    assert!(ocray::volume::peek(&Path::new(DATA).join("mr_t1_sag_dicom"), &LoadOptions::default()).is_none());
    // Options win over the name, as in the load.
    let forced = LoadOptions { dtype: Some(DType::U16), dims: Some([256, 256, 64]), ..Default::default() };
    let peek = ocray::volume::peek(&Path::new(DATA).join("engine_256x256x128_uint8.raw"), &forced).unwrap();
    assert_eq!(peek.dtype, DType::U16);
    assert_eq!(peek.default_lo_hi(), None);
    // Nothing for a file that is not there.
    assert!(ocray::volume::peek(&Path::new(DATA).join("absent_2x2x2_uint8.raw"), &LoadOptions::default()).is_none());
}

/// A MetaImage whose `CompressedDataSize` disagrees with its zlib stream
/// (VTK's `frogtissue.mhd` has a short one) loads the whole stream and says
/// that the header was wrong; a right one says nothing.
#[test]
fn a_wrong_compressed_data_size_is_a_warning_and_the_whole_stream_is_read() {
    let dir = TempDir::new("loaders-csize");
    let voxels: Vec<u8> = (0..4 * 3 * 2).map(|i| i as u8 * 7).collect();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::default());
    z.write_all(&voxels).unwrap();
    let stream = z.finish().unwrap();
    for (said, warns) in [(stream.len() / 2, true), (stream.len(), false)] {
        let mut mha = format!(
            "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_UCHAR\nCompressedData = True\n\
             CompressedDataSize = {said}\nElementDataFile = LOCAL\n"
        )
        .into_bytes();
        mha.extend(&stream);
        let path = dir.join("c.mha");
        std::fs::write(&path, mha).unwrap();
        let (vol, warnings) = ocray::volume::load_with_warnings(&path, &LoadOptions::default()).unwrap();
        assert!(matches!(vol.voxels(), Voxels::U8(v) if *v == voxels), "CompressedDataSize {said}");
        assert_eq!(warnings.len(), usize::from(warns), "{warnings:?}");
        if warns {
            assert!(warnings[0].contains("CompressedDataSize") && warnings[0].contains("c.mha"), "{warnings:?}");
        }
    }
}
