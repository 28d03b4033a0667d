//! `ocray batch` and `ocray turntable` end to end: a batch loads each
//! volume once and (on Vulkan) uploads it once, gives exactly the images
//! `ocray render` gives, reports a bad job and goes on, and refuses an
//! invalid manifest before rendering anything; a turntable's frames, its
//! animated PNG and its first frame against `ocray render`; the pipeline
//! cache file.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_ocray");

fn shared(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel).display().to_string()
}

/// A fresh folder, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let n = N.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!("ocray-batch-{}-{n}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }
    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    fn arg(&self, name: &str) -> String {
        self.join(name).display().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn ocray(dir: &TempDir, args: &[&str], env: &[(&str, &str)]) -> Run {
    let mut cmd = Command::new(BIN);
    cmd.args(args).current_dir(&dir.0);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("run ocray");
    let run = Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert!(!run.stderr.contains("panicked"), "panic: {}", run.stderr);
    run
}

fn ok(r: &Run) {
    assert_eq!(r.code, Some(0), "expected success:\nstdout {}\nstderr {}", r.stdout, r.stderr);
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read json")).expect("parse json")
}

fn lavapipe() -> bool {
    ocray::gpu::describe_devices().map(|d| d.iter().any(|d| d.refusal.is_none())).unwrap_or(false)
}

/// 40 jobs on the engine (4 corrections × N = 1..5 × 2 views), one
/// volume load; every image bit-identical to `ocray render`'s.
#[test]
fn batch_of_40_jobs_loads_once_and_equals_render() {
    let dir = TempDir::new("forty");
    let engine = shared("data/engine_256x256x128_uint8.raw");
    let manifest = serde_json::json!({
        "defaults": {"volume": engine, "tf-preset": "engine", "shading": false},
        "jobs": [{"correction": ["none", "classic", "ctf-quadratic", "ctf"], "N": [1, 2, 3, 4, 5],
                  "view": ["+z", "-x"], "output": "out/{correction}_N{N}_{view}.npy"}]
    });
    std::fs::write(dir.join("m.json"), manifest.to_string()).unwrap();
    let r = ocray(&dir, &["batch", "m.json", "--summary", "s.json", "--quiet"], &[]);
    ok(&r);
    let s = json(&dir.join("s.json"));
    assert_eq!(s["volumes_loaded"], 1);
    let jobs = s["jobs"].as_array().unwrap();
    assert_eq!(jobs.len(), 40);
    assert!(r.stdout.contains("40 jobs, 0 failed, 1 volume(s) loaded"), "{}", r.stdout);
    for j in jobs {
        assert_eq!(j["ok"], true);
        assert!(j["seconds"].as_f64().unwrap() > 0.0 && j["samples_per_s"].as_f64().unwrap() > 0.0);
    }
    // Each image as `ocray render` gives it (a sample of 8 jobs over every
    // correction, N and view).
    for j in jobs.iter().step_by(5) {
        let out = j["outputs"][0].as_str().unwrap().to_string();
        let (c, n, v) = (j["correction"].as_str().unwrap(), j["N"].to_string(), j["view"].as_str().unwrap());
        let single = dir.arg("single.npy");
        let args = [
            "render",
            engine.as_str(),
            "--tf-preset",
            "engine",
            "--shading",
            "off",
            "--correction",
            c,
            "-N",
            &n,
            &format!("--view={v}"),
            "-o",
            &single,
        ];
        ok(&ocray(&dir, &args, &[]));
        let batch = std::fs::read(dir.join(&out)).expect("batch output");
        assert!(batch == std::fs::read(&single).unwrap(), "job {} differs from ocray render", j["index"]);
    }
}

/// One bad job among good ones: the rest are written, the bad one is named,
/// exit 1.
#[test]
fn a_bad_job_fails_alone() {
    let dir = TempDir::new("badjob");
    let manifest = serde_json::json!({
        "defaults": {"volume": shared("conformance/volumes/engine_48x40x32_u8.raw"), "tf-preset": "engine"},
        "jobs": [{"output": "a.png"}, {"volume": "nowhere.raw", "dims": [4, 4, 4], "dtype": "u8", "output": "b.png"},
                 {"tf": "missing.json", "output": "c.png"}, {"N": 3, "output": "d.png"}]
    });
    std::fs::write(dir.join("m.json"), manifest.to_string()).unwrap();
    let r = ocray(&dir, &["batch", "m.json", "--summary", "s.json"], &[]);
    assert_eq!(r.code, Some(1), "{} {}", r.stdout, r.stderr);
    assert!(dir.join("a.png").exists() && dir.join("d.png").exists());
    assert!(!dir.join("b.png").exists() && !dir.join("c.png").exists());
    let s = json(&dir.join("s.json"));
    assert_eq!(s["failed"], 2);
    assert_eq!(s["jobs"][1]["ok"], false);
    assert!(s["jobs"][1]["error"].as_str().unwrap().contains("nowhere.raw"));
    assert!(s["jobs"][2]["error"].as_str().unwrap().contains("missing.json"));
    assert!(r.stdout.contains("FAILED") && r.stdout.contains("4 jobs, 2 failed"), "{}", r.stdout);
}

/// Invalid manifests: exit 2, one line naming the problem, nothing written.
#[test]
fn invalid_manifests_render_nothing() {
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let cases: [(serde_json::Value, &str); 7] = [
        (
            serde_json::json!({"jobs": [{"volume": engine, "output": "a.png", "colour": "red"}]}),
            "unknown field 'colour'",
        ),
        (serde_json::json!({"jobs": [{"volume": engine, "output": "a.png", "N": "many"}]}), "many"),
        (serde_json::json!({"jobs": [{"volume": engine, "output": "a.png", "rgba": 3}]}), "true or false"),
        (serde_json::json!({"jobs": [{"volume": engine, "output": "a{N}.png", "N": []}]}), "empty list"),
        (serde_json::json!({"jobs": [{"volume": engine, "output": "{shading}.png"}]}), "{shading}"),
        (
            serde_json::json!({"jobs": [{"volume": engine, "output": "a.png"}, {"volume": engine, "output": "./a.png", "N": 2}]}),
            "both write",
        ),
        (serde_json::json!({"jobs": [{"volume": engine, "output": "a.png", "correction": "sharp"}]}), "sharp"),
    ];
    for (manifest, needle) in cases {
        let dir = TempDir::new("invalid");
        std::fs::write(dir.join("m.json"), manifest.to_string()).unwrap();
        let r = ocray(&dir, &["batch", "m.json", "--summary", "s.json"], &[]);
        assert_eq!(r.code, Some(2), "{manifest}: {} {}", r.stdout, r.stderr);
        assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
        assert!(r.stderr.starts_with("ocray: error: ") && r.stderr.contains(needle), "{needle}: {}", r.stderr);
        let written: Vec<_> =
            std::fs::read_dir(&dir.0).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
        assert_eq!(written, vec![std::ffi::OsString::from("m.json")], "{manifest}");
    }
}

/// Asserts that `args` is refused as writing onto an input: exit 2, one
/// line naming the output and the input (`needles`), nothing in `dir`
/// changed or added.
fn refused_onto_an_input(dir: &TempDir, args: &[&str], needles: &[&str]) {
    let before = common::snapshot(&dir.0);
    let r = ocray(dir, args, &[]);
    assert_eq!(r.code, Some(2), "{args:?}: {} {}", r.stdout, r.stderr);
    assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
    assert!(r.stderr.starts_with("ocray: error: "), "{}", r.stderr);
    for n in ["one of the inputs"].iter().chain(needles) {
        assert!(r.stderr.contains(n), "{n}: {}", r.stderr);
    }
    assert!(common::snapshot(&dir.0) == before, "{args:?} changed or added a file");
}

/// A detached NRRD header `name` of 8x8x8 u8 voxels in `data` (written).
fn detached_nrrd(dir: &TempDir, name: &str, data: &str) -> String {
    let voxels: Vec<u8> = (0..512).map(|i| (i / 2) as u8).collect();
    std::fs::write(dir.join(data), voxels).unwrap();
    let header = format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: {data}\n");
    std::fs::write(dir.join(name), header).unwrap();
    dir.arg(name)
}

/// `--summary` onto the manifest, directly or through a hard link.
#[test]
fn the_summary_never_overwrites_the_manifest() {
    let dir = TempDir::new("onto-manifest");
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let manifest = serde_json::json!({"jobs": [{"volume": engine, "output": "a.png"}]});
    std::fs::write(dir.join("m.json"), manifest.to_string()).unwrap();
    refused_onto_an_input(&dir, &["batch", "m.json", "--summary", "m.json"], &["m.json"]);
    std::fs::hard_link(dir.join("m.json"), dir.join("s.json")).unwrap();
    refused_onto_an_input(&dir, &["batch", "m.json", "--summary", "s.json"], &["s.json", "m.json"]);
}

/// A job's output onto another job's data file, whichever job runs
/// first: the whole manifest is refused before any job renders.
#[test]
fn no_job_writes_a_file_another_job_reads() {
    let dir = TempDir::new("onto-job");
    let h = detached_nrrd(&dir, "h.nrrd", "data.png");
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let reader = serde_json::json!({"volume": h, "output": "h.png"});
    let writer = serde_json::json!({"volume": engine, "output": "data.png"});
    for jobs in [[reader.clone(), writer.clone()], [writer, reader]] {
        std::fs::write(dir.join("m.json"), serde_json::json!({ "jobs": jobs }).to_string()).unwrap();
        refused_onto_an_input(&dir, &["batch", "m.json"], &["data.png", "read for", "h.nrrd"]);
    }
}

/// A turntable's frame, animation or profile onto its volume's data file.
#[test]
fn a_turntable_never_writes_its_volumes_data_file() {
    let dir = TempDir::new("onto-turn");
    std::fs::create_dir(dir.join("tt")).unwrap();
    let h = detached_nrrd(&dir, "h.nrrd", "tt/turntable.png");
    refused_onto_an_input(&dir, &["turntable", &h, "--frames", "2", "-o", "tt"], &["turntable.png", "h.nrrd"]);
    let h = detached_nrrd(&dir, "f.nrrd", "tt/frame_0001.png");
    refused_onto_an_input(&dir, &["turntable", &h, "--frames", "2", "-o", "tt"], &["frame_0001.png", "f.nrrd"]);
}

/// Decodes every frame of an (A)PNG as 8-bit bytes.
fn png_frames(path: &Path) -> (u32, Vec<Vec<u8>>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let n = reader.info().animation_control().map(|a| a.num_frames).unwrap_or(1);
    let mut frames = vec![];
    for _ in 0..n {
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        frames.push(buf);
    }
    (n, frames)
}

/// A turntable of 8 frames: 8 PNGs, an APNG of exactly those frames, and
/// frame 0 equal to the render along +x with up -z.
#[test]
fn turntable_frames_animation_and_first_view() {
    let dir = TempDir::new("turn");
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let common = ["--tf-preset", "engine", "-N", "2"];
    let mut args = vec!["turntable", engine.as_str(), "--frames", "8", "-o", "tt", "-q"];
    args.extend(common);
    let r = ocray(&dir, &args, &[]);
    ok(&r);
    let (n, anim) = png_frames(&dir.join("tt/turntable.png"));
    assert_eq!(n, 8);
    for (i, frame) in anim.iter().enumerate() {
        let (_, png) = png_frames(&dir.join(&format!("tt/frame_{i:04}.png")));
        assert!(png[0] == *frame, "APNG frame {i} differs from frame_{i:04}.png");
    }
    assert!(anim[0] != anim[1], "the frames must turn");
    // The turntable's common size, read from its first frame.
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(dir.join("tt/frame_0000.png")).unwrap()));
    let info = dec.read_info().unwrap();
    let size = format!("{},{}", info.info().width, info.info().height);
    let mut args =
        vec!["render", engine.as_str(), "--view-dir", "1,0,0", "--up", "0,0,-1", "--size", &size, "-o", "f0.png"];
    args.extend(common);
    ok(&ocray(&dir, &args, &[]));
    assert!(png_frames(&dir.join("f0.png")).1[0] == anim[0], "frame 0 differs from ocray render");
    // The view is the turntable's own.
    let mut args = vec!["turntable", engine.as_str(), "--frames", "2", "-o", "t2", "--view-dir", "1,0,0"];
    args.extend(common);
    let r = ocray(&dir, &args, &[]);
    assert_eq!(r.code, Some(2));
    assert!(r.stderr.contains("turntable sets the view"), "{}", r.stderr);
}

/// On lavapipe with validation: a batch uploads its volume once (the first
/// job's profile alone has an upload), the validation layer reports
/// nothing, and the images equal `ocray render --backend vulkan`'s.
#[test]
fn vulkan_batch_uploads_once_and_validates_clean() {
    if !lavapipe() {
        eprintln!("no Vulkan device: skipped");
        return;
    }
    let dir = TempDir::new("vk");
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let manifest = serde_json::json!({
        "defaults": {"volume": engine, "tf-preset": "engine", "backend": "vulkan", "validate": true,
                     "gpu-mode": "fused", "no-pipeline-cache": true},
        "jobs": [{"correction": ["classic", "ctf"], "N": [1, 3], "output": "{correction}_{N}.npy"},
                 {"view-dir": [1, 0.6, 2], "output": "oblique.npy"}]
    });
    std::fs::write(dir.join("m.json"), manifest.to_string()).unwrap();
    let r = ocray(&dir, &["batch", "m.json", "--summary", "s.json", "--trace", "t.json", "-q"], &[]);
    ok(&r);
    let s = json(&dir.join("s.json"));
    let uploads: Vec<bool> = s["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["gpu"].as_array().unwrap().iter().any(|st| st["stage"] == "upload"))
        .collect();
    assert_eq!(uploads, vec![true, false, false, false, false], "{s}");
    let trace = json(&dir.join("t.json"));
    let tracks: std::collections::BTreeSet<i64> =
        trace["traceEvents"].as_array().unwrap().iter().filter_map(|e| e["tid"].as_i64()).collect();
    assert_eq!(tracks.len(), 5);
    for (name, extra) in
        [("ctf_3.npy", vec!["--correction", "ctf", "-N", "3"]), ("oblique.npy", vec!["--view-dir", "1,0.6,2"])]
    {
        let mut args = vec![
            "render",
            engine.as_str(),
            "--tf-preset",
            "engine",
            "--backend",
            "vulkan",
            "--gpu-mode",
            "fused",
            "-o",
            "single.npy",
        ];
        args.extend(extra);
        ok(&ocray(&dir, &args, &[]));
        assert!(std::fs::read(dir.join(name)).unwrap() == std::fs::read(dir.join("single.npy")).unwrap(), "{name}");
    }
}

/// The pipeline cache file: made under $XDG_CACHE_HOME/ocray/, a corrupt
/// one is ignored with one warning, `--no-pipeline-cache` leaves none.
#[test]
fn pipeline_cache_file() {
    if !lavapipe() {
        eprintln!("no Vulkan device: skipped");
        return;
    }
    let dir = TempDir::new("cache");
    let xdg = dir.arg("xdg");
    let engine = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let env = [("XDG_CACHE_HOME", xdg.as_str())];
    let args = ["render", engine.as_str(), "--backend", "vulkan", "-N", "2", "-o", "a.png"];
    let mut no_cache = args.to_vec();
    no_cache.push("--no-pipeline-cache");
    ok(&ocray(&dir, &no_cache, &env));
    assert!(!dir.join("xdg/ocray").exists(), "--no-pipeline-cache wrote a cache");
    ok(&ocray(&dir, &args, &env));
    let files: Vec<PathBuf> =
        std::fs::read_dir(dir.join("xdg/ocray")).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with("pipelines-") && name.ends_with(".bin") && name.len() == "pipelines-.bin".len() + 32);
    let data = std::fs::read(&files[0]).unwrap();
    assert!(data.len() >= 32, "a cache starts with its 32-byte header");
    std::fs::write(&files[0], b"not a cache").unwrap();
    let r = ocray(&dir, &args, &env);
    ok(&r);
    let warnings: Vec<&str> = r.stderr.lines().collect();
    assert_eq!(warnings.len(), 1, "{}", r.stderr);
    assert!(warnings[0].starts_with("ocray: warning: ") && warnings[0].contains("pipeline cache ignored"));
}
