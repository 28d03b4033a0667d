//! End-to-end tests of the `ocray` command line: every command run as a
//! process, its exit code, stdout / stderr and the files it writes checked.
//!
//! Bad input must give exit code 2 and exactly one line on stderr
//! (`ocray: error: ...`) naming the file (where there is one) and the
//! problem; never a panic, a hang or a picture. Most cases use small
//! volumes written here into a fresh temp folder, which is also the
//! command's current directory (so a default `ocray.png` lands there).

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_ocray");

/// A command that has not ended after this long counts as a hang.
const HANG: Duration = Duration::from_secs(120);

/// A path under `../shared`.
fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel)
}

/// A fresh folder under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!("ocray-cli-{}-{n}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }

    fn path(&self) -> &Path {
        &self.0
    }

    /// `name` inside the folder.
    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// `name` inside the folder, as a `String` for the argument list.
    fn arg(&self, name: &str) -> String {
        self.join(name).to_str().expect("utf-8 temp path").to_string()
    }

    /// Writes `bytes` to `name`; returns the path as an argument.
    fn write(&self, name: &str, bytes: &[u8]) -> String {
        std::fs::write(self.join(name), bytes).expect("write temp file");
        self.arg(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What a finished command left.
#[derive(Debug)]
struct Run {
    /// The exit code (`None`: killed by a signal).
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Run {
    /// Asserts exit 0 and no panic; returns stdout.
    fn ok(&self) -> &str {
        self.no_panic();
        assert_eq!(self.code, Some(0), "expected success: {self:#?}");
        &self.stdout
    }

    fn no_panic(&self) {
        for text in [&self.stdout, &self.stderr] {
            assert!(!text.contains("panicked"), "a panic: {self:#?}");
            assert!(!text.contains("RUST_BACKTRACE"), "a panic: {self:#?}");
        }
    }

    /// Asserts SPEC's bad-input contract: exit 2, no panic, stderr exactly
    /// one line `ocray: error: ...` holding every one of `needles`
    /// (case-insensitive). Returns the line.
    fn input_error(&self, needles: &[&str]) -> &str {
        self.no_panic();
        assert_eq!(self.code, Some(2), "expected exit 2: {self:#?}");
        assert!(
            self.stderr.ends_with('\n') && self.stderr.lines().count() == 1,
            "expected exactly one line on stderr: {self:#?}"
        );
        let line = self.stderr.trim_end_matches('\n');
        assert!(line.starts_with("ocray: error: "), "expected 'ocray: error: ...': {line:?}");
        let lower = line.to_lowercase();
        for n in needles {
            assert!(lower.contains(&n.to_lowercase()), "stderr {line:?} does not contain {n:?}");
        }
        line
    }
}

/// Runs `ocray args...` with `dir` as the current directory; a command
/// still running after [`HANG`] is killed and fails the test.
fn ocray_in(dir: &Path, args: &[&str]) -> Run {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start ocray");
    let out = common::drain(child.stdout.take().expect("stdout"));
    let err = common::drain(child.stderr.take().expect("stderr"));
    let status = common::wait_or_kill(&mut child, HANG, &format!("ocray {args:?}"));
    Run { code: status.code(), stdout: out.join().expect("stdout reader"), stderr: err.join().expect("stderr reader") }
}

/// Runs `ocray args...` in `dir`.
fn ocray(dir: &TempDir, args: &[&str]) -> Run {
    ocray_in(dir.path(), args)
}

// ---------------------------------------------------------------------------
// Test volumes and files.

/// Width, height and depth of the small test volume.
const DIMS: [usize; 3] = [16, 12, 10];

/// A 16x12x10 u8 volume: 0 outside a ball of 200 around the centre.
fn ball_u8() -> Vec<u8> {
    let [nx, ny, nz] = DIMS;
    let mut v = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let d = |i: usize, n: usize| (i as f64 - (n as f64 - 1.0) / 2.0).powi(2);
                let r2 = d(x, nx) + d(y, ny) + d(z, nz);
                v.push(if r2 <= 16.0 { 200 } else { 0 });
            }
        }
    }
    v
}

/// Writes the ball as `ball_16x12x10_uint8.raw` (dims and type in the name).
fn ball_raw(dir: &TempDir) -> String {
    dir.write("ball_16x12x10_uint8.raw", &ball_u8())
}

/// Gzip of `bytes`.
fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).expect("gzip");
    e.finish().expect("gzip")
}

/// A little-endian NIfTI-1 single file (`n+1`) of u8 voxels.
fn nifti_u8(dims: [i16; 3], voxels: &[u8]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [3, dims[0], dims[1], dims[2], 1, 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes()); // datatype uint8
    h[72..74].copy_from_slice(&8i16.to_le_bytes()); // bitpix
    for i in 0..4 {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend_from_slice(voxels);
    h
}

/// An attached NRRD of u8 voxels with `encoding`; `payload` as stored.
fn nrrd_u8(sizes: &str, encoding: &str, payload: &[u8]) -> Vec<u8> {
    let mut f =
        format!("NRRD0004\n# ocray cli test\ntype: uchar\ndimension: 3\nsizes: {sizes}\nencoding: {encoding}\n\n")
            .into_bytes();
    f.extend_from_slice(payload);
    f
}

/// A SPEC JSON TF with opacity rising from 0 to 0.5.
const GOOD_TF: &str = r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 0.5]]}"#;

/// Decodes a PNG written by a command.
fn decode(path: &Path) -> image::DynamicImage {
    image::open(path).unwrap_or_else(|e| panic!("decode {}: {e}", path.display()))
}

/// The `.npy` header dict as text and the data length after the header.
fn npy_header(path: &Path) -> (String, usize) {
    let bytes = std::fs::read(path).expect("read .npy");
    assert_eq!(&bytes[..6], b"\x93NUMPY", "not a .npy file");
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
    };
    let dict = String::from_utf8(bytes[start..start + len].to_vec()).expect("ascii header");
    (dict, bytes.len() - start - len)
}

/// The largest channel of a pixel.
fn brightness(img: &image::RgbImage, x: u32, y: u32) -> u8 {
    img.get_pixel(x, y).0.into_iter().max().unwrap_or(0)
}

// ---------------------------------------------------------------------------
// render: the default scene and the output formats.

#[test]
fn render_without_arguments_writes_the_default_scene() {
    let dir = TempDir::new("default");
    let run = ocray(&dir, &["render"]);
    let out = run.ok();
    assert!(out.contains("render time"), "no render time: {out}");
    assert!(out.contains("samples/s"), "no samples/s: {out}");
    assert!(out.contains("ocray.png"), "does not name the output: {out}");
    let png = dir.join("ocray.png");
    assert!(std::fs::metadata(&png).expect("ocray.png").len() > 0);
    let img = decode(&png);
    assert_eq!((img.width(), img.height()), (256, 256));
    assert_eq!(img.color(), image::ColorType::Rgb8);
    let rgb = img.to_rgb8();
    // The phantom sits in the middle on a black background.
    for (x, y) in [(0, 0), (255, 0), (0, 255), (255, 255)] {
        assert_eq!(brightness(&rgb, x, y), 0, "corner ({x}, {y}) is not black");
    }
    let centre_lit =
        (118..138).flat_map(|y| (118..138).map(move |x| (x, y))).filter(|&(x, y)| brightness(&rgb, x, y) > 10).count();
    assert!(centre_lit > 100, "the centre is (nearly) black: {centre_lit} lit pixels");
    let lit = rgb.pixels().filter(|p| p.0.iter().any(|&c| c > 0)).count();
    assert!(lit > 256 * 256 / 10, "only {lit} pixels are not black");
}

#[test]
fn render_small_volume_to_png() {
    let dir = TempDir::new("small");
    let vol = ball_raw(&dir);
    let out = dir.arg("ball.png");
    let stdout = ocray(&dir, &["render", &vol, "-o", &out]).ok().to_string();
    assert!(stdout.contains("16x12x10"), "{stdout}");
    assert!(stdout.contains("render time") && stdout.contains("samples/s"), "{stdout}");
    let img = decode(Path::new(&out));
    assert_eq!((img.width(), img.height()), (16, 12));
    let rgb = img.to_rgb8();
    assert_eq!(brightness(&rgb, 0, 0), 0, "corner not black");
    assert_eq!(brightness(&rgb, 15, 11), 0, "corner not black");
    assert!(brightness(&rgb, 8, 6) > 20, "centre is black");
}

#[test]
fn dims_and_dtype_options_replace_the_file_name() {
    let dir = TempDir::new("dims");
    let vol = dir.write("plain.bin", &ball_u8());
    let out = dir.arg("a.png");
    let run = ocray(&dir, &["render", &vol, "--dims", "16", "12", "10", "--dtype", "u8", "-o", &out]);
    run.ok();
    let img = decode(Path::new(&out));
    assert_eq!((img.width(), img.height()), (16, 12));
}

#[test]
fn each_view_gives_its_image_size() {
    // SPEC 3: +-z -> X x Y, +-x -> Y x Z, +-y -> Z x X.
    let dir = TempDir::new("views");
    let vol = ball_raw(&dir);
    for (view, w, h) in [("+z", 16, 12), ("-z", 16, 12), ("+x", 12, 10), ("-x", 12, 10), ("+y", 10, 16), ("-y", 10, 16)]
    {
        let out = dir.arg("v.png");
        let flag = format!("--view={view}");
        ocray(&dir, &["render", &vol, &flag, "--shading", "off", "-o", &out]).ok();
        let img = decode(Path::new(&out));
        assert_eq!((img.width(), img.height()), (w, h), "view {view}");
        assert!(brightness(&img.to_rgb8(), w / 2, h / 2) > 20, "view {view}: centre black");
    }
}

#[test]
fn view_takes_a_hyphen_value_with_or_without_equals() {
    let dir = TempDir::new("view-hyphen");
    let vol = ball_raw(&dir);
    let a = dir.arg("a.npy");
    let b = dir.arg("b.npy");
    for (args, out) in [(vec!["--view=-z"], &a), (vec!["--view", "-z"], &b)] {
        let mut all = vec!["render", vol.as_str(), "--json", "-o", out.as_str()];
        all.extend(args.iter().copied());
        let stdout = ocray(&dir, &all).ok().to_string();
        let json: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
        assert_eq!(json["view"], "-z", "{args:?}: {stdout}");
    }
    assert_eq!(std::fs::read(&a).expect("a.npy"), std::fs::read(&b).expect("b.npy"), "--view=-z and --view -z differ");
}

#[test]
fn negative_lo_with_equals_is_accepted() {
    let dir = TempDir::new("lo");
    let vol = ball_raw(&dir);
    let out = dir.arg("lo.png");
    let run =
        ocray(&dir, &["render", &vol, "--lo=-1000", "--hi", "300", "--tf-preset", "grey-ramp", "--json", "-o", &out]);
    let json: serde_json::Value = serde_json::from_str(run.ok().trim()).expect("JSON");
    assert_eq!(json["lo"].as_f64(), Some(-1000.0));
    assert_eq!(json["hi"].as_f64(), Some(300.0));
    // With lo = -1000 the empty voxels (0) sit at s ~ 0.77: no black corners.
    let rgb = decode(Path::new(&out)).to_rgb8();
    assert!(brightness(&rgb, 0, 0) > 0, "the empty space should be lit now");
}

#[test]
fn negative_numbers_without_equals_are_accepted() {
    let dir = TempDir::new("lo2");
    let vol = ball_raw(&dir);
    let (a, b) = (dir.arg("a.npy"), dir.arg("b.npy"));
    ocray(&dir, &["render", &vol, "--lo", "-1000", "--hi", "300", "-o", &a]).ok();
    ocray(&dir, &["render", &vol, "--lo=-1000", "--hi=300", "-o", &b]).ok();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn info_presets_and_devices_print_json() {
    let dir = TempDir::new("json");
    let vol = ball_raw(&dir);
    let info: serde_json::Value =
        serde_json::from_str(ocray(&dir, &["info", &vol, "--json"]).ok().trim()).expect("JSON");
    assert_eq!(info["dims"], serde_json::json!([16, 12, 10]));
    assert_eq!(info["dtype"], "u8");
    let counts: u64 = info["histogram"]["counts"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).sum();
    assert_eq!(counts, 16 * 12 * 10);
    assert!(info["min"].as_f64().unwrap() <= info["mean"].as_f64().unwrap());
    assert_eq!(info["stored_max"], info["max"]);
    let presets: serde_json::Value =
        serde_json::from_str(ocray(&dir, &["presets", "--json"]).ok().trim()).expect("JSON");
    assert!(presets["presets"].as_array().unwrap().iter().any(|p| p["name"] == "ct-bone"));
    let devices = ocray(&dir, &["devices", "--json"]);
    if devices.code == Some(0) {
        let d: serde_json::Value = serde_json::from_str(devices.stdout.trim()).expect("JSON");
        assert!(d["devices"].is_array());
    }
}

#[test]
fn a_one_slice_view_warns_that_the_picture_is_empty() {
    let dir = TempDir::new("oneslice");
    let vol = dir.write("flat_16x12x1_uint8.raw", &[200u8; 16 * 12]);
    let out = dir.arg("flat.png");
    let run = ocray(&dir, &["render", &vol, "-o", &out]);
    run.ok();
    assert_eq!(run.stderr.lines().count(), 1, "{}", run.stderr);
    assert!(run.stderr.starts_with("ocray: warning: ") && run.stderr.contains("one slice thick"), "{}", run.stderr);
    // Along another axis there are cells: no warning.
    let run = ocray(&dir, &["render", &vol, "--view", "+x", "-o", &out]);
    run.ok();
    assert!(run.stderr.is_empty(), "{}", run.stderr);
}

#[test]
fn png16_writes_sixteen_bits_and_every_png_is_tagged_srgb() {
    let dir = TempDir::new("png16");
    let vol = ball_raw(&dir);
    let (p8, p16) = (dir.arg("a.png"), dir.arg("b.png"));
    ocray(&dir, &["render", &vol, "-o", &p8]).ok();
    ocray(&dir, &["render", &vol, "--png16", "-o", &p16]).ok();
    let read = |p: &str| {
        let mut r = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap())).read_info().unwrap();
        assert!(r.info().srgb.is_some(), "{p}: no sRGB chunk");
        let depth = r.info().bit_depth;
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let n = r.next_frame(&mut buf).unwrap().buffer_size();
        buf.truncate(n);
        (depth, buf)
    };
    let (d8, b8) = read(&p8);
    let (d16, b16) = read(&p16);
    assert_eq!((d8, d16), (png::BitDepth::Eight, png::BitDepth::Sixteen));
    assert_eq!(b16.len(), 2 * b8.len());
    // Each 16-bit value rounds to its 8-bit one.
    for (v8, v16) in b8.iter().zip(b16.chunks_exact(2)) {
        let v = u16::from_be_bytes([v16[0], v16[1]]) as f64 / 257.0;
        assert!((v - *v8 as f64).abs() <= 0.5 + 1e-9, "{v8} vs {v}");
    }
}

#[test]
fn repeated_outputs_are_all_written() {
    let dir = TempDir::new("outputs");
    let vol = ball_raw(&dir);
    let (a, b, c) = (dir.arg("a.png"), dir.arg("b.npy"), dir.arg("c.PNG"));
    let stdout = ocray(&dir, &["render", &vol, "-o", &a, "--output", &b, "-o", &c]).ok().to_string();
    for p in [&a, &b, &c] {
        assert!(std::fs::metadata(p).map(|m| m.len() > 0).unwrap_or(false), "{p} missing");
        assert!(stdout.contains(&format!("wrote {p}")), "{stdout}");
    }
    assert_eq!(
        std::fs::read(&a).expect("a.png"),
        std::fs::read(&c).expect("c.PNG"),
        "the two PNGs of one render differ"
    );
}

#[test]
fn json_summary_is_one_line_with_the_settings() {
    let dir = TempDir::new("json");
    let vol = ball_raw(&dir);
    let (a, b) = (dir.arg("a.png"), dir.arg("b.npy"));
    let run = ocray(
        &dir,
        &[
            "render",
            &vol,
            "--json",
            "-N",
            "3",
            "--correction",
            "classic",
            "--view=+x",
            "--shading",
            "off",
            "--background",
            "0.1,0.2,0.3",
            "--threads",
            "1",
            "-o",
            &a,
            "-o",
            &b,
        ],
    );
    let stdout = run.ok();
    assert_eq!(stdout.lines().count(), 1, "not one line: {stdout:?}");
    let j: serde_json::Value = serde_json::from_str(stdout.trim()).expect("valid JSON");
    assert_eq!(j["command"], "render");
    assert_eq!(j["dims"], serde_json::json!([16, 12, 10]));
    assert_eq!(j["dtype"], "u8");
    assert_eq!(j["N"], 3);
    assert_eq!(j["correction"], "classic");
    assert_eq!(j["view"], "+x");
    assert_eq!(j["shading"], false);
    assert_eq!(j["ert"], true);
    assert_eq!(j["threads"], 1);
    assert_eq!(j["backend"], "cpu");
    assert_eq!(j["tf"], "preset:auto");
    assert_eq!(j["lo"].as_f64(), Some(0.0));
    assert_eq!(j["hi"].as_f64(), Some(255.0));
    let bg: Vec<f64> =
        j["background"].as_array().expect("background").iter().map(|v| v.as_f64().expect("number")).collect();
    assert_eq!(bg.len(), 3);
    for (got, want) in bg.iter().zip([0.1, 0.2, 0.3]) {
        assert!((got - want).abs() < 1e-6, "background {bg:?}");
    }
    assert_eq!((j["width"].as_u64(), j["height"].as_u64()), (Some(12), Some(10)));
    let secs = j["seconds"].as_f64().expect("seconds");
    assert!((0.0..60.0).contains(&secs), "seconds {secs}");
    assert!(j["samples_per_s"].as_f64().expect("samples_per_s") >= 0.0);
    // SPEC samples: (n_a - 1) * N * pixels along x (16 points).
    assert_eq!(j["samples"].as_u64(), Some(15 * 3 * 12 * 10));
    assert_eq!(j["outputs"], serde_json::json!([a, b]));
}

#[test]
fn rgba_writes_an_rgba_png() {
    let dir = TempDir::new("rgba");
    let vol = ball_raw(&dir);
    let (rgba, rgb) = (dir.arg("rgba.png"), dir.arg("rgb.png"));
    ocray(&dir, &["render", &vol, "--rgba", "-o", &rgba]).ok();
    ocray(&dir, &["render", &vol, "-o", &rgb]).ok();
    let img = decode(Path::new(&rgba));
    assert_eq!(img.color(), image::ColorType::Rgba8);
    let px = img.to_rgba8();
    assert_eq!(px.get_pixel(0, 0).0[3], 0, "empty corner should be transparent");
    assert!(px.get_pixel(8, 6).0[3] > 0, "centre should be opaque-ish");
    assert_eq!(decode(Path::new(&rgb)).color(), image::ColorType::Rgb8);
}

#[test]
fn npy_output_has_height_width_4() {
    let dir = TempDir::new("npy");
    let vol = ball_raw(&dir);
    let out = dir.arg("img.npy");
    ocray(&dir, &["render", &vol, "-o", &out]).ok();
    let (dict, data) = npy_header(Path::new(&out));
    assert!(dict.contains("'shape': (12, 16, 4)"), "header {dict:?}");
    assert!(dict.contains("'descr': '<f4'"), "header {dict:?}");
    assert!(dict.contains("'fortran_order': False"), "header {dict:?}");
    assert_eq!(data, 12 * 16 * 4 * 4);
    // A view along x: (Z, Y, 4).
    ocray(&dir, &["render", &vol, "--view", "-x", "-o", &out]).ok();
    let (dict, _) = npy_header(Path::new(&out));
    assert!(dict.contains("'shape': (10, 12, 4)"), "header {dict:?}");
}

#[test]
fn tf_file_and_presets_render() {
    let dir = TempDir::new("tf-ok");
    let vol = ball_raw(&dir);
    let tf = dir.write("tf.json", GOOD_TF.as_bytes());
    let out = dir.arg("tf.png");
    let run = ocray(&dir, &["render", &vol, "--tf", &tf, "--json", "-o", &out]);
    let j: serde_json::Value = serde_json::from_str(run.ok().trim()).expect("JSON");
    assert_eq!(j["tf"], tf.as_str());
    assert!(brightness(&decode(Path::new(&out)).to_rgb8(), 8, 6) > 20);
    for preset in ["grey-ramp", "phantom", "ct-bone", "mri-brain", "engine"] {
        let run = ocray(&dir, &["render", &vol, "--tf-preset", preset, "-N", "1", "--shading", "off", "-o", &out]);
        run.ok();
    }
}

#[test]
fn nifti_gz_and_nrrd_gzip_render() {
    let dir = TempDir::new("formats");
    let ball = ball_u8();
    let nii = dir.write("ball.nii.gz", &gzip(&nifti_u8([16, 12, 10], &ball)));
    let nrrd = dir.write("ball.nrrd", &nrrd_u8("16 12 10", "gzip", &gzip(&ball)));
    let raw = ball_raw(&dir);
    let mut images = Vec::new();
    for (i, vol) in [&raw, &nii, &nrrd].into_iter().enumerate() {
        let out = dir.arg(&format!("f{i}.npy"));
        ocray(&dir, &["render", vol, "-o", &out]).ok();
        images.push(std::fs::read(&out).expect("npy"));
    }
    assert_eq!(images[0], images[1], "raw and NIfTI renders differ");
    assert_eq!(images[0], images[2], "raw and NRRD renders differ");
}

// ---------------------------------------------------------------------------
// info, presets, conformance.

#[test]
fn info_on_tooth() {
    let dir = TempDir::new("info");
    let tooth = shared("data/tooth.nrrd");
    let out = ocray(&dir, &["info", tooth.to_str().expect("utf-8")]).ok().to_string();
    assert!(out.contains("103 x 94 x 161"), "{out}");
    assert!(out.contains("tooth.nrrd"), "{out}");
}

#[test]
fn info_on_a_small_raw() {
    let dir = TempDir::new("info-raw");
    let vol = ball_raw(&dir);
    let out = ocray(&dir, &["info", &vol]).ok().to_string();
    assert!(out.contains("16 x 12 x 10 (1920 voxels)"), "{out}");
    assert!(out.contains("type:     u8"), "{out}");
    assert!(out.contains("range:    0 .. 200"), "{out}");
}

#[test]
fn presets_lists_every_preset() {
    let dir = TempDir::new("presets");
    let out = ocray(&dir, &["presets"]).ok().to_string();
    let names: Vec<&str> = out.lines().filter_map(|l| l.split_whitespace().next()).collect();
    for p in ["grey-ramp", "phantom", "ct-bone", "mri-brain", "engine"] {
        assert!(names.contains(&p), "{p} missing from {out}");
    }
}

#[test]
fn conformance_suite_passes_on_cpu() {
    let dir = TempDir::new("conf");
    let cases = shared("conformance/cases.json");
    let run = ocray(&dir, &["conformance", cases.to_str().expect("utf-8"), "--backend", "cpu"]);
    let out = run.ok();
    assert_eq!(out.lines().last(), Some("93 passed, 0 failed"), "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("PASS ")).count(), 93);
    assert!(!out.contains("FAIL"), "{out}");
}

/// A one-case suite from the real suite's first case, paths made absolute;
/// `edit` changes the case.
fn one_case_suite(dir: &TempDir, edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let path = shared("conformance/cases.json");
    let text = std::fs::read_to_string(&path).expect("cases.json");
    let mut suite: serde_json::Value = serde_json::from_str(&text).expect("cases.json is JSON");
    let mut case = suite["cases"][0].clone();
    for key in ["volume", "tf", "expected"] {
        let rel = case[key].as_str().expect("path").to_string();
        case[key] = shared(&format!("conformance/{rel}")).to_str().expect("utf-8").into();
    }
    edit(&mut case);
    suite["cases"] = serde_json::json!([case]);
    dir.write("cases.json", suite.to_string().as_bytes())
}

#[test]
fn conformance_copy_of_one_case_passes() {
    let dir = TempDir::new("conf-one");
    let cases = one_case_suite(&dir, |_| {});
    let out = ocray(&dir, &["conformance", &cases]).ok().to_string();
    assert_eq!(out.lines().last(), Some("1 passed, 0 failed"), "{out}");
}

#[test]
fn conformance_with_a_perturbed_expected_image_fails() {
    let dir = TempDir::new("conf-bad");
    // Copy the expected image and add 0.5 to the middle value.
    let probe = one_case_suite(&dir, |_| {});
    let suite: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&probe).expect("read")).expect("JSON");
    let expected = suite["cases"][0]["expected"].as_str().expect("path").to_string();
    let mut npy = std::fs::read(&expected).expect("expected .npy");
    let header = 10 + u16::from_le_bytes([npy[8], npy[9]]) as usize;
    let mid = header + ((npy.len() - header) / 8) * 4;
    let v = f32::from_le_bytes([npy[mid], npy[mid + 1], npy[mid + 2], npy[mid + 3]]) + 0.5;
    npy[mid..mid + 4].copy_from_slice(&v.to_le_bytes());
    let bad = dir.write("perturbed.npy", &npy);
    let cases = one_case_suite(&dir, |c| c["expected"] = bad.clone().into());
    let run = ocray(&dir, &["conformance", &cases, "--backend", "cpu"]);
    run.no_panic();
    assert_ne!(run.code, Some(0), "a failing suite exits 0: {run:#?}");
    assert!(run.stdout.contains("FAIL"), "{run:#?}");
    assert_eq!(run.stdout.lines().last(), Some("0 passed, 1 failed"), "{run:#?}");
}

#[test]
fn conformance_with_an_all_nan_expected_image_fails() {
    let dir = TempDir::new("conf-nan");
    let probe = one_case_suite(&dir, |_| {});
    let suite: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&probe).expect("read")).expect("JSON");
    let expected = suite["cases"][0]["expected"].as_str().expect("path").to_string();
    let mut npy = std::fs::read(&expected).expect("expected .npy");
    let header = 10 + u16::from_le_bytes([npy[8], npy[9]]) as usize;
    for v in npy[header..].chunks_exact_mut(4) {
        v.copy_from_slice(&f32::NAN.to_le_bytes());
    }
    let bad = dir.write("nan.npy", &npy);
    let cases = one_case_suite(&dir, |c| c["expected"] = bad.clone().into());
    let run = ocray(&dir, &["conformance", &cases, "--backend", "cpu"]);
    run.no_panic();
    assert_eq!(run.code, Some(1), "{run:#?}");
    assert!(run.stdout.contains("non-finite"), "{run:#?}");
    assert_eq!(run.stdout.lines().last(), Some("0 passed, 1 failed"), "{run:#?}");
}

#[test]
fn conformance_with_zero_tolerance_fails_on_drift() {
    let dir = TempDir::new("conf-tol");
    let cases = one_case_suite(&dir, |c| c["tolerance"] = 0.0.into());
    let run = ocray(&dir, &["conformance", &cases]);
    run.no_panic();
    assert_ne!(run.code, Some(0), "{run:#?}");
    assert!(run.stdout.contains("FAIL"), "{run:#?}");
}

#[test]
fn conformance_bad_input() {
    let dir = TempDir::new("conf-input");
    let missing = dir.arg("nope.json");
    ocray(&dir, &["conformance", &missing]).input_error(&["nope.json"]);
    let not_json = dir.write("cases.json", b"{ not json");
    ocray(&dir, &["conformance", &not_json]).input_error(&["cases.json", "not a conformance suite"]);
    let cases = shared("conformance/cases.json");
    ocray(&dir, &["conformance", cases.to_str().expect("utf-8"), "--backend", "metal"])
        .input_error(&["unknown backend", "metal"]);
}

// ---------------------------------------------------------------------------
// Bad input: exit 2, one line naming the file and the problem, no picture.

/// Runs `render vol extra... -o OUT` and checks the one-line error and that
/// no image was written.
fn render_error(dir: &TempDir, vol: &str, extra: &[&str], needles: &[&str]) -> String {
    let out = dir.arg("must-not-exist.png");
    let mut args = vec!["render", vol];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", &out]);
    let run = ocray(dir, &args);
    let line = run.input_error(needles).to_string();
    assert!(!Path::new(&out).exists(), "an image was written for bad input: {args:?}");
    line
}

#[test]
fn truncated_raw() {
    let dir = TempDir::new("trunc");
    let vol = dir.write("short_16x12x10_uint8.raw", &ball_u8()[..1919]);
    render_error(&dir, &vol, &[], &["short_16x12x10_uint8.raw", "truncated", "1920", "1919"]);
    let empty = dir.write("empty_16x12x10_uint8.raw", b"");
    render_error(&dir, &empty, &[], &["empty_16x12x10_uint8.raw", "truncated"]);
}

#[test]
fn oversized_raw() {
    let dir = TempDir::new("over");
    let mut bytes = ball_u8();
    bytes.push(0);
    let vol = dir.write("long_16x12x10_uint8.raw", &bytes);
    render_error(&dir, &vol, &[], &["long_16x12x10_uint8.raw", "oversized", "1921"]);
}

#[test]
fn dims_that_do_not_match_the_file() {
    let dir = TempDir::new("dims-bad");
    let vol = dir.write("plain.bin", &ball_u8());
    render_error(&dir, &vol, &["--dims", "16", "12", "11", "--dtype", "u8"], &["plain.bin", "truncated", "16x12x11"]);
    render_error(&dir, &vol, &["--dims", "16", "12", "9", "--dtype", "u8"], &["plain.bin", "oversized", "16x12x9"]);
    // 1920 bytes are 960 u16 voxels, not 1920.
    render_error(&dir, &vol, &["--dims", "16", "12", "10", "--dtype", "u16"], &["plain.bin", "truncated"]);
    render_error(&dir, &vol, &["--dims", "16", "0", "10", "--dtype", "u8"], &["plain.bin", "at least 1"]);
    render_error(
        &dir,
        &vol,
        &["--dims", "18446744073709551615", "2", "1", "--dtype", "u8"],
        &["plain.bin", "too large"],
    );
    render_error(&dir, &vol, &["--dims", "100000", "100000", "100000", "--dtype", "u8"], &["plain.bin", "truncated"]);
    render_error(&dir, &vol, &["--dtype", "u8"], &["plain.bin", "--dims"]);
    render_error(&dir, &vol, &["--dims", "16", "12", "10"], &["plain.bin", "--dtype"]);
    render_error(
        &dir,
        &vol,
        &["--dims", "16", "12", "10", "--dtype", "u8", "--header", "5000"],
        &["plain.bin", "header"],
    );
    render_error(
        &dir,
        &vol,
        &["--dims", "16", "12", "10", "--dtype", "u8", "--header", "1"],
        &["plain.bin", "truncated"],
    );
}

#[test]
fn nrrd_sizes_that_do_not_match_the_data() {
    let dir = TempDir::new("nrrd-dims");
    let ball = ball_u8();
    let short = dir.write("short.nrrd", &nrrd_u8("16 12 11", "raw", &ball));
    render_error(&dir, &short, &[], &["short.nrrd", "truncated"]);
    let long = dir.write("long.nrrd", &nrrd_u8("16 12 9", "raw", &ball));
    render_error(&dir, &long, &[], &["long.nrrd", "trailing data"]);
    let two_d = dir.write("flat.nrrd", &nrrd_u8("16 12", "raw", &ball));
    render_error(&dir, &two_d, &[], &["flat.nrrd", "sizes"]);
    let not_nrrd = dir.write("text.nrrd", b"hello\n");
    render_error(&dir, &not_nrrd, &[], &["text.nrrd", "not a NRRD file"]);
}

#[test]
fn nifti_dims_that_do_not_match_the_data() {
    let dir = TempDir::new("nii-dims");
    let ball = ball_u8();
    let nii = dir.write("short.nii", &nifti_u8([16, 12, 11], &ball));
    render_error(&dir, &nii, &[], &["short.nii", "truncated"]);
    let header_only = dir.write("tiny.nii", &nifti_u8([16, 12, 10], &[])[..100]);
    render_error(&dir, &header_only, &[], &["tiny.nii", "truncated"]);
}

#[test]

fn nrrd_huge_sizes_with_little_data() {
    let dir = TempDir::new("huge-nrrd");
    let nrrd = dir.write("huge.nrrd", &nrrd_u8("30000 30000 30000", "raw", &[0; 64]));
    // A claim of 25 TiB: refused by the memory check before any read.
    render_error(&dir, &nrrd, &[], &["huge.nrrd", "needs", "of memory"]);
}

#[test]

fn nifti_huge_dims_with_little_data() {
    let dir = TempDir::new("huge-nii");
    let nii = dir.write("huge.nii.gz", &gzip(&nifti_u8([32767, 32767, 32767], &[0; 64])));
    render_error(&dir, &nii, &[], &["huge.nii.gz", "needs", "of memory"]);
}

#[test]

fn raw_options_that_contradict_a_header_are_rejected() {
    let dir = TempDir::new("nrrd-opts");
    let nrrd = dir.write("ball.nrrd", &nrrd_u8("16 12 10", "raw", &ball_u8()));
    render_error(&dir, &nrrd, &["--dims", "1", "2", "3"], &["ball.nrrd", "--dims"]);
    render_error(&dir, &nrrd, &["--dtype", "f32"], &["ball.nrrd", "--dtype"]);
    render_error(&dir, &nrrd, &["--header", "100"], &["ball.nrrd", "--header"]);
    let nii = dir.write("ball.nii", &nifti_u8([16, 12, 10], &ball_u8()));
    render_error(&dir, &nii, &["--dims", "16", "12", "11"], &["ball.nii", "--dims"]);
}

#[test]
fn paraview_features_read_differently_give_a_warning() {
    let dir = TempDir::new("pv-warn");
    let vol = ball_raw(&dir);
    let tf = dir
        .write("pv.json", br#"[{"RGBPoints": [0, 0, 0, 0, 255, 1, 1, 1], "Points": [0, 0, 0.3, 0, 255, 1, 0.5, 0]}]"#);
    let out = dir.arg("pv.png");
    let run = ocray(&dir, &["render", &vol, "--tf", &tf, "-o", &out]);
    run.ok();
    assert!(run.stderr.contains("ocray: warning:") && run.stderr.contains("pv.json"), "{run:#?}");
    assert!(run.stderr.contains("midpoint"), "{run:#?}");
    assert!(brightness(&decode(Path::new(&out)).to_rgb8(), 8, 6) > 20);
}

#[test]
fn unknown_dtype() {
    let dir = TempDir::new("dtype");
    let vol = dir.write("plain.bin", &ball_u8());
    render_error(&dir, &vol, &["--dims", "16", "12", "10", "--dtype", "u32"], &["plain.bin", "unknown dtype", "u32"]);
    let named = dir.write("vol_8x8x30_int32.raw", &ball_u8());
    render_error(&dir, &named, &[], &["vol_8x8x30_int32.raw", "unknown dtype", "int32"]);
    let run = ocray(&dir, &["info", &vol, "--dims", "16", "12", "10", "--dtype", "complex"]);
    run.input_error(&["plain.bin", "unknown dtype", "complex"]);
}

#[test]
fn nan_or_infinity_in_a_float_volume() {
    let dir = TempDir::new("nan");
    for (bad, word) in [(f32::NAN, "NaN"), (f32::INFINITY, "inf"), (f32::NEG_INFINITY, "-inf")] {
        let mut v = vec![0.5f32; 4 * 4 * 4];
        v[1 + 4 * (2 + 4 * 3)] = bad;
        let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
        let vol = dir.write("vol_4x4x4_float32.raw", &bytes);
        let line = render_error(&dir, &vol, &[], &["vol_4x4x4_float32.raw", word, "(1, 2, 3)"]);
        assert!(line.contains("finite"), "{line}");
        ocray(&dir, &["info", &vol]).input_error(&["vol_4x4x4_float32.raw", word]);
    }
}

#[test]
fn bad_transfer_functions() {
    let dir = TempDir::new("tf-bad");
    let vol = ball_raw(&dir);
    let cases: [(&str, &str, &[&str]); 7] = [
        ("unsorted.json", r#"{"points": [[0.5, 0, 0, 0, 0], [0.2, 1, 1, 1, 1]]}"#, &["sorted", "point 2"]),
        ("empty.json", r#"{"points": []}"#, &["no control points"]),
        ("range.json", r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1.5]]}"#, &["outside [0, 1]", "opacity"]),
        ("range-s.json", r#"{"points": [[0, 0, 0, 0, 0], [1.2, 1, 1, 1, 1]]}"#, &["outside [0, 1]"]),
        ("notjson.json", r#"{"points": [[0, 0, 0, 0, 0],"#, &["not JSON"]),
        ("nan.json", r#"{"points": [[0, 0, 0, 0, NaN]]}"#, &["not JSON"]),
        ("blank.json", "", &["not JSON"]),
    ];
    for (name, text, needles) in cases {
        let tf = dir.write(name, text.as_bytes());
        let mut all = vec![name];
        all.extend_from_slice(needles);
        render_error(&dir, &vol, &["--tf", &tf], &all);
    }
    // Valid JSON that is no TF, a missing TF, and a ParaView map with lo == hi.
    let other = dir.write("other.json", br#"{"colours": [1, 2]}"#);
    render_error(&dir, &vol, &["--tf", &other], &["other.json", "RGBPoints"]);
    let missing = dir.arg("missing-tf.json");
    render_error(&dir, &vol, &["--tf", &missing], &["missing-tf.json", "cannot read"]);
    let pv = dir.write("pv.json", br#"{"RGBPoints": [0, 0, 0, 0, 255, 1, 1, 1]}"#);
    render_error(&dir, &vol, &["--tf", &pv, "--lo", "10", "--hi", "10"], &["pv.json", "lo == hi"]);
}

#[test]
fn a_bad_volume_is_named_before_a_bad_tf() {
    // The TF of a u8 raw file is read before its voxels (to make the tables
    // while they load); its error still waits for the volume's.
    let dir = TempDir::new("tf-order");
    let tf = dir.write("unsorted.json", br#"{"points": [[0.5, 0, 0, 0, 0], [0.2, 1, 1, 1, 1]]}"#);
    let short = dir.write("short_16x12x10_uint8.raw", &ball_u8()[..1919]);
    let line = render_error(&dir, &short, &["--tf", &tf], &["short_16x12x10_uint8.raw", "truncated"]);
    assert!(!line.contains("unsorted.json"), "{line}");
    // A good volume: the TF's error.
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--tf", &tf, "-N", "5", "--shading", "off"], &["unsorted.json", "sorted"]);
}

#[test]
fn oversampling_zero_or_too_large() {
    let dir = TempDir::new("n0");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["-N", "0"], &["-N", "at least 1"]);
    render_error(&dir, &vol, &["--oversample", "0"], &["at least 1"]);
    render_error(&dir, &vol, &["-N", "5000"], &["too large"]);
    // The default scene too (its N defaults to 5).
    let out = dir.arg("x.png");
    ocray(&dir, &["render", "-N", "0", "-o", &out]).input_error(&["at least 1"]);
}

#[test]
fn corrupt_gzip() {
    let dir = TempDir::new("gzip");
    let ball = ball_u8();
    let good = gzip(&nifti_u8([16, 12, 10], &ball));
    let nrrd_good = gzip(&ball);

    // A damaged CRC in the trailer.
    let mut crc = good.clone();
    let n = crc.len();
    crc[n - 8] ^= 0xff;
    let f = dir.write("crc.nii.gz", &crc);
    render_error(&dir, &f, &[], &["crc.nii.gz", "corrupt gzip"]);

    // Garbage in the middle of the deflate stream.
    let mut mid = good.clone();
    for b in &mut mid[20..40] {
        *b ^= 0x5a;
    }
    let f = dir.write("mid.nii.gz", &mid);
    render_error(&dir, &f, &[], &["mid.nii.gz"]);

    // Cut short.
    let f = dir.write("cut.nii.gz", &good[..good.len() / 2]);
    render_error(&dir, &f, &[], &["cut.nii.gz"]);

    // Not gzip at all.
    let f = dir.write("plain.nii.gz", b"this is not gzip data, just text");
    render_error(&dir, &f, &[], &["plain.nii.gz", "gzip"]);

    // NRRD with gzip encoding.
    let mut bad = nrrd_good.clone();
    let n = bad.len();
    bad[n - 8] ^= 0xff;
    let f = dir.write("crc.nrrd", &nrrd_u8("16 12 10", "gzip", &bad));
    render_error(&dir, &f, &[], &["crc.nrrd", "corrupt gzip"]);
    let f = dir.write("cut.nrrd", &nrrd_u8("16 12 10", "gzip", &nrrd_good[..nrrd_good.len() / 2]));
    render_error(&dir, &f, &[], &["cut.nrrd"]);

    // info reads the same way.
    let f = dir.arg("crc.nii.gz");
    ocray(&dir, &["info", &f]).input_error(&["crc.nii.gz", "corrupt gzip"]);
}

#[test]
fn unknown_backend() {
    let dir = TempDir::new("backend");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--backend", "metal"], &["unknown backend", "metal"]);
    // The Vulkan backend exists; its pipeline modes other than fused do not yet.
    render_error(&dir, &vol, &["--backend", "vulkan", "--gpu-mode", "warp"], &["--gpu-mode", "warp"]);
}

#[test]
fn unknown_preset() {
    let dir = TempDir::new("preset");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--tf-preset", "rainbow"], &["unknown preset", "rainbow"]);
}

#[test]
fn unknown_view() {
    let dir = TempDir::new("view");
    let vol = ball_raw(&dir);
    for v in ["--view=+w", "--view=z", "--view=", "--view=-Z"] {
        render_error(&dir, &vol, &[v], &["unknown view"]);
    }
    render_error(&dir, &vol, &["--view", "diagonal"], &["unknown view", "diagonal"]);
}

#[test]
fn bad_background() {
    let dir = TempDir::new("bg");
    let vol = ball_raw(&dir);
    for bg in ["1,0", "2,0,0", "a,b,c", "0,0,0,0", "-0.5,0,0", "nan,0,0", ""] {
        let flag = format!("--background={bg}");
        render_error(&dir, &vol, &[&flag], &["--background"]);
    }
}

#[test]
fn unknown_image_format() {
    let dir = TempDir::new("jpg");
    let vol = ball_raw(&dir);
    let jpg = dir.arg("out.jpg");
    let run = ocray(&dir, &["render", &vol, "-o", &jpg]);
    run.input_error(&["out.jpg", "unknown image format"]);
    assert!(!dir.join("out.jpg").exists());
    // A good output before the bad one is not written either.
    let png = dir.arg("first.png");
    let run = ocray(&dir, &["render", &vol, "-o", &png, "-o", "noext"]);
    run.input_error(&["noext", "unknown image format"]);
    assert!(!dir.join("first.png").exists());
}

#[test]
fn output_into_a_missing_folder() {
    let dir = TempDir::new("outdir");
    let vol = ball_raw(&dir);
    let out = dir.arg("no/such/dir/out.png");
    ocray(&dir, &["render", &vol, "-o", &out]).input_error(&["out.png"]);
}

#[test]
fn threads_zero() {
    let dir = TempDir::new("threads");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--threads", "0"], &["--threads", "between 1 and"]);
}

#[test]
fn non_finite_lo_hi() {
    let dir = TempDir::new("lo-nan");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--lo=nan"], &["finite"]);
    render_error(&dir, &vol, &["--hi=inf"], &["finite"]);
}

#[test]
fn bad_spacing() {
    let dir = TempDir::new("spacing");
    let vol = ball_raw(&dir);
    render_error(&dir, &vol, &["--spacing", "1", "0", "1"], &["ball_16x12x10_uint8.raw", "spacing"]);
    render_error(&dir, &vol, &["--spacing", "1", "1", "nan"], &["ball_16x12x10_uint8.raw", "spacing"]);
}

#[test]
fn missing_files() {
    let dir = TempDir::new("missing");
    for name in ["nope.nrrd", "nope.nii.gz", "nope.nii", "nope_16x12x10_uint8.raw"] {
        let path = dir.arg(name);
        render_error(&dir, &path, &[], &[name, "No such file"]);
        ocray(&dir, &["info", &path]).input_error(&[name, "No such file"]);
    }
    let path = dir.arg("nope.raw");
    render_error(&dir, &path, &["--dims", "16", "12", "10", "--dtype", "u8"], &["nope.raw", "No such file"]);
}

#[test]

fn missing_raw_file_without_dims_says_it_is_missing() {
    let dir = TempDir::new("missing-raw");
    let path = dir.arg("scan.raw");
    render_error(&dir, &path, &[], &["scan.raw", "No such file"]);
}

#[test]

fn argument_errors_are_one_line() {
    let dir = TempDir::new("clap");
    let vol = ball_raw(&dir);
    let cases: [(&[&str], &str); 5] = [
        (&["render", &vol, "-N", "abc"], "abc"),
        (&["render", &vol, "--shading", "maybe"], "maybe"),
        (&["render", &vol, "--dims", "16", "12"], "--dims"),
        (&["render", &vol, "--threads", "-3"], "-3"),
        (&["frobnicate"], "frobnicate"),
    ];
    for (args, needle) in cases {
        ocray(&dir, args).input_error(&[needle]);
    }
}

#[test]
fn argument_errors_exit_2_without_a_panic() {
    // The part of the contract clap keeps: exit 2 and the bad value named.
    let dir = TempDir::new("clap2");
    let vol = ball_raw(&dir);
    let cases: [(&[&str], &str); 6] = [
        (&["render", &vol, "-N", "abc"], "abc"),
        (&["render", &vol, "--shading", "maybe"], "maybe"),
        (&["render", &vol, "--endian", "middle"], "middle"),
        (&["render", &vol, "--dims", "16", "12"], "--dims"),
        (&["render", &vol, "--tf", "a.json", "--tf-preset", "engine"], "--tf"),
        (&["frobnicate"], "frobnicate"),
    ];
    for (args, needle) in cases {
        let run = ocray(&dir, args);
        run.no_panic();
        assert_eq!(run.code, Some(2), "{args:?}: {run:#?}");
        assert!(run.stderr.contains(needle), "{args:?}: {run:#?}");
        assert!(run.stdout.is_empty(), "{args:?}: {run:#?}");
    }
    assert!(!dir.join("ocray.png").exists());
}

#[test]
fn help_and_version_exit_0() {
    let dir = TempDir::new("help");
    let out = ocray(&dir, &["--help"]).ok().to_string();
    for cmd in ["render", "info", "conformance", "presets"] {
        assert!(out.contains(cmd), "{out}");
    }
    let out = ocray(&dir, &["render", "--help"]).ok().to_string();
    assert!(out.contains("--view") && out.contains("--lo"), "{out}");
    let out = ocray(&dir, &["--version"]).ok().to_string();
    assert!(out.contains(env!("CARGO_PKG_VERSION")), "{out}");
}

// ---------------------------------------------------------------------------
// The Vulkan backend from the command line (lavapipe in CI).

#[test]
fn vulkan_render_writes_profile_and_trace() {
    let dir = TempDir::new("vk-profile");
    let vol = ball_raw(&dir);
    for mode in ["fused", "slices"] {
        let (png, prof, trace) = (dir.arg("vk.png"), dir.arg("p.json"), dir.arg("t.json"));
        let run = ocray(
            &dir,
            &[
                "render",
                &vol,
                "-N",
                "3",
                "--backend",
                "vulkan",
                "--gpu-mode",
                mode,
                "--validate",
                "--profile",
                &prof,
                "--trace",
                &trace,
                "-o",
                &png,
            ],
        );
        let out = run.ok();
        assert!(out.contains("gpu time on"), "{out}");
        let p: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&prof).unwrap()).unwrap();
        let stages = p["stages"].as_array().unwrap();
        assert!(stages.iter().any(|s| s["stage"] == if mode == "fused" { "march" } else { "composite" }), "{p}");
        assert!(p["wall_s"].as_f64().unwrap() >= p["gpu_s"].as_f64().unwrap());
        let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
        assert!(t["traceEvents"].as_array().unwrap().iter().all(|e| e["ph"] == "X"));
        // Same picture as the CPU backend (8-bit PNG: equal after rounding, or one level apart).
        let cpu_png = dir.arg("cpu.png");
        ocray(&dir, &["render", &vol, "-N", "3", "-o", &cpu_png]).ok();
        let (a, b) = (image::open(&png).unwrap().to_rgb8(), image::open(&cpu_png).unwrap().to_rgb8());
        assert!(a.pixels().zip(b.pixels()).all(|(x, y)| (0..3).all(|c| x[c].abs_diff(y[c]) <= 1)), "{mode}");
    }
}

#[test]
fn vulkan_budget_too_small_and_cpu_profile_are_errors() {
    let dir = TempDir::new("vk-budget");
    let vol = ball_raw(&dir);
    // 1 MiB is plenty for the fused path here; a volume's worth of budget errors are in tests/vulkan.rs.
    ocray(&dir, &["render", &vol, "--backend", "vulkan", "--gpu-memory", "1", "-o", &dir.arg("a.png")]).ok();
    render_error(&dir, &vol, &["--backend", "vulkan", "--gpu-memory", "0"], &["--gpu-memory", "at least 1"]);
    render_error(&dir, &vol, &["--profile", "p.json"], &["--profile", "vulkan"]);
}

#[test]
fn devices_lists_a_usable_device() {
    let dir = TempDir::new("devices");
    let out = ocray(&dir, &["devices"]).ok().to_string();
    // A line that says "usable" alone: "not usable: ..." must not count.
    assert!(out.lines().any(|l| l.trim() == "usable"), "{out}");
    assert!(out.contains("timestamps"), "{out}");
}

#[test]
fn a_closed_stdout_is_not_a_panic() {
    // `ocray info VOLUME | head -1`: the reader goes away before ocray writes.
    let vol = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/engine_256x256x128_uint8.raw");
    let mut child = Command::new(BIN)
        .arg("info")
        .arg(&vol)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start ocray");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait for ocray");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

// ---------------------------------------------------------------------------
// Oblique views (SPEC 7).

/// Reads an `.npy` written by `render -o X.npy` as (height, width, pixels).
fn npy_pixels(path: &Path) -> (usize, usize, Vec<[f32; 4]>) {
    let (shape, data) = ocray::image_io::read_npy(path).expect("npy");
    let px = data.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    (shape[0], shape[1], px)
}

#[test]
fn view_dir_and_angles_render_the_same_oblique_image() {
    let dir = TempDir::new("oblique");
    let vol = ball_raw(&dir);
    let (a, e) = (30.0f64, 20.0f64);
    let d = [
        e.to_radians().cos() * a.to_radians().cos(),
        e.to_radians().cos() * a.to_radians().sin(),
        e.to_radians().sin(),
    ];
    let vd = format!("--view-dir={},{},{}", d[0], d[1], d[2]);
    let one = dir.arg("dir.npy");
    ocray(&dir, &["render", &vol, &vd, "-N", "3", "-o", &one]).ok();
    let two = dir.arg("angles.npy");
    ocray(&dir, &["render", &vol, "--azimuth", "30", "--elevation", "20", "-N", "3", "-o", &two]).ok();
    let (h, w, p1) = npy_pixels(Path::new(&one));
    let (h2, w2, p2) = npy_pixels(Path::new(&two));
    assert_eq!((h, w), (h2, w2));
    assert!(p1.iter().zip(&p2).all(|(a, b)| (0..4).all(|k| (a[k] - b[k]).abs() <= 1e-6)));
    // Principal axis x (cos 20° cos 30° is the largest): the image is
    // wider than the volume's Y and not the axis view's size.
    assert!(p1.iter().any(|p| p[3] > 0.5), "the ball is visible");
    assert_ne!((w, h), (12, 10));
}

#[test]
fn negative_view_dir_with_equals_and_summary_names_the_direction() {
    let dir = TempDir::new("oblique-neg");
    let vol = ball_raw(&dir);
    let out = dir.arg("n.png");
    let run = ocray(&dir, &["render", &vol, "--view-dir=-1,0.2,0.3", "--json", "-o", &out]);
    let v: serde_json::Value = serde_json::from_str(run.ok().trim()).expect("json");
    assert_eq!(v["view"], "-1,0.2,0.3");
    // The space form works too.
    ocray(&dir, &["render", &vol, "--view-dir", "-1,0.2,0.3", "-o", &out]).ok();
}

#[test]
fn camera_options_with_an_axis_view_mean_that_axis_direction() {
    let dir = TempDir::new("oblique-axis");
    let vol = ball_raw(&dir);
    let (a, b) = (dir.arg("a.npy"), dir.arg("b.npy"));
    ocray(&dir, &["render", &vol, "--view", "+x", "--size", "20,15", "-o", &a]).ok();
    ocray(&dir, &["render", &vol, "--view-dir", "1,0,0", "--size", "20,15", "-o", &b]).ok();
    let (h, w, pa) = npy_pixels(Path::new(&a));
    assert_eq!((w, h), (20, 15));
    assert_eq!(pa, npy_pixels(Path::new(&b)).2);
    // --view-dir along an axis, no other option: the axis view itself.
    let (c, d) = (dir.arg("c.npy"), dir.arg("d.npy"));
    ocray(&dir, &["render", &vol, "--view", "-y", "-o", &c]).ok();
    ocray(&dir, &["render", &vol, "--view-dir=0,-2,0", "-o", &d]).ok();
    assert_eq!(npy_pixels(Path::new(&c)), npy_pixels(Path::new(&d)));
    // A larger pixel spacing gives a smaller image.
    let e = dir.arg("e.npy");
    ocray(&dir, &["render", &vol, "--pixel-spacing", "2", "--opacity-unit-distance", "3", "-o", &e]).ok();
    let (h, w, _) = npy_pixels(Path::new(&e));
    assert_eq!((w, h), (8, 6));
}

#[test]
fn bad_camera_options_are_one_line_errors() {
    let dir = TempDir::new("oblique-bad");
    let vol = ball_raw(&dir);
    let cases: [(&[&str], &[&str]); 12] = [
        (&["--view", "+z", "--view-dir", "1,1,1"], &["--view"]),
        (&["--view-dir", "1,1,1", "--azimuth", "10"], &["--view-dir", "--azimuth"]),
        (&["--view", "+x", "--elevation", "10"], &["--view"]),
        (&["--view-dir", "0,0,0"], &["--view-dir", "zero"]),
        (&["--view-dir", "1,nan,0"], &["--view-dir"]),
        (&["--view-dir", "1,2"], &["--view-dir", "x,y,z"]),
        (&["--up", "0,0,5", "--view-dir", "0,0,1"], &["--up", "parallel"]),
        (&["--elevation", "90"], &["--elevation", "--up"]),
        (&["--size", "0,10"], &["--size"]),
        (&["--size", "ten,10"], &["--size"]),
        (&["--pixel-spacing", "-1"], &["--pixel-spacing"]),
        (&["--opacity-unit-distance", "0"], &["--opacity-unit-distance"]),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["render", vol.as_str(), "-o", "x.png"];
        args.extend_from_slice(extra);
        ocray(&dir, &args).input_error(needles);
        assert!(!dir.join("x.png").exists(), "{extra:?} wrote a picture");
    }
}

#[test]
fn conformance_runs_the_oblique_suite() {
    let dir = TempDir::new("oblique-conf");
    let suite = shared("conformance/oblique/cases.json");
    let out = ocray(&dir, &["conformance", suite.to_str().unwrap(), "--backend", "cpu"]).ok().to_string();
    assert!(out.trim_end().ends_with("25 passed, 0 failed"), "{out}");
}

#[test]
fn an_unwritable_stderr_does_not_panic() {
    let dir = TempDir::new("devfull");
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    let status = Command::new(BIN)
        .args(["render", "no-such-volume.raw"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(full))
        .status()
        .expect("run ocray");
    assert_eq!(status.code(), Some(2), "bad input still exits 2 when stderr is full");
}

#[test]
fn control_characters_in_names_stay_on_one_line() {
    let dir = TempDir::new("ctrl");
    let run = ocray(&dir, &["render", "bad\nname\u{1b}[31m.raw"]);
    let line = run.input_error(&["bad\\nname\\x1b[31m.raw"]);
    assert!(!line.contains('\u{1b}'));
    let run = ocray(&dir, &["render", "--view", "+q\nz"]);
    run.input_error(&["+q\\nz"]);
}

// ---------------------------------------------------------------------------
// Outputs: checked before rendering, never an input, written all or none.

#[test]
fn outputs_never_overwrite_an_input() {
    let dir = TempDir::new("out-input");
    let vol = ball_raw(&dir);
    let before = std::fs::read(&vol).expect("volume");
    let tf = dir.write("tf.json", br#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 0.5]]}"#);
    let tf_before = std::fs::read(&tf).expect("tf");
    // Renamed to .png so the extension check passes: the same inode.
    let link = dir.join("hard.png");
    std::fs::hard_link(&vol, &link).expect("hard link");
    let link = link.to_str().unwrap().to_string();
    ocray(&dir, &["render", &vol, "-o", &link]).input_error(&["hard.png", "one of the inputs"]);
    let sym = dir.join("sym.png");
    std::os::unix::fs::symlink(&vol, &sym).expect("symlink");
    ocray(&dir, &["render", &vol, "-o", sym.to_str().unwrap()]).input_error(&["sym.png", "link"]);
    let tf_link = dir.join("tf-link.json");
    std::fs::hard_link(&tf, &tf_link).expect("hard link");
    ocray(&dir, &["render", &vol, "--tf", &tf, "--backend", "vulkan", "--profile", tf_link.to_str().unwrap()])
        .input_error(&["tf-link.json", "one of the inputs"]);
    assert_eq!(std::fs::read(&vol).expect("volume"), before);
    assert_eq!(std::fs::read(&tf).expect("tf"), tf_before);
}

#[test]
fn bad_outputs_are_refused_before_rendering() {
    let dir = TempDir::new("out-bad");
    let vol = ball_raw(&dir);
    let a = dir.arg("a.png");
    ocray(&dir, &["render", &vol, "-o", &a, "-o", &a]).input_error(&["a.png", "twice"]);
    assert!(!dir.join("a.png").exists());
    let missing = dir.arg("no/such/folder.png");
    ocray(&dir, &["render", &vol, "-o", &a, "-o", &missing]).input_error(&["folder.png", "folder does not exist"]);
    assert!(!dir.join("a.png").exists(), "the first output was written although the second was bad");
    std::fs::create_dir(dir.join("d.png")).unwrap();
    ocray(&dir, &["render", &vol, "-o", &dir.arg("d.png")]).input_error(&["d.png", "folder"]);
    let fifo = dir.join("f.png");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    ocray(&dir, &["render", &vol, "-o", fifo.to_str().unwrap()]).input_error(&["f.png", "not a regular file"]);
    ocray(&dir, &["render", &vol, "--backend", "vulkan", "--profile", &dir.arg("p.txt")])
        .input_error(&["p.txt", ".json"]);
}

#[test]
fn a_failed_write_keeps_the_earlier_file_and_leaves_no_temporary() {
    // A file-size limit (with SIGXFSZ ignored, writes fail with EFBIG)
    // stands in for a full disk.
    let dir = TempDir::new("out-full");
    let vol = ball_raw(&dir);
    let out = dir.join("big.npy");
    std::fs::write(&out, b"the earlier file").unwrap();
    let script = format!("trap '' XFSZ; ulimit -f 1; exec {BIN} render {vol} -o {}", out.display());
    let run = Command::new("bash").args(["-c", &script]).current_dir(dir.path()).output().expect("bash");
    assert_eq!(run.status.code(), Some(2), "{run:?}");
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("big.npy") && !err.contains(".ocray-"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"the earlier file");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert!(left.iter().all(|n| !n.to_string_lossy().contains(".ocray-")), "temporary left: {left:?}");
}

#[test]
fn sigterm_exits_143_and_leaves_the_earlier_file() {
    let dir = TempDir::new("out-term");
    std::fs::write(dir.join("ocray.png"), b"earlier").unwrap();
    // The default scene at a high N, nothing skipped or stopped, renders
    // for tens of seconds on one thread.
    let mut child = Command::new(BIN)
        .args(["render", "-N", "1024", "--ert", "off", "--skipping", "off", "--threads", "1"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start");
    std::thread::sleep(Duration::from_millis(1000));
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{status:?}");
    assert_eq!(std::fs::read(dir.join("ocray.png")).unwrap(), b"earlier");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

// ---------------------------------------------------------------------------
// No output lands on any file a load reads: a header's data files, a
// NIfTI pair's other half, a series' DICOM files, the TF file.

/// Asserts that `args` is refused as writing onto an input: exit 2, one
/// line naming the output and the input (`needles`), and every file in
/// `dir` as it was, none added.
fn refused_onto_an_input(dir: &TempDir, args: &[&str], needles: &[&str]) {
    let before = common::snapshot(dir.path());
    let mut all = vec!["one of the inputs"];
    all.extend_from_slice(needles);
    ocray(dir, args).input_error(&all);
    assert!(common::snapshot(dir.path()) == before, "{args:?} changed or added a file");
}

/// 8x8x8 u8 voxels (a ramp), for the detached headers.
const DATA: [u8; 512] = {
    let mut d = [0u8; 512];
    let mut i = 0;
    while i < 512 {
        d[i] = (i / 2) as u8;
        i += 1;
    }
    d
};

#[test]
fn a_detached_nrrd_data_file_is_never_an_output() {
    let dir = TempDir::new("onto-nrrd");
    dir.write("data.png", &DATA);
    let h =
        dir.write("h.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: data.png\n");
    // Directly, by its name from the current folder.
    refused_onto_an_input(&dir, &["render", &h, "-o", "data.png"], &["data.png", "read for", "h.nrrd"]);
    // Through a hard link and a symbolic link to it.
    std::fs::hard_link(dir.join("data.png"), dir.join("hard.png")).unwrap();
    refused_onto_an_input(&dir, &["render", &h, "-o", "hard.png"], &["hard.png", "data.png"]);
    std::os::unix::fs::symlink("data.png", dir.join("sym.npy")).unwrap();
    refused_onto_an_input(&dir, &["render", &h, "-o", "ok.png", "-o", "sym.npy"], &["sym.npy", "link", "data.png"]);
    // The header names it through a link: the file behind it is guarded.
    std::os::unix::fs::symlink("data.png", dir.join("via.raw")).unwrap();
    let h2 =
        dir.write("h2.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: via.raw\n");
    refused_onto_an_input(&dir, &["render", &h2, "-o", "data.png"], &["data.png", "via.raw"]);
    // `--profile` and `--trace` onto a data file (checked before the
    // backend is made, so this needs no GPU).
    dir.write("d.json", &DATA);
    let h3 =
        dir.write("h3.nhdr", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: d.json\n");
    for flag in ["--profile", "--trace"] {
        let args = ["render", &h3, "--backend", "vulkan", flag, "d.json", "-o", "ok.png"];
        refused_onto_an_input(&dir, &args, &["d.json", "read for", "h3.nhdr"]);
    }
}

#[test]
fn listed_and_patterned_data_files_are_never_outputs() {
    let dir = TempDir::new("onto-lists");
    for z in 0..8 {
        dir.write(&format!("s{z}.png"), &DATA[z * 64..(z + 1) * 64]);
    }
    let list = dir.write(
        "list.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: LIST\ns0.png\ns1.png\ns2.png\ns3.png\ns4.png\ns5.png\ns6.png\ns7.png\n",
    );
    refused_onto_an_input(&dir, &["render", &list, "-o", "s5.png"], &["s5.png", "list.nhdr"]);
    let pattern = dir.write(
        "pat.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: s%d.png 0 7 1\n",
    );
    refused_onto_an_input(&dir, &["render", &pattern, "-o", "s7.png"], &["s7.png", "pat.nhdr"]);
    // A data file as the second of two outputs: neither is written.
    refused_onto_an_input(&dir, &["render", &pattern, "-o", "a.png", "-o", "s0.png"], &["s0.png", "pat.nhdr"]);
}

#[test]
fn metaimage_data_files_are_never_outputs() {
    let dir = TempDir::new("onto-mhd");
    dir.write("m.npy", &DATA);
    let head = "ObjectType = Image\nNDims = 3\nDimSize = 8 8 8\nElementType = MET_UCHAR\n";
    let one = dir.write("one.mhd", format!("{head}ElementDataFile = m.npy\n").as_bytes());
    refused_onto_an_input(&dir, &["render", &one, "-o", "m.npy"], &["m.npy", "one.mhd"]);
    for z in 0..8 {
        dir.write(&format!("z{z}.png"), &DATA[z * 64..(z + 1) * 64]);
    }
    let names: String = (0..8).map(|z| format!("z{z}.png\n")).collect();
    let list = dir.write("list.mhd", format!("{head}ElementDataFile = LIST\n{names}").as_bytes());
    refused_onto_an_input(&dir, &["render", &list, "-o", "z3.png"], &["z3.png", "list.mhd"]);
    let pattern = dir.write("pat.mhd", format!("{head}ElementDataFile = z%d.png 0 7 1\n").as_bytes());
    refused_onto_an_input(&dir, &["render", &pattern, "-o", "z6.png"], &["z6.png", "pat.mhd"]);
}

#[test]
fn the_other_half_of_a_nifti_pair_is_never_an_output() {
    let dir = TempDir::new("onto-pair");
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    std::fs::copy(fixtures.join("nifti1_pair_f32.hdr"), dir.join("pair.hdr")).unwrap();
    std::fs::copy(fixtures.join("nifti1_pair_f32.img"), dir.join("pair.img")).unwrap();
    // The names a pair's halves have are no image names: through links.
    std::fs::hard_link(dir.join("pair.img"), dir.join("img.png")).unwrap();
    std::fs::hard_link(dir.join("pair.hdr"), dir.join("hdr.png")).unwrap();
    refused_onto_an_input(&dir, &["render", &dir.arg("pair.hdr"), "-o", "img.png"], &["img.png", "pair.img"]);
    refused_onto_an_input(&dir, &["render", &dir.arg("pair.img"), "-o", "hdr.png"], &["hdr.png", "pair.hdr"]);
}

#[test]
fn the_files_of_a_dicom_series_are_never_outputs() {
    let dir = TempDir::new("onto-dicom");
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dicom");
    // A series folder; one slice named like an image (the scan goes by
    // the content, not the name).
    std::fs::create_dir(dir.join("series")).unwrap();
    for (from, to) in [("im001.dcm", "im001.dcm"), ("im002.dcm", "im002.png"), ("im003.dcm", "im003.dcm")] {
        std::fs::copy(fixtures.join("rle").join(from), dir.join("series").join(to)).unwrap();
    }
    let series = dir.arg("series");
    refused_onto_an_input(&dir, &["render", &series, "-o", "series/im002.png"], &["im002.png", "read for", "series"]);
    std::fs::hard_link(dir.join("series/im003.dcm"), dir.join("slice.npy")).unwrap();
    refused_onto_an_input(&dir, &["render", &series, "-o", "slice.npy"], &["slice.npy", "im003.dcm"]);
    // A DICOMDIR given as the volume: the files of the folder it indexes.
    let copy = Command::new("cp").arg("-r").arg(fixtures.join("dicomdir")).arg(dir.path()).status().unwrap();
    assert!(copy.success());
    let mut slices = vec![];
    let mut stack = vec![dir.join("dicomdir/PT000000")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                slices.push(e.path());
            }
        }
    }
    slices.sort();
    let slice = slices.first().expect("a file under the DICOMDIR");
    std::fs::hard_link(slice, dir.join("dd.png")).unwrap();
    let shown = slice.file_name().unwrap().to_str().unwrap();
    refused_onto_an_input(&dir, &["render", &dir.arg("dicomdir/DICOMDIR"), "-o", "dd.png"], &["dd.png", shown]);
}

#[test]
fn the_tf_file_is_never_an_output() {
    let dir = TempDir::new("onto-tf");
    let vol = ball_raw(&dir);
    // A TF's format is in its content: any name reads.
    let tf = dir.write("colours.png", br#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 0.5]]}"#);
    refused_onto_an_input(&dir, &["render", &vol, "--tf", &tf, "-o", "colours.png"], &["colours.png"]);
    std::fs::hard_link(dir.join("colours.png"), dir.join("hard.npy")).unwrap();
    refused_onto_an_input(&dir, &["render", &vol, "--tf", &tf, "-o", "hard.npy"], &["hard.npy", "colours.png"]);
}

// ---------------------------------------------------------------------------
// Inputs that never end.

#[test]
fn fifos_and_devices_are_refused_as_inputs() {
    let dir = TempDir::new("fifo");
    let fifo = dir.join("vol_16x12x10_uint8.raw");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    let f = fifo.to_str().unwrap();
    ocray(&dir, &["render", f]).input_error(&["vol_16x12x10_uint8.raw", "fifo"]);
    let vol = ball_raw(&dir);
    ocray(&dir, &["render", &vol, "--tf", f]).input_error(&["fifo"]);
    ocray(&dir, &["render", &vol, "--tf", "/dev/zero"]).input_error(&["/dev/zero", "device"]);
    ocray(&dir, &["conformance", "/dev/zero"]).input_error(&["/dev/zero", "device"]);
    let link = dir.join("slice.dcm");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    ocray(&dir, &["render", link.to_str().unwrap()]).input_error(&["slice.dcm", "device"]);
    // A detached NRRD header pointing at an endless stream.
    let nhdr = dir.write(
        "zero.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: /dev/zero\n",
    );
    ocray(&dir, &["render", &nhdr]).input_error(&["/dev/zero", "outside the header's folder"]);
    ocray(&dir, &["render", &nhdr, "--allow-external-data"]).input_error(&["/dev/zero", "device"]);
    // `line skip` over data without a newline.
    let mut nrrd = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nline skip: 1\n\n".to_vec();
    nrrd.extend(std::iter::repeat_n(b'x', 200_000));
    let nrrd = dir.write("skip.nrrd", &nrrd);
    ocray(&dir, &["render", &nrrd]).input_error(&["skip.nrrd", "line skip"]);
}

#[test]
fn claims_beyond_the_memory_available_are_refused() {
    let dir = TempDir::new("memory");
    // A few bytes of gzip claiming a 1 GiB volume.
    let nrrd = [
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1024 1024 1024\nencoding: gzip\n\n".as_slice(),
        &gzip(&[0u8; 4096]),
    ]
    .concat();
    let path = dir.write("huge.nrrd", &nrrd);
    let run = Command::new(BIN)
        .args(["render", &path])
        .env("OCRAY_MEMORY_MIB", "64")
        .current_dir(dir.path())
        .output()
        .expect("run");
    assert_eq!(run.status.code(), Some(2), "{run:?}");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("huge.nrrd") && err.contains("needs 1.0 GiB of memory"), "{err}");
    // An image too large for the memory left.
    let vol = ball_raw(&dir);
    let run = Command::new(BIN)
        .args(["render", &vol, "--pixel-spacing", "0.005"])
        .env("OCRAY_MEMORY_MIB", "64")
        .current_dir(dir.path())
        .output()
        .expect("run");
    assert_eq!(run.status.code(), Some(2), "{run:?}");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("image needs") && err.lines().count() == 1, "{err}");
}

#[test]
fn no_command_is_a_one_line_error_naming_the_commands() {
    let dir = TempDir::new("nocmd");
    ocray(&dir, &[]).input_error(&["a command is needed", "render"]);
}

#[test]
fn detached_data_outside_the_headers_folder_needs_a_flag() {
    let dir = TempDir::new("external");
    std::fs::create_dir(dir.join("sub")).unwrap();
    std::fs::write(dir.join("outside.raw"), [7u8; 64]).unwrap();
    let nhdr = dir.write(
        "sub/h.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: ../outside.raw\n",
    );
    ocray(&dir, &["render", &nhdr, "-o", "a.png"]).input_error(&["h.nhdr", "outside.raw", "--allow-external-data"]);
    assert!(!dir.join("a.png").exists());
    ocray(&dir, &["render", &nhdr, "--allow-external-data", "-o", "a.png"]).ok();
    // Inside the folder (or below it) needs nothing.
    std::fs::write(dir.join("sub/in.raw"), [7u8; 64]).unwrap();
    let inside = dir
        .write("sub/i.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: in.raw\n");
    ocray(&dir, &["render", &inside, "-o", "b.png"]).ok();
}

#[test]
fn no_vulkan_driver_is_bad_set_up_not_an_internal_error() {
    let dir = TempDir::new("nodriver");
    let vol = ball_raw(&dir);
    let run = Command::new(BIN)
        .args(["render", &vol, "--backend", "vulkan", "-o", "a.png"])
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .current_dir(dir.path())
        .output()
        .expect("run");
    assert_eq!(run.status.code(), Some(2), "{run:?}");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("no Vulkan driver") && err.contains("--backend cpu") && err.lines().count() == 1, "{err}");
    assert!(!dir.join("a.png").exists());
}

#[test]
fn tiny_and_huge_numbers_in_errors_are_short() {
    let dir = TempDir::new("tinynum");
    let vol = ball_raw(&dir);
    let tf = dir.write("t.json", br#"{"points": [[0, 0, 0, 0, -1e-300], [1, 1, 1, 1, 1]]}"#);
    let line =
        ocray(&dir, &["render", &vol, "--tf", &tf]).input_error(&["t.json", "-1e-300", "outside [0, 1]"]).to_string();
    assert!(line.len() < 200, "{line}");
}

#[test]
fn paraview_warnings_name_the_file_once_and_never_join_an_error() {
    let dir = TempDir::new("pvwarn");
    let vol = ball_raw(&dir);
    let tf = dir.write(
        "pv.json",
        br#"[{"Name": "x", "ColorSpace": "Lab", "RGBPoints": [0, 0, 0, 0, 255, 1, 1, 1], "Points": [0, 0, 0.3, 0, 255, 1, 0.5, 0]}]"#,
    );
    // A failing render: its one error line, no warnings.
    ocray(&dir, &["render", &vol, "--tf", &tf, "--up", "0,0,1", "-o", "a.png"]).input_error(&["--up", "parallel"]);
    // A good one: each warning once, the path once in each.
    let run = ocray(&dir, &["render", &vol, "--tf", &tf, "-o", "a.png"]);
    run.ok();
    let lines: Vec<&str> = run.stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    for l in lines {
        assert!(l.starts_with("ocray: warning: ") && l.matches("pv.json").count() == 1, "{l}");
    }
}

// ---------------------------------------------------------------------------
// Transfer functions picked by name, Slicer presets, window and level.

/// ParaView's presets (three of ColorMaps.json and an indexed one).
const COLORMAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/tf/paraview_colormaps_subset.json");

#[test]
fn presets_of_a_file_and_named_presets_render() {
    let dir = TempDir::new("tfname");
    let vol = ball_raw(&dir);
    let listed = ocray(&dir, &["presets", COLORMAPS]).ok().to_string();
    assert_eq!(listed, "Cool to Warm\nBlack-Body Radiation\nX Ray\nQualitative\n");
    let json: serde_json::Value =
        serde_json::from_str(ocray(&dir, &["presets", COLORMAPS, "--json"]).ok()).expect("one line of JSON");
    assert_eq!(json["presets"][2], "X Ray");
    let builtin: serde_json::Value = serde_json::from_str(ocray(&dir, &["presets", "--json"]).ok()).expect("JSON");
    let names: Vec<&str> = builtin["presets"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"phantom") && names.contains(&"CT-Bone") && names.contains(&"MR-Default"), "{names:?}");

    // A named preset: rescaled onto the normalisation's range (SPEC 1's
    // 0..255 for u8, so the same as --lo 0 --hi 255) with an opacity ramp.
    let render = |extra: &[&str], out: &str| {
        let mut args = vec!["render", vol.as_str(), "--tf", COLORMAPS, "-o", out];
        args.extend_from_slice(extra);
        ocray(&dir, &args).ok();
        std::fs::read(dir.0.join(out)).expect("output")
    };
    let a = render(&["--tf-name", "Black-Body Radiation"], "a.npy");
    let b = render(&["--tf-name", "black-body radiation", "--lo", "0", "--hi", "255"], "b.npy");
    assert_eq!(a, b);
    let img = decode(&dir.0.join({
        render(&["--tf-name", "X Ray"], "x.png");
        "x.png"
    }))
    .to_rgb8();
    assert!(brightness(&img, 8, 6) > 0, "the ball is seen");
    // Off: x in data values over 0..200, so a different picture.
    let c = render(&["--tf-name", "Black-Body Radiation", "--tf-rescale", "off"], "c.npy");
    assert_ne!(a, c);

    ocray(&dir, &["render", &vol, "--tf", COLORMAPS, "--tf-name", "Cool", "-o", "e.png"])
        .input_error(&["no preset named 'Cool'", "did you mean 'Cool to Warm'"]);
    ocray(&dir, &["render", &vol, "--tf-name", "X Ray", "-o", "e.png"]).input_error(&["--tf"]);
    ocray(&dir, &["presets", "missing.json"]).input_error(&["missing.json"]);
}

#[test]
fn slicer_presets_and_windows_render_in_data_values() {
    let dir = TempDir::new("slicer");
    let vol = ball_raw(&dir);
    // MR-Default in data values: the ball's 200 is opaque-ish warm grey.
    ocray(&dir, &["render", &vol, "--tf-preset", "MR-Default", "-o", "m.png"]).ok();
    assert!(brightness(&decode(&dir.0.join("m.png")).to_rgb8(), 8, 6) > 0);
    // A window below the ball's value leaves it white; one above hides it.
    ocray(&dir, &["render", &vol, "--window", "100", "--level", "50", "-o", "w.png", "--shading", "off"]).ok();
    assert!(brightness(&decode(&dir.0.join("w.png")).to_rgb8(), 8, 6) > 200);
    ocray(&dir, &["render", &vol, "--window", "10", "--level", "300", "-o", "h.png"]).ok();
    assert_eq!(brightness(&decode(&dir.0.join("h.png")).to_rgb8(), 8, 6), 0);
    ocray(&dir, &["render", &vol, "--window", "0", "--level", "50", "-o", "z.png"]).input_error(&["window", "width"]);
    ocray(&dir, &["render", &vol, "--window", "10", "-o", "z.png"]).input_error(&["--level"]);
    ocray(&dir, &["render", &vol, "--window", "10", "--level", "5", "--tf-preset", "phantom"])
        .input_error(&["--tf-preset"]);
    ocray(&dir, &["render", &vol, "--tf-preset", "CT-Nothing"]).input_error(&["unknown preset", "CT-Bone"]);
}

#[test]
fn anatomical_views_need_an_orientation_and_refuse_an_up() {
    let dir = TempDir::new("anat");
    let vol = ball_raw(&dir);
    ocray(&dir, &["render", &vol, "--view", "anterior"]).input_error(&["--view anterior", "no orientation"]);
    ocray(&dir, &["render", &vol, "--view", "left", "--up", "0,0,1"]).input_error(&["--view left", "--up"]);
    ocray(&dir, &["render", &vol, "--view", "front"]).input_error(&["unknown view 'front'", "anterior"]);
    let info = ocray(&dir, &["info", &vol]).ok().to_string();
    assert!(info.contains("orientation: none stated"), "{info}");
    let json: serde_json::Value = serde_json::from_str(ocray(&dir, &["info", &vol, "--json"]).ok()).expect("JSON");
    assert!(json["orientation"].is_null() && json["transform"].is_null(), "{json}");
}

#[test]
fn info_reports_frames_orientation_and_transform() {
    let dir = TempDir::new("info4d");
    let f = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/nifti1_4d_u8.nii");
    let json: serde_json::Value = serde_json::from_str(ocray(&dir, &["info", f, "--json"]).ok()).expect("JSON");
    assert_eq!(json["frames"], 3);
    assert_eq!(json["orientation"], "RAS");
    assert_eq!(json["transform"].as_array().map(|r| r.len()), Some(4));
    assert!(ocray(&dir, &["info", f]).ok().contains("frames:   3"));
    ocray(&dir, &["info", f, "--frame", "3"]).input_error(&["frame 3"]);
    let lh = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/anatomy/nifti_las_left_handed_qform.nii");
    assert!(ocray(&dir, &["info", lh]).ok().contains("orientation: LAS, left-handed"));
}

#[test]
fn raw_only_options_are_refused_on_every_headed_format_and_frames_are_named() {
    let dir = TempDir::new("headed");
    let fx = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/");
    for f in ["mi_u16.mhd", "mi_raw_i16.mha", "nifti1_pair_f32.hdr", "nifti1_pair_f32.img", "dicom_sag"] {
        let path = format!("{fx}{f}");
        ocray(&dir, &["render", &path, "--dims", "5", "4", "3", "-o", "x.png"])
            .input_error(&["--dims", "raw files only"]);
    }
    // A 4-D file without --frame renders frame 0 and says so; with it, no word.
    let four = format!("{fx}nifti1_4d_u8.nii");
    let run = ocray(&dir, &["render", &four, "-o", "f.png"]);
    run.ok();
    assert!(run.stderr.contains("holds 3 volumes") && run.stderr.contains("--frame"), "{run:#?}");
    let run = ocray(&dir, &["render", &four, "--frame", "2", "-o", "f.png"]);
    run.ok();
    assert!(!run.stderr.contains("volumes"), "{run:#?}");
}

#[test]
fn load_warnings_wait_for_success_and_a_failure_prints_one_line() {
    let dir = TempDir::new("deferred");
    let uneven = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/dicom/uneven");
    // The loader warns (uneven gaps), then the TF fails: only the error.
    ocray(&dir, &["render", uneven, "--allow-uneven", "--tf", "missing.json", "-o", "u.png"])
        .input_error(&["missing.json"]);
    let run = ocray(&dir, &["render", uneven, "--allow-uneven", "-o", "u.png"]);
    run.ok();
    assert!(run.stderr.contains("warning") && run.stderr.contains("uneven slice spacing"), "{run:#?}");
    ocray(&dir, &["render", uneven, "-o", "u.png"]).input_error(&["uneven", "--allow-uneven"]);
}

/// `OCRAY_ISA` picks the CPU march's copy: the same image, `isa` in the
/// summary; anything else is refused in one line.
#[test]
fn ocray_isa_picks_the_march_s_copy_and_nothing_else() {
    let dir = TempDir::new("isa");
    let vol = ball_raw(&dir);
    let run_with = |isa: &str, out: &str| {
        let o = Command::new(BIN)
            .args(["render", vol.as_str(), "--view-dir=1,0.6,2", "-N", "2", "--json", "-o", out])
            .env("OCRAY_ISA", isa)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (a, b) = (dir.arg("a.npy"), dir.arg("b.npy"));
    let (code, out, _) = run_with("avx2", &a);
    assert_eq!(code, Some(0));
    let s: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(s["isa"], "avx2");
    let (code, out, _) = run_with("", &b);
    assert_eq!(code, Some(0));
    let best: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(best["isa"] == "avx2" || best["isa"] == "avx512", "{best}");
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "the copies gave different images");
    let (code, _, err) = run_with("sse9", &a);
    assert_eq!(code, Some(2));
    assert!(err.trim().lines().count() == 1 && err.contains("OCRAY_ISA 'sse9'"), "{err}");
}
