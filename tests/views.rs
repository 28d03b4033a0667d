//! SPEC 10–12 from the command line: the option combinations and their
//! errors (exit 2, one line), the camera `render --json` reports (it
//! reproduces the image), analytic projections, crops outside the
//! lattice, batch manifests, the turntable and compare.

mod common;

use common::TempDir;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_ocray");

/// The longest a command here may take.
const HANG: Duration = Duration::from_secs(120);

fn shared(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel).display().to_string()
}

/// Exit code, stdout, stderr of `ocray args...` in `dir`.
fn ocray(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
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
    (status.code(), out.join().expect("stdout"), err.join().expect("stderr"))
}

/// Asserts success; returns stdout.
fn ok(dir: &Path, args: &[&str]) -> String {
    let (code, out, err) = ocray(dir, args);
    assert_eq!(code, Some(0), "ocray {args:?}: {err}");
    out
}

/// Asserts exit 2 with one line `ocray: error: ...` holding `needle`.
fn input_error(dir: &Path, args: &[&str], needle: &str) {
    let (code, _, err) = ocray(dir, args);
    assert!(!err.contains("panicked"), "ocray {args:?}: {err}");
    assert_eq!(code, Some(2), "ocray {args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "ocray {args:?}: {err}");
    assert!(err.starts_with("ocray: error: ") && err.contains(needle), "ocray {args:?}: {err:?} lacks {needle:?}");
}

fn npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    ocray::image_io::read_npy(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn bad_combinations_are_one_line_errors() {
    let dir = TempDir::new("views-errors");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let out = dir.join("o.png").display().to_string();
    let persp = ["--projection", "perspective"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--eye", "1,2,3"], "--eye needs --projection perspective"),
        (vec!["--fov", "40"], "--fov needs --projection perspective"),
        (vec!["--look-at", "1,2,3"], "--look-at needs --projection perspective"),
        ([&persp[..], &["--look-at", "1,2,3"]].concat(), "--look-at needs --eye"),
        ([&persp[..], &["--eye", "1,2,3", "--view-dir", "1,0,0"]].concat(), "drop --view"),
        ([&persp[..], &["--eye", "1,2,3", "--view", "+x"]].concat(), "drop --view"),
        ([&persp[..], &["--eye", "1,2,3", "--azimuth", "30"]].concat(), "drop --view"),
        ([&persp[..], &["--pixel-spacing", "1"]].concat(), "--pixel-spacing is for orthographic"),
        ([&persp[..], &["--fov", "160"]].concat(), "(0, 160)"),
        ([&persp[..], &["--fov", "0"]].concat(), "(0, 160)"),
        ([&persp[..], &["--eye", "1,2,3", "--look-at", "1,2,3"]].concat(), "lies on its look-at point"),
        ([&persp[..], &["--eye", "1,2,nan"]].concat(), "--eye"),
        (vec!["--projection", "fisheye"], "use orthographic or perspective"),
        (vec!["--crop", "3,2,0,1,0,1"], "empty along x"),
        (vec!["--crop", "0,1,0,1,0"], "six finite numbers"),
        (vec!["--clip", "0,0,0,0,0,0"], "normal is zero"),
        (
            vec![
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
                "--clip",
                "0,0,0,1,0,0",
            ],
            "at most 6",
        ),
        (vec!["--clip", "0,0,0,1,0,0", "--crop-ras", "0,1,0,1,0,1"], "does not combine with --clip"),
        (vec!["--crop-ras", "0,1,0,1,0,1"], "states no orientation"),
        (vec!["--slab", "0"], "positive thickness"),
        (vec!["--blend", "max"], "unknown blend mode 'max'"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["render", p.as_str(), "-o", out.as_str()];
        args.extend(extra);
        input_error(&dir, &args, needle);
    }
    assert!(!dir.join("o.png").exists(), "a refused render wrote its output");
    input_error(&dir, &["compare", &p, "--blend", "mip", "-o", &out], "--blend mip has none to compare");
    let tt = ["turntable", &p, "--frames", "2", "--projection", "perspective", "--eye", "1,2,3", "-o", &out];
    input_error(&dir, &tt, "drop --view");
}

/// The camera `render --json` reports renders the same image again, in
/// perspective from the default eye (as --eye, --look-at, --fov, --up and
/// --size) and orthographic (as --view-dir, --up, --size and
/// --pixel-spacing).
#[test]
fn the_reported_camera_reproduces_the_image() {
    let dir = TempDir::new("views-camera");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let tf = shared("conformance/tfs/phantom.json");
    for view in
        [&["--projection", "perspective", "--fov", "35", "--view-dir", "1,0.6,2"][..], &["--view-dir=-0.3,1,0.4"]]
    {
        let a = dir.join("a.npy").display().to_string();
        let mut args = vec!["render", p.as_str(), "--tf", tf.as_str(), "-N", "2", "--json", "-o", a.as_str()];
        args.extend(view);
        let out = ok(&dir, &args);
        let json: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
        let cam = &json["camera"];
        let list = |k: &str| common::f64s(&cam[k]).iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",");
        let b = dir.join("b.npy").display().to_string();
        let mut again = vec!["render".to_string(), p.clone(), "--tf".into(), tf.clone(), "-N".into(), "2".into()];
        again.extend([
            "-o".into(),
            b.clone(),
            format!("--up={}", list("up")),
            format!("--size={},{}", cam["size"][0], cam["size"][1]),
        ]);
        if cam["projection"] == "perspective" {
            again.extend(["--projection".into(), "perspective".into(), format!("--eye={}", list("eye"))]);
            again.extend([format!("--look-at={}", list("look_at")), format!("--fov={}", cam["fov"])]);
        } else {
            let ps = common::f64s(&cam["pixel_spacing"]);
            assert_eq!(ps[0], ps[1]);
            again.extend([format!("--view-dir={}", list("direction")), format!("--pixel-spacing={:?}", ps[0])]);
        }
        let again: Vec<&str> = again.iter().map(String::as_str).collect();
        ok(&dir, &again);
        let ((sa, va), (sb, vb)) = (npy(Path::new(&a)), npy(Path::new(&b)));
        assert_eq!(sa, sb);
        let d = max_diff(&va, &vb);
        assert!(d <= 1e-5, "{view:?}: the reported camera renders {d} away");
    }
}

/// MIP and MinIP along +z at N = 1 are the TF of each column's largest
/// and smallest scalar over the slices that start a cell (SPEC 12: the
/// last slice is never sampled); a ramp TF makes that checkable.
#[test]
fn axis_projections_are_the_column_extremes() {
    let dir = TempDir::new("views-mip");
    let (x, y, z) = (9usize, 7usize, 6usize);
    let voxels: Vec<u8> = (0..x * y * z).map(|i| ((i * 37 + i / 5 * 11) % 256) as u8).collect();
    let vol = dir.join(format!("v_{x}x{y}x{z}_uint8.raw"));
    std::fs::write(&vol, &voxels).unwrap();
    let tf = dir.join("ramp.json");
    std::fs::write(&tf, r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 0.5, 0.25, 1]]}"#).unwrap();
    for blend in ["mip", "minip", "average"] {
        let o = dir.join(format!("{blend}.npy")).display().to_string();
        let (v, t) = (vol.display().to_string(), tf.display().to_string());
        ok(&dir, &["render", &v, "--tf", &t, "--blend", blend, "-o", &o]);
        let (shape, px) = npy(Path::new(&o));
        assert_eq!(shape, vec![y, x, 4]);
        for j in 0..y {
            for i in 0..x {
                let col: Vec<f64> = (0..z - 1).map(|k| voxels[i + x * (j + y * k)] as f64 / 255.0).collect();
                let s = match blend {
                    "mip" => col.iter().copied().fold(0.0, f64::max),
                    "minip" => col.iter().copied().fold(1.0, f64::min),
                    _ => col.iter().sum::<f64>() / col.len() as f64,
                };
                let want = [s * s, s * 0.5 * s, s * 0.25 * s, s];
                let got = &px[4 * (j * x + i)..4 * (j * x + i) + 4];
                for c in 0..4 {
                    assert!(
                        (got[c] as f64 - want[c]).abs() < 1e-5,
                        "{blend} ({i}, {j}) {c}: {} vs {}",
                        got[c],
                        want[c]
                    );
                }
            }
        }
    }
}

/// A crop box wholly outside the lattice is valid: the background, alpha
/// 0, over an image of the uncropped view's size.
#[test]
fn a_crop_outside_the_lattice_is_the_background() {
    let dir = TempDir::new("views-outside");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let o = dir.join("o.npy").display().to_string();
    ok(
        &dir,
        &[
            "render",
            &p,
            "--crop",
            "100,200,0,35,0,31",
            "--background",
            "0.2,0.4,0.6",
            "-o",
            &o,
            "--view-dir",
            "1,0.2,0.3",
        ],
    );
    let (shape, px) = npy(Path::new(&o));
    let full = dir.join("f.npy").display().to_string();
    ok(&dir, &["render", &p, "-o", &full, "--view-dir", "1,0.2,0.3"]);
    assert_eq!(shape, npy(Path::new(&full)).0);
    for c in px.chunks_exact(4) {
        assert_eq!(c, [0.2, 0.4, 0.6, 0.0]);
    }
}

/// A batch manifest takes the options as keys; lists of eyes and of lists
/// of planes expand; each job's image is the one `render` gives.
#[test]
fn batch_jobs_expand_views_and_equal_render() {
    let dir = TempDir::new("views-batch");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let tf = shared("conformance/tfs/phantom.json");
    let manifest = serde_json::json!({
        "defaults": {"volume": p, "tf": tf, "N": 2, "projection": "perspective", "fov": 40},
        "jobs": [
            {"output": "eye{index}.npy", "eye": [[80, 60, -40], [-30, 20, 70]], "look-at": [20, 18, 15],
             "clip": [[[20, 18, 16, 1, 0, 0]], [[20, 18, 16, 1, 0, 0], [0, 0, 10, 0, 0, 1]]]},
            {"output": "mip.npy", "view-dir": [1, 0.6, 2], "blend": "mip", "crop": [2.5, 30, 0, 35, 0, 31]}
        ]
    });
    let m = dir.join("m.json");
    std::fs::write(&m, manifest.to_string()).unwrap();
    ok(&dir, &["batch", &m.display().to_string()]);
    let singles: [(&str, Vec<&str>); 5] = [
        ("eye0.npy", vec!["--eye", "80,60,-40", "--clip", "20,18,16,1,0,0"]),
        ("eye1.npy", vec!["--eye", "80,60,-40", "--clip", "20,18,16,1,0,0", "--clip", "0,0,10,0,0,1"]),
        ("eye2.npy", vec!["--eye=-30,20,70", "--clip", "20,18,16,1,0,0"]),
        ("eye3.npy", vec!["--eye=-30,20,70", "--clip", "20,18,16,1,0,0", "--clip", "0,0,10,0,0,1"]),
        ("mip.npy", vec!["--view-dir", "1,0.6,2", "--blend", "mip", "--crop", "2.5,30,0,35,0,31"]),
    ];
    for (name, extra) in singles {
        let o = dir.join(format!("single_{name}")).display().to_string();
        let mut args = vec!["render", p.as_str(), "--tf", tf.as_str(), "-N", "2", "--projection", "perspective"];
        args.extend(["--fov", "40", "-o", o.as_str()]);
        if name.starts_with("eye") {
            args.extend(["--look-at", "20,18,15"]);
        }
        args.extend(extra);
        ok(&dir, &args);
        let batch = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(batch == std::fs::read(&o).unwrap(), "{name}: the batch image is not render's");
    }
}

/// The turntable orbits a perspective eye at its default distance: frame
/// 0 looks along +x as `render --projection perspective --view-dir 1,0,0`
/// with the turntable's up and size does.
#[test]
fn the_turntable_orbits_a_perspective_eye() {
    let dir = TempDir::new("views-turntable");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let out = dir.join("tt").display().to_string();
    ok(&dir, &["turntable", &p, "--frames", "4", "--projection", "perspective", "--fov", "45", "-o", &out]);
    let frame0 = image::open(dir.join("tt/frame_0000.png")).expect("frame 0").to_rgb8();
    let (w, h) = frame0.dimensions();
    let single = dir.join("single.png").display().to_string();
    let size = format!("--size={w},{h}");
    ok(
        &dir,
        &[
            "render",
            &p,
            "--projection",
            "perspective",
            "--fov",
            "45",
            "--view-dir",
            "1,0,0",
            "--up",
            "0,0,-1",
            &size,
            "--opacity-unit-distance",
            "1",
            "-o",
            &single,
        ],
    );
    let want = image::open(&single).expect("render").to_rgb8();
    assert!(frame0 == want, "turntable frame 0 is not the perspective render");
    let frame1 = image::open(dir.join("tt/frame_0001.png")).expect("frame 1").to_rgb8();
    assert!(frame1 != frame0);
}

/// `ocray conformance` refuses a case with a key it does not know (a
/// backend that skipped it would only show as a wrong image).
#[test]
fn conformance_refuses_unknown_keys() {
    let dir = TempDir::new("views-keys");
    let path = shared("conformance/views/cases.json");
    let mut suite: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let base = Path::new(&path).parent().unwrap();
    let case = &mut suite["cases"][0];
    for key in ["volume", "tf", "expected"] {
        let rel = case[key].as_str().unwrap().to_string();
        case[key] = serde_json::json!(base.join(rel).display().to_string());
    }
    case["blnd"] = serde_json::json!("mip");
    suite["cases"] = serde_json::json!([case.clone()]);
    let cases = dir.join("cases.json");
    std::fs::write(&cases, suite.to_string()).unwrap();
    input_error(&dir, &["conformance", &cases.display().to_string(), "--backend", "cpu"], "unknown field `blnd`");
}
