//! Image files: PNG quantisation and colour (RGB over the background vs
//! RGBA straight), `.npy` round trips and the conformance suite's files.

use std::path::{Path, PathBuf};

use ocray::image::Image;
use ocray::image_io::{quantize, read_npy, write_image, write_npy, write_png, ImageIoError};

/// A fresh folder for one test's files.
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ocray-image-io-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A 3 × 2 image with varied premultiplied pixels, one fully transparent
/// and one opaque.
fn sample() -> Image {
    Image {
        width: 3,
        height: 2,
        pixels: vec![
            [0.0, 0.0, 0.0, 0.0],
            [0.25, 0.125, 0.0625, 0.5],
            [0.9, 0.8, 0.7, 1.0],
            [0.1, 0.2, 0.3, 0.4],
            [1.2, -0.1, 0.5, 0.75],
            [0.01, 0.02, 0.03, 0.05],
        ],
    }
}

fn decode(path: &Path) -> image::DynamicImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn quantize_follows_spec_8() {
    assert_eq!(quantize(0.0), 0);
    assert_eq!(quantize(1.0), 255);
    assert_eq!(quantize(-0.5), 0);
    assert_eq!(quantize(7.0), 255);
    assert_eq!(quantize(f32::NAN), 0);
    assert_eq!(quantize(f32::INFINITY), 255);
    // Halves round up: 255 · 0.5 = 127.5 exactly.
    assert_eq!(quantize(0.5), 128);
    // Either side of the 0.5/255 boundary (f32 values, compared in f64).
    assert_eq!(quantize(0.499 / 255.0), 0);
    assert_eq!(quantize(0.501 / 255.0), 1);
    assert_eq!(quantize(254.499 / 255.0), 254);
    assert_eq!(quantize(254.501 / 255.0), 255);
    for k in 0..=255u8 {
        assert_eq!(quantize(f32::from(k) / 255.0), k);
    }
}

#[test]
fn png_rgb_is_colour_over_background() {
    let dir = temp_dir("rgb");
    let path = dir.join("img.png");
    let img = sample();
    let bg = [0.2, 0.4, 1.0];
    write_png(&path, &img, bg, false).expect("write");
    let png = decode(&path);
    assert_eq!(png.color(), image::ColorType::Rgb8);
    let rgb = png.to_rgb8();
    assert_eq!((rgb.width(), rgb.height()), (3, 2));
    let want = img.over_background(bg);
    for (i, p) in want.iter().enumerate() {
        let got = rgb.get_pixel((i % 3) as u32, (i / 3) as u32).0;
        assert_eq!(got, [quantize(p[0]), quantize(p[1]), quantize(p[2])], "pixel {i}");
    }
    // Spot checks by hand: transparent shows the background; pixel 1 is
    // 0.25 + 0.5·0.2 = 0.35 → 89, 0.125 + 0.2 = 0.325 → 83, 0.0625 + 0.5 → 143.
    assert_eq!(rgb.get_pixel(0, 0).0, [51, 102, 255]);
    assert_eq!(rgb.get_pixel(1, 0).0, [89, 83, 143]);
    // f32 0.9 and 0.7 lie just below, so 229.4999… and 178.4999… round down.
    assert_eq!(rgb.get_pixel(2, 0).0, [229, 204, 178]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn png_rgba_is_straight_colour_with_alpha() {
    let dir = temp_dir("rgba");
    let path = dir.join("img.png");
    let img = sample();
    write_png(&path, &img, [0.2, 0.4, 1.0], true).expect("write");
    let png = decode(&path);
    assert_eq!(png.color(), image::ColorType::Rgba8);
    let rgba = png.to_rgba8();
    let want = img.straight();
    for (i, p) in want.iter().enumerate() {
        let got = rgba.get_pixel((i % 3) as u32, (i / 3) as u32).0;
        assert_eq!(got, [quantize(p[0]), quantize(p[1]), quantize(p[2]), quantize(p[3])], "pixel {i}");
    }
    // Background ignored; transparent → all 0; pixel 1: 0.5, 0.25, 0.125, α 0.5.
    assert_eq!(rgba.get_pixel(0, 0).0, [0, 0, 0, 0]);
    assert_eq!(rgba.get_pixel(1, 0).0, [128, 64, 32, 128]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn npy_round_trip() {
    let dir = temp_dir("npy");
    let path = dir.join("img.npy");
    let img = sample();
    let bg = [0.2, 0.4, 1.0];
    write_npy(&path, &img, bg).expect("write");
    let bytes = std::fs::read(&path).expect("read");
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    assert_eq!((10 + header_len) % 64, 0, "data not 64-byte aligned");
    assert_eq!(bytes.len(), 10 + header_len + 3 * 2 * 4 * 4);
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).expect("ascii");
    assert!(header.contains("'descr': '<f4'") && header.contains("'shape': (2, 3, 4)"), "{header}");
    assert!(header.ends_with('\n'));

    let (shape, data) = read_npy(&path).expect("read back");
    assert_eq!(shape, vec![2, 3, 4]);
    let want: Vec<f32> = img.over_background(bg).into_iter().flatten().collect();
    // Bit for bit, unclamped (pixel 4 keeps 1.2 + 0.25·0.2 and −0.1 + 0.1).
    assert_eq!(
        data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert!(data[16] > 1.0);

    // write_image dispatches by extension, case-insensitively.
    let upper = dir.join("IMG.NPY");
    write_image(&upper, &img, bg, true).expect("write .NPY");
    assert_eq!(std::fs::read(&upper).expect("read"), bytes);
    let png = dir.join("img.png");
    write_image(&png, &img, bg, false).expect("write .png");
    assert_eq!(decode(&png).color(), image::ColorType::Rgb8);
    std::fs::remove_dir_all(&dir).ok();
}

/// Hand-made `.npy` bytes with a given header dict.
fn npy_bytes(major: u8, dict: &str, data: &[u8]) -> Vec<u8> {
    let mut out = b"\x93NUMPY".to_vec();
    out.extend([major, 0]);
    if major == 1 {
        out.extend((dict.len() as u16).to_le_bytes());
    } else {
        out.extend((dict.len() as u32).to_le_bytes());
    }
    out.extend(dict.as_bytes());
    out.extend(data);
    out
}

#[test]
fn npy_reads_f8_and_v2_and_rejects_others() {
    let dir = temp_dir("npy-read");
    let path = dir.join("a.npy");
    let f8: Vec<u8> = [1.5f64, -2.25, 1e-3].iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&path, npy_bytes(2, "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }\n", &f8))
        .expect("write");
    let (shape, data) = read_npy(&path).expect("f8 v2");
    assert_eq!(shape, vec![3]);
    assert_eq!(data, vec![1.5f32, -2.25, 1e-3f64 as f32]);

    let f4: Vec<u8> = [7.0f32].iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&path, npy_bytes(1, "{\"shape\": (), \"fortran_order\": False, \"descr\": \"<f4\"}", &f4))
        .expect("write");
    assert_eq!(read_npy(&path).expect("scalar"), (vec![], vec![7.0]));

    let cases: [(Vec<u8>, &str); 7] = [
        (npy_bytes(1, "{'descr': '>f4', 'fortran_order': False, 'shape': (1,), }", &f4), "dtype '>f4'"),
        (npy_bytes(1, "{'descr': '<i2', 'fortran_order': False, 'shape': (2,), }", &f4), "dtype '<i2'"),
        (npy_bytes(1, "{'descr': '<f4', 'fortran_order': True, 'shape': (1,), }", &f4), "Fortran"),
        (npy_bytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", &f4), "needs 2 values"),
        (npy_bytes(1, "{'descr': '<f4', 'shape': (1,), }", &f4), "fortran_order"),
        (npy_bytes(4, "{}", &[]), "version 4"),
        (b"PK\x03\x04 not numpy".to_vec(), "magic"),
    ];
    for (bytes, want) in cases {
        std::fs::write(&path, bytes).expect("write");
        let e = read_npy(&path).expect_err(want);
        assert!(matches!(e, ImageIoError::Npy { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.starts_with(&path.display().to_string()) && msg.contains(want), "{msg} lacks {want}");
    }
    std::fs::write(&path, &b"\x93NUMPY\x01\x00\xff\x00{"[..]).expect("write");
    assert!(read_npy(&path).is_err());
    let e = read_npy(&dir.join("missing.npy")).expect_err("missing");
    assert!(matches!(e, ImageIoError::Io { .. }) && e.to_string().contains("missing.npy"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_images_and_formats_are_errors() {
    let dir = temp_dir("bad");
    let img = sample();
    let e = write_image(&dir.join("x.jpg"), &img, [0.0; 3], false).expect_err("jpg");
    assert_eq!(
        e.to_string(),
        format!("{}: unknown image format '.jpg': use .png or .npy", dir.join("x.jpg").display())
    );
    let e = write_image(&dir.join("x"), &img, [0.0; 3], false).expect_err("none");
    assert!(e.to_string().contains("(no extension)"), "{e}");

    let short = Image { width: 4, height: 2, pixels: vec![[0.0; 4]; 3] };
    for name in ["s.png", "s.npy"] {
        let e = write_image(&dir.join(name), &short, [0.0; 3], false).expect_err("short");
        assert!(matches!(e, ImageIoError::BadImage { .. }), "{e:?}");
        assert!(!dir.join(name).exists());
    }
    let empty = Image::new(0, 0);
    assert!(write_png(&dir.join("e.png"), &empty, [0.0; 3], false).is_err());
    // An empty .npy is a valid array.
    write_npy(&dir.join("e.npy"), &empty, [0.0; 3]).expect("empty npy");
    assert_eq!(read_npy(&dir.join("e.npy")).expect("read"), (vec![0, 0, 4], vec![]));

    let e = write_png(&dir.join("no-such-dir").join("a.png"), &img, [0.0; 3], false).expect_err("no dir");
    assert!(e.to_string().contains("no-such-dir"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reads_conformance_expected_images() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance");
    let cases: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("cases.json")).expect("cases.json")).expect("JSON");
    let cases = cases["cases"].as_array().expect("cases");
    assert!(!cases.is_empty());
    for case in cases {
        let name = case["name"].as_str().expect("name");
        let path = root.join(case["expected"].as_str().expect("expected"));
        let (shape, data) = read_npy(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let w = case["image_width"].as_u64().expect("width") as usize;
        let h = case["image_height"].as_u64().expect("height") as usize;
        assert_eq!(shape, vec![h, w, 4], "{name}");
        assert_eq!(data.len(), h * w * 4);
        assert!(data.iter().all(|v| v.is_finite()), "{name}");
        // Alpha is 1 - T, in [0, 1].
        assert!(data.chunks(4).all(|p| (0.0..=1.0).contains(&p[3])), "{name}");
    }
}
