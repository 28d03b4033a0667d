//! `LoadOptions::planes`: every format, along every axis, loads exactly
//! the volume that loading the whole and `Volume::crop` give (dims,
//! spacing, transform, scaling, voxels bit for bit, warnings), without
//! holding the whole volume in memory (checked in a process of its own
//! by its peak resident memory).

mod common;
use common::TempDir;
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression;
use ocray::volume::{lattice_dims, load, load_with_warnings, LoadErrorKind, LoadOptions, Volume};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};

const FIXTURES: &str = "tests/fixtures";
const DATA: &str = "../shared/data";

/// The planes tried along an axis of `n`: the first, the last, a middle
/// range, all of them.
fn ranges(n: usize) -> Vec<(usize, usize)> {
    let mut r = vec![(0, 0), (n - 1, n - 1), (n / 3, (2 * n / 3).max(n / 3)), (0, n - 1)];
    r.dedup();
    r
}

/// `a` and `b` are the same volume: dims, type, spacing, transform,
/// scaling and ranges exactly, voxels bit for bit.
fn assert_same(a: &Volume, b: &Volume, what: &str) {
    assert_eq!(a.dims(), b.dims(), "{what}: dims");
    assert_eq!(a.dtype(), b.dtype(), "{what}: type");
    assert_eq!(a.spacing(), b.spacing(), "{what}: spacing");
    assert_eq!(a.transform().map(|t| t.rows()), b.transform().map(|t| t.rows()), "{what}: transform");
    assert_eq!(a.scaling(), b.scaling(), "{what}: scaling");
    assert!(a.voxels().to_le_bytes() == b.voxels().to_le_bytes(), "{what}: voxels differ");
    assert_eq!(a.value_range(), b.value_range(), "{what}: value range");
    assert_eq!(a.default_lo_hi(), b.default_lo_hi(), "{what}: normalisation range");
}

/// Loads `path` whole and as slabs of every axis and range of [`ranges`]:
/// each slab must be the crop of the whole, with the same warnings; the
/// header-only dims must be the whole's; planes outside are refused.
fn check_slabs(path: &Path, opts: &LoadOptions) {
    let name = path.display();
    let (whole, warnings) = load_with_warnings(path, opts).unwrap_or_else(|e| panic!("{e}"));
    let d = whole.dims();
    assert_eq!(lattice_dims(path, opts).unwrap_or_else(|e| panic!("{e}")), d, "{name}: lattice_dims");
    for (axis, &len) in d.iter().enumerate() {
        for (lo, hi) in ranges(len) {
            let what = format!("{name} axis {axis} planes {lo}..={hi}");
            let o = LoadOptions { planes: Some((axis, lo, hi)), ..opts.clone() };
            let (slab, w) = load_with_warnings(path, &o).unwrap_or_else(|e| panic!("{what}: {e}"));
            let crop = whole.crop(axis, lo, hi).unwrap_or_else(|e| panic!("{what}: crop: {e}"));
            assert_same(&slab, &crop, &what);
            assert_eq!(w, warnings, "{what}: warnings");
        }
        for (lo, hi) in [(1, 0), (0, len), (len, len)] {
            refused(path, &LoadOptions { planes: Some((axis, lo, hi)), ..opts.clone() });
        }
    }
    refused(path, &LoadOptions { planes: Some((3, 0, 0)), ..opts.clone() });
}

/// Expects a one-line `Invalid` error naming the file and the planes.
fn refused(path: &Path, opts: &LoadOptions) {
    let Some((axis, lo, hi)) = opts.planes else { panic!("no planes") };
    let e = match load(path, opts) {
        Ok(v) => panic!("{}: planes {axis} {lo}..={hi} loaded ({:?})", path.display(), v.dims()),
        Err(e) => e,
    };
    let text = e.to_string();
    assert!(matches!(e.kind, LoadErrorKind::Invalid(_)), "{text}");
    assert!(!text.contains('\n'), "{text}");
    let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    assert!(text.contains(&file), "error does not name {file}: {text}");
    let needle = if axis > 2 { format!("axis {axis}") } else { format!("planes {lo}..={hi} are not within") };
    assert!(text.contains(&needle), "error lacks '{needle}': {text}");
}

/// The file names of a fixtures `expected.json`, with their options.
fn fixture_cases(dir: &str) -> Vec<(PathBuf, LoadOptions)> {
    let text = std::fs::read_to_string(Path::new(dir).join("expected.json")).unwrap_or_else(|e| panic!("{e}"));
    let json: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    let cases = json["cases"].as_array().cloned().unwrap_or_default();
    assert!(!cases.is_empty(), "{dir}: no cases");
    cases
        .iter()
        .map(|c| {
            let opts = LoadOptions {
                frame: c["frame"].as_u64().map(|f| f as usize),
                series: c["opts"]["series"].as_str().map(str::to_owned),
                allow_uneven: c["opts"]["allow_uneven"].as_bool().unwrap_or(false),
                ..LoadOptions::default()
            };
            (Path::new(dir).join(c["file"].as_str().unwrap_or_default()), opts)
        })
        .collect()
}

#[test]
fn fixtures_of_every_format() {
    for (path, opts) in fixture_cases(FIXTURES) {
        check_slabs(&path, &opts);
    }
}

#[test]
fn dicom_fixtures() {
    for (path, opts) in fixture_cases("tests/fixtures/dicom") {
        check_slabs(&path, &opts);
    }
}

#[test]
fn anatomy_fixtures() {
    for entry in std::fs::read_dir(Path::new(FIXTURES).join("anatomy")).unwrap_or_else(|e| panic!("{e}")) {
        let path = entry.unwrap_or_else(|e| panic!("{e}")).path();
        if path.extension().is_some_and(|e| e == "json") {
            continue;
        }
        check_slabs(&path, &LoadOptions::default());
    }
}

/// Every file of `data/` the loader tests read.
#[test]
fn shared_data() {
    let mut names: Vec<String> = std::fs::read_dir(DATA)
        .unwrap_or_else(|e| panic!("{DATA}: {e}"))
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.ends_with(".raw") || n.ends_with(".nrrd") || n.ends_with(".nii.gz") || n == "mr_t1_sag_dicom")
        .filter(|n| n != "nucleon.raw")
        .collect();
    names.sort();
    assert!(names.len() >= 22, "{names:?}");
    for n in names {
        check_slabs(&Path::new(DATA).join(n), &LoadOptions::default());
    }
}

/// `--spacing` rescales the transform before the slab's shift, as a crop
/// of the overridden whole does.
#[test]
fn spacing_override() {
    let opts = LoadOptions { spacing: Some([0.5, 2.0, 3.0]), ..Default::default() };
    for p in ["tests/fixtures/nrrd_raw_u16_lps.nrrd", "tests/fixtures/dicom_sag", "../shared/data/CT_AVM.nii.gz"] {
        check_slabs(Path::new(p), &opts);
    }
}

/// The slabs' own normalisation ranges, reduced as the slab ranks reduce
/// them (smallest low, largest high), are the whole volume's.
#[test]
fn slab_ranges_reduce_to_the_whole_range() {
    for p in ["../shared/data/CT_AVM.nii.gz", "../shared/data/T2w.nii.gz", "tests/fixtures/mi_zlib_f32.mha"] {
        let whole = load(Path::new(p), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        for axis in 0..3 {
            let n = whole.dims()[axis];
            // Three slabs sharing a ghost plane each, as the ranks' do.
            let cuts = [(0, n / 3), ((n / 3).saturating_sub(1), 2 * n / 3), ((2 * n / 3).saturating_sub(1), n - 1)];
            let (lo, hi) = cuts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(a, b)| {
                let o = LoadOptions { planes: Some((axis, a, b)), ..Default::default() };
                let (l, h) = load(Path::new(p), &o).unwrap_or_else(|e| panic!("{e}")).default_lo_hi();
                (lo.min(l), hi.max(h))
            });
            assert_eq!((lo, hi), whole.default_lo_hi(), "{p} axis {axis}");
        }
    }
}

// ------------------------------------------------------- written here

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = GzEncoder::new(Vec::new(), Compression::fast());
    enc.write_all(bytes).unwrap_or_else(|e| panic!("gzip: {e}"));
    enc.finish().unwrap_or_else(|e| panic!("gzip: {e}"))
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut enc = ZlibEncoder::new(Vec::new(), Compression::fast());
    enc.write_all(bytes).unwrap_or_else(|e| panic!("zlib: {e}"));
    enc.finish().unwrap_or_else(|e| panic!("zlib: {e}"))
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", p.display()));
    p
}

/// `n` distinct values (a voxel in the wrong place shows).
fn ramp(n: usize) -> Vec<u16> {
    (0..n).map(|i| (i * 7919 % 65521) as u16).collect()
}

/// A NIfTI-1 single-file header (352 bytes): `dims` (a fourth for
/// frames), NIfTI `datatype` and bit size, scaling, and an sform.
fn nifti_header(dims: [i16; 4], datatype: i16, bitpix: i16, slope: f32, inter: f32) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    let mut put = |at: usize, b: &[u8]| h[at..at + b.len()].copy_from_slice(b);
    put(0, &348i32.to_le_bytes());
    let dim = [if dims[3] > 1 { 4 } else { 3 }, dims[0], dims[1], dims[2], dims[3], 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        put(40 + 2 * i, &d.to_le_bytes());
    }
    put(70, &datatype.to_le_bytes());
    put(72, &bitpix.to_le_bytes());
    for (i, p) in [1.0f32, 0.8, 1.1, 2.5, 1.0, 0.0, 0.0, 0.0].iter().enumerate() {
        put(76 + 4 * i, &p.to_le_bytes());
    }
    put(108, &352f32.to_le_bytes());
    put(112, &slope.to_le_bytes());
    put(116, &inter.to_le_bytes());
    put(254, &1i16.to_le_bytes());
    // An oblique sform: rows of the index-to-RAS+ affine.
    let rows = [[0.0f32, 0.0, 2.5, -10.0], [0.7, 0.3, 0.0, 4.0], [-0.3, 1.05, 0.1, 7.5]];
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            put(280 + 16 * r + 4 * c, &v.to_le_bytes());
        }
    }
    put(344, b"n+1\0");
    h
}

/// Formats and layouts the fixtures lack: raw with a header, big-endian
/// float and options; gzip NIfTI frames with scaling and an sform; a NRRD
/// stored one row per file, and gzip with a transform; MetaImage
/// compressed, big-endian and signed 8-bit. Odd dims throughout, so a
/// slip between axes shows.
#[test]
fn files_written_here() {
    let dir = TempDir::new("slabs");
    let [x, y, z] = [7usize, 5, 6];
    let n = x * y * z;
    let vals = ramp(n);
    let be16: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    let le16: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let f32be: Vec<u8> = vals.iter().flat_map(|&v| (v as f32 * 0.5 - 99.0).to_be_bytes()).collect();

    // Raw: a 13-byte header, big-endian float, dims and type as options.
    let mut raw = b"thirteen byte".to_vec();
    raw.extend(&f32be);
    let p = write(&dir, "scan.bin", &raw);
    let opts = LoadOptions {
        dims: Some([x, y, z]),
        dtype: Some(ocray::volume::DType::F32),
        endian: ocray::volume::Endian::Big,
        header: 13,
        ..Default::default()
    };
    check_slabs(&p, &opts);
    check_slabs(&write(&dir, "s_7x5x6_uint16.raw", &le16), &LoadOptions::default());
    check_slabs(
        &write(&dir, "b_7x5x6_uint8.raw", &vals.iter().map(|&v| v as u8).collect::<Vec<_>>()),
        &LoadOptions::default(),
    );

    // NIfTI: three frames of i16 with scaling and an sform, gzip; frame 1.
    let mut nii = nifti_header([x as i16, y as i16, z as i16, 3], 4, 16, 0.5, -3.0);
    for t in 0..3u16 {
        nii.extend(vals.iter().flat_map(|v| ((v / 2) as i16 - t as i16 * 100).to_le_bytes()));
    }
    let p = write(&dir, "frames.nii.gz", &gzip(&nii));
    for frame in [None, Some(1), Some(2)] {
        check_slabs(&p, &LoadOptions { frame, ..Default::default() });
    }
    check_slabs(&write(&dir, "frames.nii", &nii), &LoadOptions { frame: Some(2), ..Default::default() });

    // NRRD: one row per file (subdim 1), so parts end mid-plane.
    let names: Vec<String> = (0..y * z).map(|r| format!("row{r:02}.raw")).collect();
    for (r, name) in names.iter().enumerate() {
        write(&dir, name, &be16[r * x * 2..(r + 1) * x * 2]);
    }
    let header = format!(
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: {x} {y} {z}\nendian: big\nencoding: raw\n\
         space: right-anterior-superior\nspace directions: (0.5,0,0) (0,0.25,0.1) (0,0,2)\n\
         space origin: (1,-2,3)\ndata file: row%02d.raw 0 {} 1 1\n",
        y * z - 1
    );
    check_slabs(&write(&dir, "rows.nhdr", header.as_bytes()), &LoadOptions::default());
    // NRRD gzip, attached, LPS.
    let mut nrrd = format!(
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: {x} {y} {z}\nendian: little\nencoding: gzip\n\
         space: left-posterior-superior\nspace directions: (0,1.5,0) (0.9,0,0) (0,0.2,3)\n\
         space origin: (10,20,-30)\n\n"
    )
    .into_bytes();
    nrrd.extend(gzip(&le16));
    check_slabs(&write(&dir, "gz.nrrd", &nrrd), &LoadOptions::default());

    // MetaImage: zlib float big-endian with a transform; signed 8-bit.
    let mut mha = format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n\
         CompressedData = True\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 3 -4 5\n\
         ElementSpacing = 0.3 0.6 1.2\nDimSize = {x} {y} {z}\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n"
    )
    .into_bytes();
    mha.extend(zlib(&f32be));
    check_slabs(&write(&dir, "f.mha", &mha), &LoadOptions::default());
    let mut mha = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {x} {y} {z}\nElementType = MET_CHAR\nElementDataFile = LOCAL\n"
    )
    .into_bytes();
    mha.extend(vals.iter().map(|&v| v as u8));
    check_slabs(&write(&dir, "c.mha", &mha), &LoadOptions::default());
}

/// A truncated stream is still an error naming the bytes expected, slab
/// or not (the decoder reads through to the end of the voxels).
#[test]
fn truncated_files_are_refused_for_any_slab() {
    let dir = TempDir::new("slabs");
    let le16: Vec<u8> = ramp(7 * 5 * 6).iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut nrrd = b"NRRD0004\ntype: ushort\ndimension: 3\nsizes: 7 5 6\nendian: little\nencoding: gzip\n\n".to_vec();
    nrrd.extend(gzip(&le16[..le16.len() - 3]));
    let gz = write(&dir, "short.nrrd", &nrrd);
    let raw = write(&dir, "short_7x5x6_uint16.raw", &le16[..le16.len() - 3]);
    for (p, needle) in [(&gz, "expected 420 bytes"), (&raw, "expected 420 bytes")] {
        for planes in [None, Some((2, 0, 0)), Some((1, 1, 2)), Some((0, 6, 6))] {
            let e = load(p, &LoadOptions { planes, ..Default::default() }).err().map(|e| e.to_string());
            let e = e.unwrap_or_else(|| panic!("{} {planes:?} loaded", p.display()));
            assert!(e.contains("truncated") && e.contains(needle), "{planes:?}: {e}");
        }
    }
    // Trailing data too.
    let mut long = le16.clone();
    long.push(0);
    let mut nrrd = b"NRRD0004\ntype: ushort\ndimension: 3\nsizes: 7 5 6\nendian: little\nencoding: raw\n\n".to_vec();
    nrrd.extend(&long);
    let p = write(&dir, "long.nrrd", &nrrd);
    let e = load(&p, &LoadOptions { planes: Some((2, 0, 0)), ..Default::default() }).err().map(|e| e.to_string());
    assert!(e.as_deref().is_some_and(|e| e.contains("trailing data: 1 bytes")), "{e:?}");
}

// ------------------------------------------------------------ memory

/// Set in the child process: the file to load and the planes
/// (`axis,lo,hi`, or `whole`).
const CHILD_FILE: &str = "OCRAY_SLAB_MEM_FILE";
const CHILD_PLANES: &str = "OCRAY_SLAB_MEM_PLANES";

/// A `/proc/self/status` figure in bytes (`None` off Linux).
fn proc_status(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kb| kb * 1024)
}

/// Run by [`slab_loads_hold_only_the_slab`] in a process of its own: loads
/// the file and prints how far the peak resident memory rose above the
/// memory resident before.
#[test]
#[ignore = "the child of slab_loads_hold_only_the_slab"]
fn slab_memory_child() {
    let (Ok(file), Ok(planes)) = (std::env::var(CHILD_FILE), std::env::var(CHILD_PLANES)) else { return };
    let planes = match planes.as_str() {
        "whole" => None,
        p => {
            let v: Vec<usize> = p.split(',').map(|s| s.parse().unwrap_or_else(|e| panic!("{p}: {e}"))).collect();
            Some((v[0], v[1], v[2]))
        }
    };
    let before = proc_status("VmRSS:").unwrap_or_else(|| panic!("no VmRSS"));
    let v = load(Path::new(&file), &LoadOptions { planes, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let peak = proc_status("VmHWM:").unwrap_or_else(|| panic!("no VmHWM"));
    println!("SLAB_MEM {} {}", peak.saturating_sub(before), v.len());
}

/// Peak memory growth of loading `file` with `planes` in a fresh process.
fn child_growth(file: &Path, planes: &str) -> u64 {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    let out = std::process::Command::new(exe)
        .args(["slab_memory_child", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env(CHILD_FILE, file)
        .env(CHILD_PLANES, planes)
        .output()
        .unwrap_or_else(|e| panic!("running the child: {e}"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "child failed: {text}{}", String::from_utf8_lossy(&out.stderr));
    // The harness prints the test's name on the same line.
    let line = text.split("SLAB_MEM ").nth(1).unwrap_or_else(|| panic!("no figure: {text}"));
    line.split_whitespace().next().and_then(|g| g.parse().ok()).unwrap_or_else(|| panic!("bad figure: {line}"))
}

/// A 256³ u16 volume (32 MiB), raw and NRRD gzip: a slab of 8 planes
/// along any axis raises the peak resident memory by well under the whole
/// volume (the slab is 1 MiB, the decoder's chunk 1 MiB), while the whole
/// load raises it by at least the volume (which shows the figure counts
/// what the loader allocates).
#[test]
fn slab_loads_hold_only_the_slab() {
    if proc_status("VmHWM:").is_none() {
        eprintln!("no /proc/self/status VmHWM here: the memory check is skipped");
        return;
    }
    let dir = TempDir::new("slabs-mem");
    let n = 256usize;
    let whole = (n * n * n * 2) as u64;
    let bytes: Vec<u8> = (0..n * n * n).flat_map(|i| ((i % 251 + i / 65536) as u16).to_le_bytes()).collect();
    let raw = write(&dir, "big_256x256x256_uint16.raw", &bytes);
    let mut nrrd =
        b"NRRD0004\ntype: ushort\ndimension: 3\nsizes: 256 256 256\nendian: little\nencoding: gzip\n\n".to_vec();
    nrrd.extend(gzip(&bytes));
    drop(bytes);
    let gz = write(&dir, "big.nrrd", &nrrd);
    drop(nrrd);
    for file in [&raw, &gz] {
        let name = file.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        let full = child_growth(file, "whole");
        eprintln!("{name}: whole load: peak RSS +{:.1} MiB", full as f64 / 1048576.0);
        assert!(full >= whole * 9 / 10, "{name}: the whole load rose only {full} bytes: the figure measures nothing");
        for planes in ["2,124,131", "1,124,131", "0,124,131"] {
            let grown = child_growth(file, planes);
            eprintln!("{name}: planes {planes}: peak RSS +{:.1} MiB", grown as f64 / 1048576.0);
            assert!(grown < whole / 4, "{name}: planes {planes} rose {grown} bytes (whole volume {whole})");
        }
    }
}
