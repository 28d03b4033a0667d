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

// Corrupt lengths. dicom-rs allocates (and zero-fills) an element's claimed
// length before it reads the value, so every length is checked against the
// bytes there are before dicom-rs sees the file (src/volume/dicom/lengths.rs).

/// A claim far past any of these files' ends (1.29 GB, a size seen in
/// bit-flipped real files).
const HUGE: u32 = 0x4D2D_4D50;
/// A claim under the child processes' address-space cap (384 MiB), so that
/// allocating it would show in their peak memory instead of failing.
const UNDER_CAP: u32 = 384 << 20;

/// The explicit VRs with 2 reserved bytes and a 4-byte length.
fn long_vr(vr: &str) -> bool {
    matches!(vr, "OB" | "OD" | "OF" | "OL" | "OV" | "OW" | "SQ" | "SV" | "UC" | "UN" | "UR" | "UT" | "UV")
}

/// An element header claiming `len` bytes, explicit or implicit VR.
fn header(explicit: bool, (group, elem): (u16, u16), vr: &str, len: u32) -> Vec<u8> {
    let mut out = [group.to_le_bytes(), elem.to_le_bytes()].concat();
    match (explicit, long_vr(vr)) {
        (true, true) => out.extend([vr.as_bytes(), &[0, 0], &len.to_le_bytes()].concat()),
        (true, false) => out.extend([vr.as_bytes(), &(len as u16).to_le_bytes()].concat()),
        (false, _) => out.extend(len.to_le_bytes()),
    }
    out
}

/// An element with its value.
fn element(explicit: bool, tag: (u16, u16), vr: &str, value: &[u8]) -> Vec<u8> {
    [header(explicit, tag, vr, value.len() as u32), value.to_vec()].concat()
}

/// An item (E000), item delimiter (E00D) or sequence delimiter (E0DD).
fn item(elem: u16, len: u32) -> Vec<u8> {
    [0xFFFEu16.to_le_bytes(), elem.to_le_bytes()].concat().into_iter().chain(len.to_le_bytes()).collect()
}

const UNDEFINED: u32 = u32::MAX;
const EXPLICIT: &str = "1.2.840.10008.1.2.1";
const IMPLICIT: &str = "1.2.840.10008.1.2";
const DEFLATED: &str = "1.2.840.10008.1.2.1.99";

/// A 2x2 16-bit image in `syntax`: preamble, file meta group (ending with
/// `meta_extra`), Rows, Columns, BitsAllocated, `before`, the pixel data
/// (`pixels`) and `after`. A deflated syntax deflates all after the meta.
fn image(syntax: &str, meta_extra: &[u8], before: &[u8], pixels: &[u8], after: &[u8]) -> Vec<u8> {
    let explicit = syntax != IMPLICIT;
    let mut meta = element(true, (2, 1), "OB", &[0, 1]);
    meta.extend(element(true, (2, 2), "UI", b"1.2.840.10008.5.1.4.1.1.7\0"));
    meta.extend(element(true, (2, 3), "UI", b"1.2.3\0"));
    let mut ts = syntax.as_bytes().to_vec();
    ts.resize(syntax.len().next_multiple_of(2), 0);
    meta.extend(element(true, (2, 0x10), "UI", &ts));
    meta.extend(meta_extra);
    let mut data = element(explicit, (0x28, 0x10), "US", &2u16.to_le_bytes());
    data.extend(element(explicit, (0x28, 0x11), "US", &2u16.to_le_bytes()));
    data.extend(element(explicit, (0x28, 0x100), "US", &16u16.to_le_bytes()));
    data.extend(before);
    data.extend(element(explicit, (0x7FE0, 0x10), "OW", pixels));
    data.extend(after);
    if syntax == DEFLATED {
        use std::io::Write;
        let mut z = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&data).unwrap_or_else(|e| panic!("{e}"));
        data = z.finish().unwrap_or_else(|e| panic!("{e}"));
    }
    let mut out = vec![0u8; 128];
    out.extend(b"DICM");
    out.extend(element(true, (2, 0), "UL", &(meta.len() as u32).to_le_bytes()));
    out.extend(meta);
    out.extend(data);
    out
}

/// Four 16-bit pixels.
const PIXELS: [u8; 8] = [1, 0, 2, 0, 3, 0, 4, 0];

/// `bytes` written to a fresh folder as `name`.
fn written(name: &str, bytes: &[u8]) -> TempFile {
    let dir = TempDir::new("dicom-lengths");
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{e}"));
    TempFile { dir, path }
}

/// Loading `bytes` fails with one line naming the file and every needle.
fn corrupt(name: &str, bytes: &[u8], needles: &[&str]) {
    let path = written(name, bytes);
    let err = match load(&path, &LoadOptions::default()) {
        Ok(v) => panic!("{name} loaded ({:?}) but should fail", v.dims()),
        Err(e) => e.to_string(),
    };
    assert!(!err.contains('\n') && err.contains(name), "{name}: {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: error lacks '{n}': {err}");
    }
}

/// The byte offset of the first occurrence of `needle` in `bytes`.
fn at(bytes: &[u8], needle: &[u8]) -> usize {
    bytes.windows(needle.len()).position(|w| w == needle).unwrap_or_else(|| panic!("{needle:?} not found"))
}

/// The 306-byte file of the report: a PixelData of length 0, then an
/// element (0700,150E) claiming 1296449336 bytes; read after the pixel
/// data, which the header pass never reaches.
fn after_the_pixel_data() -> Vec<u8> {
    let mut bytes = image(EXPLICIT, &[], &[], &[], &header(true, (0x0700, 0x150E), "UN", 1_296_449_336));
    bytes.resize(306, 0);
    bytes
}

#[test]
fn a_length_after_the_pixel_data_is_refused_by_name() {
    let bytes = after_the_pixel_data();
    assert_eq!(bytes.len(), 306);
    corrupt("after.dcm", &bytes, &["(0700,150E)", "at byte 276", "claims 1296449336 bytes, only 18 left in the file"]);
}

/// enhanced_mr.dcm with the 22 bytes at `tag` (a DS and the LO after it,
/// in an item of a sequence nested in an item of another) rewritten as
/// one UN element claiming `len`, the item's length unchanged.
fn nested_claim(len: u32) -> Vec<u8> {
    let mut bytes = std::fs::read(Path::new(FIXTURES).join("enhanced_mr.dcm")).unwrap_or_else(|e| panic!("{e}"));
    let i = at(&bytes, &[0x28, 0x00, 0x53, 0x10, b'D', b'S']);
    let un = [header(true, (0x28, 0x1053), "UN", len), vec![0; 10]].concat();
    bytes.splice(i..i + 22, un);
    bytes
}

#[test]
fn lengths_inside_sequences_and_items_are_checked() {
    corrupt(
        "nested.dcm",
        &nested_claim(HUGE),
        &["(0028,1053)", "claims 1294814544 bytes, only 10 left in its item of sequence (0028,9145)"],
    );
    let fixture = std::fs::read(Path::new(FIXTURES).join("enhanced_mr.dcm")).unwrap_or_else(|e| panic!("{e}"));
    // The length of a sequence nested in an item, and of its item.
    let sq = at(&fixture, &[0x20, 0x00, 0x16, 0x91, b'S', b'Q']);
    let mut bytes = fixture.clone();
    bytes[sq + 8..sq + 12].copy_from_slice(&HUGE.to_le_bytes());
    corrupt(
        "sequence.dcm",
        &bytes,
        &["sequence (0020,9116)", "claims 1294814544 bytes", "item of sequence (5200,9229)"],
    );
    let mut bytes = fixture.clone();
    bytes[sq + 16..sq + 20].copy_from_slice(&HUGE.to_le_bytes());
    corrupt("item.dcm", &bytes, &["item (FFFE,E000)", "claims 1294814544 bytes, only 32 left in sequence (0020,9116)"]);
    // A top-level sequence's length.
    let mut bytes = fixture.clone();
    let sq = at(&fixture, &[0x00, 0x52, 0x29, 0x92, b'S', b'Q']);
    bytes[sq + 8..sq + 12].copy_from_slice(&HUGE.to_le_bytes());
    corrupt("top.dcm", &bytes, &["sequence (5200,9229)", "claims 1294814544 bytes", "left in the file"]);
}

/// (0008,1140) SQ of undefined length: an undefined-length item holding a
/// nested undefined-length (0008,1199) SQ whose one defined-length item
/// holds (0008,1155) claiming `len` (8 bytes there).
fn undefined_nesting(explicit: bool, len: u32) -> Vec<u8> {
    let inner = [header(explicit, (8, 0x1155), "UI", len), b"1.2.3.4\0".to_vec()].concat();
    [
        header(explicit, (8, 0x1140), "SQ", UNDEFINED),
        item(0xE000, UNDEFINED),
        element(explicit, (8, 0x1150), "UI", b"1.2.3\0"),
        header(explicit, (8, 0x1199), "SQ", UNDEFINED),
        item(0xE000, inner.len() as u32),
        inner,
        item(0xE0DD, 0),
        item(0xE00D, 0),
        item(0xE0DD, 0),
    ]
    .concat()
}

#[test]
fn lengths_in_nested_sequences_of_either_vr_form_are_checked() {
    // An explicit 2-byte UI length cannot claim much: implicit VR's 4-byte
    // one can.
    let bytes = image(IMPLICIT, &[], &undefined_nesting(false, HUGE), &PIXELS, &[]);
    corrupt(
        "implicit.dcm",
        &bytes,
        &["(0008,1155)", "claims 1294814544 bytes, only 8 left in its item of sequence (0008,1199)"],
    );
    let bytes = image(EXPLICIT, &[], &undefined_nesting(true, 0xFFF0), &PIXELS, &[]);
    corrupt(
        "explicit.dcm",
        &bytes,
        &["(0008,1155)", "claims 65520 bytes, only 8 left in its item of sequence (0008,1199)"],
    );
    // Implicit VR: a defined-length sequence is known as one by the
    // dictionary, and walked.
    let inner = [header(false, (8, 0x1150), "UI", HUGE), b"1.2.3\0".to_vec()].concat();
    let item = [item(0xE000, inner.len() as u32), inner].concat();
    let sq = [header(false, (8, 0x1140), "SQ", item.len() as u32), item].concat();
    let bytes = image(IMPLICIT, &[], &sq, &PIXELS, &[]);
    corrupt(
        "defined.dcm",
        &bytes,
        &["(0008,1150)", "claims 1294814544 bytes, only 6 left in its item of sequence (0008,1140)"],
    );
    // The same files with lengths that fit load.
    for (explicit, syntax) in [(false, IMPLICIT), (true, EXPLICIT)] {
        let path = written("fits.dcm", &image(syntax, &[], &undefined_nesting(explicit, 8), &PIXELS, &[]));
        let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{syntax}: {e}"));
        assert_eq!(stored_values(&v), [1.0, 2.0, 3.0, 4.0]);
    }
}

#[test]
fn file_meta_and_fragment_lengths_are_checked() {
    // (0002,0013) SH in the meta group rewritten as (0002,0102) Private
    // Information OB, which dicom-object allocates whole.
    let mut bytes = std::fs::read(Path::new(FIXTURES).join("enhanced_mr.dcm")).unwrap_or_else(|e| panic!("{e}"));
    let i = at(&bytes, &[0x02, 0x00, 0x13, 0x00, b'S', b'H']);
    bytes.splice(i..i + 22, [header(true, (2, 0x102), "OB", HUGE), vec![0; 10]].concat());
    corrupt("meta.dcm", &bytes, &["file meta element (0002,0102) at byte 330", "claims 1294814544 bytes"]);
    // The second item of j2k.dcm's encapsulated pixel data (the first
    // fragment, after the offset table).
    let mut bytes = std::fs::read(Path::new(FIXTURES).join("j2k.dcm")).unwrap_or_else(|e| panic!("{e}"));
    let table = at(&bytes, &[0xE0, 0x7F, 0x10, 0x00, b'O', b'B', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF]) + 12;
    let fragment = table + 8 + u32::from_le_bytes(bytes[table + 4..table + 8].try_into().unwrap_or_default()) as usize;
    bytes[fragment + 4..fragment + 8].copy_from_slice(&HUGE.to_le_bytes());
    corrupt(
        "fragment.dcm",
        &bytes,
        &["pixel data fragment (FFFE,E000)", "claims 1294814544 bytes", "left in the file"],
    );
}

#[test]
fn deflated_data_sets_are_checked_as_they_inflate() {
    let path = written("deflated.dcm", &image(DEFLATED, &[], &undefined_nesting(true, 8), &PIXELS, &[]));
    let v = load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(stored_values(&v), [1.0, 2.0, 3.0, 4.0]);
    let after = header(true, (0x0700, 0x150E), "UN", HUGE);
    let bytes = image(DEFLATED, &[], &[], &PIXELS, &[after, vec![0; 6]].concat());
    corrupt("deflated.dcm", &bytes, &["(0700,150E)", "claims 1294814544 bytes, only 6 left in the inflated data set"]);
}

/// Found by the fuzzer: dicom-parser reads `len / 4` tags of an AT value
/// but counts `len` bytes read, so (0072,0060) AT of length 2 leaves it 2
/// bytes behind, and its next header, (524D,0009) from the bytes "MR" and
/// the next element's tag, claims `claim`, which the walk (reading a
/// (0009,0000) of `claim >> 16` bytes there) never saw.
fn desynchronised(claim: u32) -> Vec<u8> {
    let next = [0x0009u16.to_le_bytes(), [0, 0]].concat();
    let value = vec![0; (claim >> 16) as usize];
    let before =
        [element(false, (0x72, 0x60), "AT", b"MR"), next, (claim >> 16).to_le_bytes().to_vec(), value].concat();
    image(IMPLICIT, &[], &before, &PIXELS, &[])
}

#[test]
fn binary_values_of_a_partial_length_are_refused() {
    corrupt(
        "at.dcm",
        &desynchronised(UNDER_CAP),
        &["(0072,0060)", "has length 2, not a whole number of 4-byte AT values"],
    );
    // OW pixel data of an odd length (dicom-rs reads it as 16-bit words).
    let bytes = image(EXPLICIT, &[], &[], &PIXELS[..7], &[]);
    corrupt("odd.dcm", &bytes, &["(7FE0,0010)", "has length 7, not a whole number of 2-byte OW values"]);
    // A basic offset table that is not whole 4-byte offsets.
    let mut bytes = std::fs::read(Path::new(FIXTURES).join("j2k.dcm")).unwrap_or_else(|e| panic!("{e}"));
    let table = at(&bytes, &[0xE0, 0x7F, 0x10, 0x00, b'O', b'B', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF]) + 12;
    let len = u32::from_le_bytes(bytes[table + 4..table + 8].try_into().unwrap_or_default());
    bytes[table + 4..table + 8].copy_from_slice(&(len + 2).to_le_bytes());
    corrupt("table.dcm", &bytes, &["basic offset table (FFFE,E000)", "not a whole number of 4-byte offsets"]);
}

/// Sequences nested `depth` deep, each of defined length with one item,
/// the innermost holding one element; written from the outside in (each
/// level's length is the 20 bytes of the headers below it plus that
/// element).
fn nested_sequences(depth: usize) -> Vec<u8> {
    let inner = element(true, (8, 0x1150), "UI", b"1.2.3\0");
    let mut out = Vec::with_capacity(20 * depth + inner.len());
    for level in (0..depth).rev() {
        let below = (20 * level + inner.len()) as u32;
        out.extend(header(true, (8, 0x1140), "SQ", below + 8));
        out.extend(item(0xE000, below));
    }
    out.extend(inner);
    out
}

#[test]
fn sequences_nested_too_deep_are_refused_by_name() {
    let path = written("nested.dcm", &image(EXPLICIT, &[], &nested_sequences(64), &PIXELS, &[]));
    load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("64 levels: {e}"));
    let bytes = image(EXPLICIT, &[], &nested_sequences(65), &PIXELS, &[]);
    corrupt("deep.dcm", &bytes, &["sequence (0008,1140)", "nested deeper than 64 levels"]);
}

/// Every 4-byte window of each fixture set to a huge length in turn:
/// each load ends in a one-line error or a volume, and the process's peak
/// memory stays far below what one allocation of the claim would take.
#[test]
fn huge_lengths_anywhere_in_the_fixtures_are_never_allocated() {
    for file in ["enhanced_mr.dcm", "j2k.dcm", "rle/im001.dcm", "nopreamble.dcm", "bare.dcm", "classic_mf.dcm"] {
        let clean = std::fs::read(Path::new(FIXTURES).join(file)).unwrap_or_else(|e| panic!("{e}"));
        let path = written("flipped.dcm", &clean);
        // Patched in place (a truncating rewrite per window is slow on some
        // disks): the window set, the one before it restored.
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..clean.len() - 4 {
            use std::os::unix::fs::FileExt;
            let mut window = clean[i.saturating_sub(1)..i + 4].to_vec();
            window[i.min(1)..].copy_from_slice(&HUGE.to_le_bytes());
            f.write_all_at(&window, i.saturating_sub(1) as u64).unwrap_or_else(|e| panic!("{e}"));
            if let Err(e) = load(&path, &LoadOptions::default()) {
                assert!(!e.to_string().contains('\n'), "{file} at {i}: {e}");
            }
        }
    }
    assert!(peak_rss_mib(libc::RUSAGE_SELF) < 512, "peak {} MiB", peak_rss_mib(libc::RUSAGE_SELF));
}

/// The peak resident memory of this process or of its waited-for children.
fn peak_rss_mib(who: libc::c_int) -> i64 {
    // SAFETY: getrusage writes only the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(who, &mut usage) }, 0);
    usage.ru_maxrss / 1024
}

/// The child process's address-space cap (`ocray info` itself needs a
/// small part of it).
const CAP: u64 = 600_000_000;

/// `ocray info FILE` under an address-space cap of [`CAP`] and 60 s of CPU:
/// its exit status, stderr, and peak resident memory in MiB.
fn capped_info(path: &Path) -> (std::process::ExitStatus, String, i64) {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_ocray"));
    cmd.arg("info").arg(path).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped());
    // SAFETY: only setrlimit (async-signal-safe) runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            for (what, to) in [(libc::RLIMIT_AS, CAP), (libc::RLIMIT_CPU, 60)] {
                let lim = libc::rlimit { rlim_cur: to, rlim_max: to };
                if libc::setrlimit(what, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
            Ok(())
        });
    }
    // Reaped by wait4 below, not Child::wait: wait4 gives this child's
    // own peak memory.
    #[allow(clippy::zombie_processes)]
    let mut child = cmd.spawn().unwrap_or_else(|e| panic!("{e}"));
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap_or_else(|| panic!("no stderr")), &mut stderr)
        .unwrap_or_else(|e| panic!("{e}"));
    let (mut status, mut usage) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    // SAFETY: reaps our own child (its stderr is at its end), writing
    // only the two locals.
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t, "wait4: {}", std::io::Error::last_os_error());
    (std::process::ExitStatus::from_raw(status), stderr, usage.ru_maxrss / 1024)
}

#[test]
fn corrupt_lengths_fail_in_one_line_in_little_memory_under_a_cap() {
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("after.dcm", after_the_pixel_data(), "(0700,150E)"),
        ("nested.dcm", nested_claim(UNDER_CAP), "(0028,1053)"),
        ("implicit.dcm", image(IMPLICIT, &[], &undefined_nesting(false, UNDER_CAP), &PIXELS, &[]), "(0008,1155)"),
        ("at.dcm", desynchronised(UNDER_CAP), "(0072,0060)"),
        (
            "meta.dcm",
            image(EXPLICIT, &[header(true, (2, 0x102), "OB", UNDER_CAP), vec![0; 10]].concat(), &[], &PIXELS, &[]),
            "(0002,0102)",
        ),
        (
            "deflated.dcm",
            image(DEFLATED, &[], &[], &PIXELS, &[header(true, (0x0700, 0x150E), "UN", UNDER_CAP), vec![0; 6]].concat()),
            "(0700,150E)",
        ),
        // dicom-object builds nested sequences by recursion: 20,000 levels
        // would exhaust its stack.
        ("deep.dcm", image(EXPLICIT, &[], &nested_sequences(20_000), &PIXELS, &[]), "nested deeper than 64 levels"),
    ];
    for (name, bytes, needle) in cases {
        let path = written(name, &bytes);
        let (status, stderr, peak) = capped_info(&path);
        assert_eq!(status.code(), Some(2), "{name}: {status:?}, stderr {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: {stderr}");
        assert!(
            stderr.starts_with("ocray: error:") && stderr.contains(name) && stderr.contains(needle),
            "{name}: {stderr}"
        );
        assert!(peak < 100, "{name}: peak resident memory {peak} MiB");
    }
}

/// Found by the fuzzer: JPEG 2000 pixel data larger than Rows x Columns
/// say makes dicom-rs' adapter index past its buffer and panic. ocray turns
/// the panic into its error, and the panic's own report must not reach
/// stderr: one line, exit 2.
#[test]
fn a_decoder_panic_is_one_line_of_error() {
    let mut bytes = std::fs::read(Path::new(FIXTURES).join("j2k.dcm")).unwrap_or_else(|e| panic!("{e}"));
    let rows = at(&bytes, &[0x28, 0x00, 0x10, 0x00, b'U', b'S']) + 8;
    bytes[rows] -= 1;
    let path = written("rows.dcm", &bytes);
    let (status, stderr, _) = capped_info(&path);
    assert_eq!(status.code(), Some(2), "{status:?}, stderr {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("rows.dcm") && stderr.contains("the decoder failed (range end index"), "{stderr}");
}
