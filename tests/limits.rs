//! Guards of the reliability contract where memory and signals are
//! concerned: every command run as a child process under an address-space
//! limit (`prlimit --as`) on headers that claim more than the limit, a huge
//! N over a tiny volume, a conformance suite whose expected image is a FIFO
//! or a device, and SIGINT at many moments of a large write. Each ends in
//! seconds, with one line on stderr and never a panic or a signal; exit 130
//! means nothing was written.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ocray");

/// A command that has not ended after this long counts as a hang.
const HANG: Duration = Duration::from_secs(60);

/// What a finished command left.
#[derive(Debug)]
struct Run {
    code: Option<i32>,
    stderr: String,
    seconds: f64,
}

impl Run {
    /// Exit 2, exactly one `ocray: error: ...` line holding every needle.
    fn input_error(&self, needles: &[&str]) {
        assert!(!self.stderr.contains("panicked"), "a panic: {self:#?}");
        assert_eq!(self.code, Some(2), "expected exit 2: {self:#?}");
        assert_eq!(self.stderr.lines().count(), 1, "expected one line on stderr: {self:#?}");
        assert!(self.stderr.starts_with("ocray: error: "), "{self:#?}");
        let lower = self.stderr.to_lowercase();
        for n in needles {
            assert!(lower.contains(&n.to_lowercase()), "stderr lacks {n:?}: {self:#?}");
        }
    }
}

/// Runs `ocray args...` in `dir`, under an address-space limit of `as_bytes`
/// where given.
fn ocray(dir: &Path, as_bytes: Option<u64>, args: &[&str]) -> Run {
    let mut cmd = match as_bytes {
        Some(b) => {
            let mut c = Command::new("prlimit");
            c.arg(format!("--as={b}")).arg(BIN);
            c
        }
        None => Command::new(BIN),
    };
    let start = Instant::now();
    let mut child = cmd
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start ocray (prlimit is util-linux's)");
    let err = common::drain(child.stderr.take().expect("stderr"));
    let status = common::wait_or_kill(&mut child, HANG, &format!("ocray {args:?}"));
    Run { code: status.code(), stderr: err.join().expect("stderr"), seconds: start.elapsed().as_secs_f64() }
}

/// The address-space limit of the claims below: far less than any of them.
const LIMIT: u64 = 1_500_000_000;

/// Files whose headers claim 4 GiB of voxels (or more) with almost no data:
/// every format's loader must refuse them by the claim, not die making it.
fn huge_headers(dir: &Path) -> Vec<PathBuf> {
    use std::io::Write;
    let mut files = vec![];
    // NRRD, gzip: the u8 fast read (the whole-bytes path).
    let gz = |bytes: &[u8]| {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(bytes).unwrap();
        e.finish().unwrap()
    };
    let mut nrrd = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2048 2048 1024\nencoding: gzip\n\n".to_vec();
    nrrd.extend(gz(&[7u8; 4096]));
    std::fs::write(dir.join("huge_u8.nrrd"), nrrd).unwrap();
    files.push(dir.join("huge_u8.nrrd"));
    // NRRD, raw u16 (the decode path), 5 GiB claimed.
    let mut nrrd16 =
        b"NRRD0004\ntype: ushort\ndimension: 3\nsizes: 2048 2048 640\nendian: little\nencoding: raw\n\n".to_vec();
    nrrd16.extend([0u8; 4096]);
    std::fs::write(dir.join("huge_u16.nrrd"), nrrd16).unwrap();
    files.push(dir.join("huge_u16.nrrd"));
    // MetaImage, zlib.
    let mut mha = b"ObjectType = Image\nNDims = 3\nDimSize = 2048 2048 1024\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n".to_vec();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(&[3u8; 4096]).unwrap();
    mha.extend(z.finish().unwrap());
    std::fs::write(dir.join("huge.mha"), mha).unwrap();
    files.push(dir.join("huge.mha"));
    // NIfTI-1, gzipped, i16 (datatype 4), 2048 x 2048 x 1024.
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (k, d) in [3i16, 2048, 2048, 1024, 1, 1, 1, 1].iter().enumerate() {
        h[40 + 2 * k..42 + 2 * k].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&4i16.to_le_bytes());
    h[72..74].copy_from_slice(&16i16.to_le_bytes());
    for k in 0..4 {
        h[76 + 4 * k..80 + 4 * k].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend([0u8; 4096]);
    std::fs::write(dir.join("huge.nii.gz"), gz(&h)).unwrap();
    files.push(dir.join("huge.nii.gz"));
    files
}

#[test]
fn huge_claims_under_an_address_space_limit_are_one_line() {
    let dir = common::TempDir::new("limits-huge");
    for f in huge_headers(dir.0.as_path()) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let p = f.to_string_lossy().into_owned();
        for args in [vec!["info", &p], vec!["render", &p, "-o", "x.png"], vec!["compare", &p, "-o", "c.png"]] {
            let run = ocray(dir.0.as_path(), Some(LIMIT), &args);
            run.input_error(&[&name, "memory"]);
            assert!(run.seconds < 20.0, "{args:?} took {} s", run.seconds);
        }
        assert!(!dir.0.join("x.png").exists() && !dir.0.join("c.png").exists());
    }
    // Raw: the claim is the command line's, refused by the file's size.
    std::fs::write(dir.0.join("small.raw"), [0u8; 4096]).unwrap();
    let dims = ["--dims", "2048", "2048", "1024", "--dtype", "u8"];
    for cmd in ["info", "render", "compare"] {
        let run = ocray(dir.0.as_path(), Some(LIMIT), &[&[cmd, "small.raw"][..], &dims].concat());
        run.input_error(&["small.raw", "4294967296 bytes"]);
    }
}

#[test]
fn a_conformance_case_with_a_huge_volume_fails_cleanly() {
    let dir = common::TempDir::new("limits-suite");
    // A raw volume whose case claims 2048 x 2048 x 1024 u8 over a tiny file.
    std::fs::write(dir.0.join("v.raw"), [0u8; 64]).unwrap();
    let tf = r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}"#;
    std::fs::write(dir.0.join("tf.json"), tf).unwrap();
    suite(dir.0.as_path(), "v.raw", [2048, 2048, 1024], "e.npy");
    std::fs::write(dir.0.join("e.npy"), [0u8; 16]).unwrap();
    let run = ocray(dir.0.as_path(), Some(LIMIT), &["conformance", "cases.json", "--backend", "cpu"]);
    assert!(!run.stderr.contains("panicked"), "{run:#?}");
    assert_eq!(run.code, Some(1), "a failing case is exit 1: {run:#?}");
}

/// Writes `cases.json` with one case of `volume` (u8, `dims`) and `expected`.
fn suite(dir: &Path, volume: &str, dims: [usize; 3], expected: &str) {
    let case = serde_json::json!({
        "name": "one", "volume": volume, "dims": dims, "dtype": "u8", "spacing": [1.0, 1.0, 1.0],
        "tf": "tf.json", "tf_values": "s", "view": "+z", "N": 1, "correction": "none", "shading": false,
        "ert": false, "background": [0.0, 0.0, 0.0], "lo": 0.0, "hi": 255.0, "expected": expected,
        "image_width": dims[0], "image_height": dims[1], "tolerance": 1e-5
    });
    std::fs::write(dir.join("cases.json"), serde_json::json!({ "cases": [case] }).to_string()).unwrap();
}

#[test]
fn an_expected_image_that_is_a_fifo_or_a_device_fails_its_case_at_once() {
    let dir = common::TempDir::new("limits-fifo");
    std::fs::write(dir.0.join("v.raw"), [9u8; 4 * 4 * 4]).unwrap();
    std::fs::write(dir.0.join("tf.json"), r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}"#).unwrap();
    let fifo = dir.0.join("fifo.npy");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    std::os::unix::fs::symlink("/dev/zero", dir.0.join("zero.npy")).unwrap();
    for (expected, why) in [("fifo.npy", "fifo"), ("zero.npy", "device")] {
        suite(dir.0.as_path(), "v.raw", [4, 4, 4], expected);
        let run = ocray(dir.0.as_path(), Some(LIMIT), &["conformance", "cases.json", "--backend", "cpu"]);
        assert!(!run.stderr.contains("panicked"), "{run:#?}");
        assert_eq!(run.code, Some(1), "{expected}: {run:#?}");
        assert!(run.seconds < 20.0, "{expected}: {} s", run.seconds);
        let out = Command::new(BIN)
            .args(["conformance", "cases.json", "--backend", "cpu"])
            .current_dir(dir.0.as_path())
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&out.stdout).to_lowercase() + &String::from_utf8_lossy(&out.stderr).to_lowercase();
        assert!(text.contains(why), "{expected}: the failure names the {why}: {text}");
    }
}

#[test]
fn a_huge_n_over_a_tiny_volume_names_n_and_its_memory() {
    let dir = common::TempDir::new("limits-n");
    std::fs::write(dir.0.join("tiny_64x64x8_uint8.raw"), vec![100u8; 64 * 64 * 8]).unwrap();
    let base = ["render", "tiny_64x64x8_uint8.raw", "--threads", "2", "--shading", "off", "-o", "t.png"];
    // The smallest limit (in 20 MB steps) under which N = 1 renders: the
    // workers' buffers at N = 4096 (about 130 MB) cannot fit beside it.
    let limit = (3..40)
        .map(|k| k * 20_000_000)
        .find(|&b| ocray(dir.0.as_path(), Some(b), &[&base[..], &["-N", "1"]].concat()).code == Some(0))
        .expect("N = 1 renders under some limit below 800 MB");
    std::fs::remove_file(dir.0.join("t.png")).unwrap();
    for shading in ["off", "on"] {
        let mut args = base.to_vec();
        args[5] = shading;
        args.extend(["-N", "4096"]);
        let run = ocray(dir.0.as_path(), Some(limit), &args);
        run.input_error(&["N = 4096", "memory"]);
        assert!(run.seconds < 20.0, "{} s", run.seconds);
        assert!(!dir.0.join("t.png").exists());
    }
}

/// A u8 noise volume big enough that writing its PNG and `.npy` takes a
/// while (a 2048 x 2048 image).
fn noise(dir: &Path) -> PathBuf {
    let path = dir.join("noise_2048x2048x2_uint8.raw");
    let mut x = 12345u32;
    let bytes: Vec<u8> = (0..2048 * 2048 * 2)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 24) as u8
        })
        .collect();
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn an_interrupted_render_writes_all_or_nothing() {
    let dir = common::TempDir::new("limits-sigint");
    let vol = noise(dir.0.as_path()).to_string_lossy().into_owned();
    let args = ["render", &vol, "--shading", "off", "-N", "1", "-o", "big.png", "-o", "big.npy"];
    let whole = ocray(dir.0.as_path(), None, &args);
    assert_eq!(whole.code, Some(0), "{whole:#?}");
    let npy_len = std::fs::metadata(dir.0.join("big.npy")).unwrap().len();
    let png = std::fs::read(dir.0.join("big.png")).unwrap();
    let (mut stopped, mut finished) = (0, 0);
    for k in 1..=12 {
        for f in ["big.png", "big.npy"] {
            let _ = std::fs::remove_file(dir.0.join(f));
        }
        let mut child = Command::new(BIN)
            .args(args)
            .current_dir(dir.0.as_path())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_secs_f64(whole.seconds * k as f64 / 10.0));
        let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
        let status = child.wait().unwrap();
        let (p, n) = (dir.0.join("big.png"), dir.0.join("big.npy"));
        // Killed by the signal itself: it came before the handler was made
        // (with the outputs), so nothing can have been written either.
        use std::os::unix::process::ExitStatusExt;
        let code = status.code().or_else(|| (status.signal() == Some(2)).then_some(130));
        match code {
            Some(130) => {
                stopped += 1;
                assert!(!p.exists() && !n.exists(), "exit 130 after {k}/10 of the run, yet outputs exist");
            }
            Some(0) => {
                finished += 1;
                assert_eq!(std::fs::metadata(&n).unwrap().len(), npy_len, "a short .npy after {k}/10");
                assert_eq!(std::fs::read(&p).unwrap(), png, "another PNG after {k}/10");
            }
            other => panic!("exit {other:?} after SIGINT at {k}/10 of the run"),
        }
        let left: Vec<String> = std::fs::read_dir(dir.0.as_path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "temporary files left after {k}/10: {left:?}");
    }
    assert!(stopped > 0, "no interruption landed before the end ({finished} runs finished)");
}

#[test]
fn a_huge_n_over_a_full_byte_range_renders_under_the_limit() {
    // Every stored value 0..=255 and enough ray-cells that the pre-composited
    // cell table would pay: at N = 4096 its build once took 137 GB and the
    // process aborted; it renders sample by sample instead.
    let dir = common::TempDir::new("limits-cells");
    let mut x = 99u32;
    let bytes: Vec<u8> = (0..128 * 128 * 5)
        .map(|_| {
            x = x.wrapping_mul(1664525).wrapping_add(1013904223);
            (x >> 24) as u8
        })
        .collect();
    std::fs::write(dir.0.join("full_128x128x5_uint8.raw"), bytes).unwrap();
    let args =
        ["render", "full_128x128x5_uint8.raw", "-N", "4096", "--shading", "off", "--threads", "2", "-o", "f.png"];
    let run = ocray(dir.0.as_path(), Some(LIMIT), &args);
    assert_eq!(run.code, Some(0), "{run:#?}");
    assert!(dir.0.join("f.png").exists());
}
