//! Transfer functions: parsing (SPEC JSON and ParaView), validation
//! errors, exact evaluation with steps, `max_opacity`, presets.

use std::path::PathBuf;

use ocray::tf::{load, parse_str, preset, presets, ControlPoint, TfError, TfValues, TransferFunction};

/// `../shared` next to the repository (SPEC 9's layout).
fn shared(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("shared").join(rel);
    assert!(p.exists(), "{} is missing: these tests read ../shared", p.display());
    p
}

fn pts(list: &[[f64; 5]]) -> Vec<ControlPoint> {
    list.iter().map(|p| ControlPoint { s: p[0], rgba: [p[1], p[2], p[3], p[4]] }).collect()
}

fn tf(list: &[[f64; 5]]) -> TransferFunction {
    TransferFunction::from_points(pts(list)).expect("valid test TF")
}

fn close(a: [f64; 4], b: [f64; 4], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

/// 0, 1/n, ..., 1, plus every control point and its neighbours 1e-9 away.
fn probes(t: &TransferFunction, n: usize) -> Vec<f64> {
    let mut s: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
    for p in t.points() {
        s.extend([p.s - 1e-9, p.s, p.s + 1e-9]);
    }
    s.retain(|x| (0.0..=1.0).contains(x));
    s
}

fn assert_same(a: &TransferFunction, b: &TransferFunction, tol: f64) {
    for s in probes(a, 10_000).into_iter().chain(probes(b, 10)) {
        let (x, y) = (a.eval(s), b.eval(s));
        assert!(close(x, y, tol), "at s = {s}: {x:?} vs {y:?}");
    }
}

fn err(text: &str) -> TfError {
    match parse_str(text, 0.0, 255.0) {
        Ok(t) => panic!("accepted {text}: {t:?}"),
        Err(e) => e,
    }
}

#[test]
fn every_conformance_and_peer_tf_loads() {
    for dir in ["conformance/tfs", "peers/tfs"] {
        let mut n = 0;
        for entry in std::fs::read_dir(shared(dir)).expect("tfs folder") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "json") {
                let t = load(&path, 0.0, 255.0).unwrap_or_else(|e| panic!("{e}"));
                assert!(!t.points().is_empty());
                n += 1;
            }
        }
        assert!(n >= 2, "{dir}: only {n} TFs");
    }
}

#[test]
fn spec_file_is_read_exactly() {
    let t = load(&shared("conformance/tfs/phantom.json"), 0.0, 255.0).expect("phantom");
    let want = pts(&[
        [0.00, 0.0, 0.0, 0.0, 0.00],
        [0.25, 0.0, 0.0, 0.0, 0.00],
        [0.39, 0.3, 0.6, 1.0, 0.06],
        [0.50, 0.3, 0.6, 1.0, 0.00],
        [0.65, 0.0, 0.0, 0.0, 0.00],
        [0.78, 1.0, 0.4, 0.2, 0.60],
        [1.00, 1.0, 0.4, 0.2, 0.60],
    ]);
    assert_eq!(t.points(), &want[..]);
    // lo, hi do not touch positions in s.
    assert_eq!(load(&shared("conformance/tfs/phantom.json"), 7.0, 9.0).expect("phantom"), t);
}

#[test]
fn paraview_phantom_equals_phantom() {
    let spec = load(&shared("conformance/tfs/phantom.json"), 0.0, 255.0).expect("phantom");
    let pv = load(&shared("conformance/tfs/paraview_phantom.json"), 0.0, 255.0).expect("paraview");
    // x/255 rounds to exactly the doubles of 0.25, 0.39, 0.5, 0.65, 0.78
    // (checked), and the colour and opacity lists share every x, so the
    // merge gives the same seven points bit for bit.
    assert_eq!(pv, spec);
    assert_same(&pv, &spec, 1e-12);
}

#[test]
fn paraview_merges_colour_and_opacity_breakpoints() {
    // Colour at x = 0, 100; opacity at 0, 50, 100: colour is interpolated at 50.
    let text = r#"{"RGBPoints": [0, 0, 0, 0, 100, 1, 0.5, 0],
                   "Points": [0, 0, 0.5, 0, 50, 0.8, 0.5, 0, 100, 0.2, 0.5, 0]}"#;
    let t = parse_str(text, 0.0, 100.0).expect("merge");
    let want = tf(&[[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.25, 0.0, 0.8], [1.0, 1.0, 0.5, 0.0, 0.2]]);
    assert_same(&t, &want, 1e-15);
    assert_eq!(t.points().len(), 3);
}

#[test]
fn paraview_without_points_is_opaque() {
    let t = parse_str(r#"{"RGBPoints": [0, 0, 0, 0, 10, 1, 1, 1]}"#, 0.0, 10.0).expect("no Points");
    for s in [0.0, 0.3, 1.0] {
        assert_eq!(t.eval(s)[3], 1.0);
        assert!((t.eval(s)[0] - s).abs() < 1e-15);
    }
}

#[test]
fn paraview_list_takes_first_and_warnings_do_not_fail() {
    let text = r#"[{"ColorSpace": "Diverging", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1],
                    "Points": [0, 0, 0.3, 0.2, 1, 1, 0.5, 0]},
                   {"RGBPoints": [0, 1, 0, 0, 1, 1, 0, 0]}]"#;
    let t = parse_str(text, 0.0, 1.0).expect("list");
    assert_eq!(t.eval(1.0), [1.0, 1.0, 1.0, 1.0]);
    let (_, warnings) = TransferFunction::parse_with_warnings(text, None, 0.0, 1.0).expect("list");
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(warnings.iter().any(|w| w.contains("Diverging")));
    assert!(warnings.iter().any(|w| w.contains("midpoint") && w.contains("point 1")));
    let (_, none) = TransferFunction::parse_with_warnings(
        &std::fs::read_to_string(shared("conformance/tfs/paraview_phantom.json")).expect("read"),
        None,
        0.0,
        255.0,
    )
    .expect("phantom");
    assert!(none.is_empty(), "{none:?}");
}

#[test]
fn paraview_steps_stay_right_continuous() {
    // Colour steps at x = 50, opacity steps at x = 70 (both from ParaView's
    // repeated x).
    let text = r#"{"RGBPoints": [0, 0, 0, 0, 50, 0, 0, 0, 50, 1, 1, 1, 100, 1, 1, 1],
                   "Points": [0, 0.1, 0.5, 0, 70, 0.1, 0.5, 0, 70, 0.9, 0.5, 0, 100, 0.9, 0.5, 0]}"#;
    let t = parse_str(text, 0.0, 100.0).expect("steps");
    assert_eq!(t.eval(0.5), [1.0, 1.0, 1.0, 0.1]);
    assert_eq!(t.eval(0.5 - 1e-12), [0.0, 0.0, 0.0, 0.1]);
    assert_eq!(t.eval(0.7), [1.0, 1.0, 1.0, 0.9]);
    assert_eq!(t.eval(0.7 - 1e-12), [1.0, 1.0, 1.0, 0.1]);
    assert_eq!(t.max_opacity(0.0, 0.7 - 1e-9), 0.1);
    assert_eq!(t.max_opacity(0.0, 0.7), 0.9);
}

#[test]
fn paraview_inverted_ramp() {
    // lo = 100, hi = 0: s = 1 - x/100. Colour rises with x, so falls with s.
    let text = r#"{"RGBPoints": [0, 0, 0, 0, 100, 1, 1, 1],
                   "Points": [0, 0, 0.5, 0, 40, 0.2, 0.5, 0, 40, 0.6, 0.5, 0, 100, 1, 0.5, 0]}"#;
    let t = parse_str(text, 100.0, 0.0).expect("inverted");
    let s = t.points().iter().map(|p| p.s).collect::<Vec<_>>();
    assert!(s.windows(2).all(|w| w[0] <= w[1]), "{s:?}");
    for x in [0.0, 10.0, 39.0, 41.0, 75.0, 100.0] {
        let v = t.eval(1.0 - x / 100.0);
        let a = if x < 40.0 { 0.2 * x / 40.0 } else { 0.6 + 0.4 * (x - 40.0) / 60.0 };
        assert!((v[0] - x / 100.0).abs() < 1e-12 && (v[3] - a).abs() < 1e-12, "x = {x}: {v:?}");
    }
    // At the step (s = 0.6) the smaller-x (larger-s) side holds.
    assert!((t.eval(0.6)[3] - 0.2).abs() < 1e-12);
    assert!((t.eval(0.6 - 1e-9)[3] - 0.6).abs() < 1e-6);
}

#[test]
fn paraview_points_outside_range_are_clipped() {
    // x from -100 to 300 mapped with 0..200: s from -0.5 to 1.5.
    let text = r#"{"RGBPoints": [-100, 0, 0, 0, 300, 1, 1, 1],
                   "Points": [-100, 0, 0.5, 0, 100, 1, 0.5, 0, 300, 0, 0.5, 0]}"#;
    let t = parse_str(text, 0.0, 200.0).expect("clip");
    assert_eq!(t.points().first().map(|p| p.s), Some(0.0));
    assert_eq!(t.points().last().map(|p| p.s), Some(1.0));
    for i in 0..=100 {
        let s = i as f64 / 100.0;
        let x = 200.0 * s;
        let a = if x <= 100.0 { (x + 100.0) / 200.0 } else { (300.0 - x) / 200.0 };
        let want = [(x + 100.0) / 400.0, (x + 100.0) / 400.0, (x + 100.0) / 400.0, a];
        assert!(close(t.eval(s), want, 1e-12), "s = {s}: {:?} vs {want:?}", t.eval(s));
    }
    // Entirely outside: constant.
    let t = parse_str(r#"{"RGBPoints": [300, 0.2, 0.4, 0.6, 400, 1, 1, 1]}"#, 0.0, 200.0).expect("above");
    assert_eq!(t.points().len(), 1);
    assert_eq!(t.eval(0.5), [0.2, 0.4, 0.6, 1.0]);
}

#[test]
fn paraview_needs_a_range() {
    let e = err_range(r#"{"RGBPoints": [0, 0, 0, 0]}"#, 5.0, 5.0);
    assert!(matches!(e.problem(), TfError::BadRange { .. }), "{e}");
    assert!(e.to_string().contains("lo == hi"), "{e}");
}

fn err_range(text: &str, lo: f64, hi: f64) -> TfError {
    parse_str(text, lo, hi).expect_err("bad range accepted")
}

#[test]
fn tf_values_override_the_format() {
    // SPEC points read as data values 0..200: s = x/200.
    let text = r#"{"points": [[0, 0, 0, 0, 0], [100, 1, 1, 1, 1]]}"#;
    let (t, _) = TransferFunction::parse_with_warnings(text, Some(TfValues::Data), 0.0, 200.0).expect("data");
    assert_eq!(t.eval(0.25), [0.5, 0.5, 0.5, 0.5]);
    assert_eq!(t.eval(0.75), [1.0, 1.0, 1.0, 1.0]);
    assert!(parse_str(text, 0.0, 200.0).is_err(), "s = 100 is outside [0, 1]");
    assert_eq!("data".parse::<TfValues>(), Ok(TfValues::Data));
    assert_eq!("s".parse::<TfValues>(), Ok(TfValues::S));
    assert!("x".parse::<TfValues>().is_err());
}

#[test]
fn bad_files_are_rejected_with_the_point_named() {
    let e = err(r#"{"points": [[0, 0, 0, 0, 0], [0.4, 0, 0, 0, 0], [0.2, 0, 0, 0, 0]]}"#);
    assert!(matches!(e, TfError::Unsorted { index: 3, prev_index: 2, .. }), "{e:?}");
    assert_eq!(e.to_string(), "point 3 (s = 0.2) is before point 2 (s = 0.4): points must be sorted by s");

    let e = err(r#"{"points": [[0, 0, 0, 0, 0], [0.5, 0, 0, 0, 1.5]]}"#);
    assert_eq!(e.to_string(), "point 2: opacity 1.5 is outside [0, 1]");
    let e = err(r#"{"points": [[0, 0, -0.1, 0, 0]]}"#);
    assert_eq!(e.to_string(), "point 1: green -0.1 is outside [0, 1]");
    let e = err(r#"{"points": [[1.2, 0, 0, 0, 0]]}"#);
    assert_eq!(e.to_string(), "point 1: s 1.2 is outside [0, 1]");

    assert!(matches!(err(r#"{"points": []}"#), TfError::Empty));
    assert_eq!(err(r#"{"points": []}"#).to_string(), "no control points");
    assert!(matches!(err(r#"{"RGBPoints": []}"#), TfError::Empty));

    for text in ["", "{", "points: 1", r#"{"points": [[0, 0, 0, 0, NaN]]}"#, r#"{"points": [[0, 0, 0, 0, 1e400]]}"#] {
        let e = err(text);
        assert!(matches!(e, TfError::NotJson(_)), "{text}: {e:?}");
        assert!(e.to_string().starts_with("not JSON: "), "{e}");
    }

    // Trailing commas, as ParaView writes and reads them, are accepted
    // (not inside strings); everything else that is not JSON stays refused.
    let strict =
        ocray::tf::parse_str(r#"[{"Name": "x, y", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]}]"#, 0.0, 1.0).unwrap();
    let lenient =
        ocray::tf::parse_str("[{\"Name\": \"x, y\", \"RGBPoints\": [0, 0, 0, 0, 1, 1, 1, 1,],\n },\n]", 0.0, 1.0)
            .unwrap();
    assert_eq!(strict, lenient);
    assert!(matches!(err(r#"{"points": [[0, 0, 0, 0, 0],, ]}"#), TfError::NotJson(_)));

    let e = err(r#"{"points": [[0, 0, 0, 0, "NaN"]]}"#);
    assert_eq!(e.to_string(), "point 1: opacity is \"NaN\", not a number");
    let e = err(r#"{"points": [[0, 0, 0, 0]]}"#);
    assert!(e.to_string().starts_with("point 1: expected 5 numbers"), "{e}");
    assert!(matches!(err("[]"), TfError::Format(_)));
    assert!(matches!(err("{}"), TfError::Format(_)));
    assert!(matches!(err("3"), TfError::Format(_)));

    let e = err(r#"{"RGBPoints": [0, 0, 0, 0, 200, 0, 2, 0]}"#);
    assert_eq!(e.to_string(), "RGBPoints point 2: green 2 is outside [0, 1]");
    let e = err(r#"{"RGBPoints": [0, 0, 0, 0, 200, 0, 1, 0, 100, 0, 0, 0]}"#);
    assert_eq!(
        e.to_string(),
        "RGBPoints point 3 (x = 100) is before RGBPoints point 2 (x = 200): points must be sorted by x"
    );
    let e = err(r#"{"RGBPoints": [0, 0, 0, 0], "Points": [0, 1.5, 0.5, 0]}"#);
    assert_eq!(e.to_string(), "Points point 1: opacity 1.5 is outside [0, 1]");
    let e = err(r#"{"RGBPoints": [0, 0, 0, 0, 1]}"#);
    assert!(e.to_string().contains("multiple of 4"), "{e}");
}

#[test]
fn nan_and_infinity_are_named() {
    let e = TransferFunction::from_points(pts(&[[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 0.0, f64::NAN, 0.0, 0.0]]))
        .expect_err("NaN accepted");
    assert_eq!(e.to_string(), "point 2: green is NaN, not a finite number");
    let e = TransferFunction::from_points(pts(&[[f64::INFINITY, 0.0, 0.0, 0.0, 0.0]])).expect_err("inf accepted");
    assert_eq!(e.to_string(), "point 1: s is inf, not a finite number");
    // NaN s must not slip through the sortedness check either.
    let e = TransferFunction::from_points(pts(&[[0.0, 0.0, 0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0, 0.0, 0.0]]))
        .expect_err("NaN s accepted");
    assert!(matches!(e, TfError::NotFinite { index: 2, .. }), "{e:?}");
    assert!(TransferFunction::from_points(Vec::new()).is_err());
}

#[test]
fn errors_from_files_name_the_file() {
    let dir = std::env::temp_dir().join(format!("ocray-tf-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("tf.json");
    std::fs::write(&path, r#"{"points": [[0, 0, 0, 0, 0], [0.4, 0, 0, 0, 0], [0.2, 0, 0, 0, 0]]}"#).expect("write");
    let e = load(&path, 0.0, 1.0).expect_err("unsorted accepted");
    assert_eq!(
        e.to_string(),
        format!("{}: point 3 (s = 0.2) is before point 2 (s = 0.4): points must be sorted by s", path.display())
    );
    assert!(matches!(e.problem(), TfError::Unsorted { .. }));
    std::fs::write(&path, "not json").expect("write");
    let e = load(&path, 0.0, 1.0).expect_err("text accepted");
    assert!(e.to_string().starts_with(&format!("{}: not JSON: ", path.display())), "{e}");
    assert!(!e.to_string().contains('\n'));
    let missing = dir.join("missing.json");
    let e = load(&missing, 0.0, 1.0).expect_err("missing file accepted");
    assert!(e.to_string().starts_with(&format!("{}: cannot read: ", missing.display())), "{e}");

    // Warnings name the file too.
    std::fs::write(&path, r#"{"ColorSpace": "Lab", "RGBPoints": [0, 0, 0, 0]}"#).expect("write");
    let (_, w) = TransferFunction::load_with_warnings(&path, None, 0.0, 1.0).expect("Lab");
    assert_eq!(w.len(), 1);
    assert!(w[0].starts_with(&format!("{}: ColorSpace 'Lab'", path.display())), "{w:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn eval_is_exact_at_and_between_points() {
    // Dyadic positions, so the weights are exact in f64.
    let t = tf(&[[0.25, 0.0, 0.25, 1.0, 0.0], [0.75, 1.0, 0.75, 0.0, 0.5]]);
    assert_eq!(t.eval(0.25), [0.0, 0.25, 1.0, 0.0]);
    assert_eq!(t.eval(0.75), [1.0, 0.75, 0.0, 0.5]);
    assert_eq!(t.eval(0.5), [0.5, 0.5, 0.5, 0.25]);
    assert_eq!(t.eval(0.375), [0.25, 0.375, 0.75, 0.125]);
    // Constant beyond the ends.
    assert_eq!(t.eval(0.0), t.eval(0.25));
    assert_eq!(t.eval(1.0), t.eval(0.75));
    for i in 0..=40 {
        let s = 0.25 + 0.5 * i as f64 / 40.0;
        let w = (s - 0.25) / 0.5;
        assert!(close(t.eval(s), [w, 0.25 + 0.5 * w, 1.0 - w, 0.5 * w], 1e-15), "s = {s}");
    }
}

#[test]
fn steps_are_right_continuous() {
    let t = tf(&[
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.5, 0.0, 0.0, 0.0, 0.2],
        [0.5, 1.0, 1.0, 1.0, 0.8],
        [1.0, 1.0, 1.0, 1.0, 0.8],
    ]);
    assert_eq!(t.eval(0.5), [1.0, 1.0, 1.0, 0.8]);
    assert!(close(t.eval(0.5 - 1e-12), [0.0, 0.0, 0.0, 0.2], 1e-11));
    // A step at s = 0 and one at s = 1.
    let t = tf(&[
        [0.0, 0.0, 0.0, 0.0, 0.1],
        [0.0, 0.0, 0.0, 0.0, 0.3],
        [1.0, 0.0, 0.0, 0.0, 0.5],
        [1.0, 0.0, 0.0, 0.0, 0.9],
    ]);
    assert_eq!(t.eval(0.0)[3], 0.3);
    assert_eq!(t.eval(1.0)[3], 0.9);
    assert!((t.eval(1.0 - 1e-12)[3] - 0.5).abs() < 1e-11);
    // Three points on one s: the last holds.
    let t = tf(&[[0.5, 0.0, 0.0, 0.0, 0.1], [0.5, 0.0, 0.0, 0.0, 0.7], [0.5, 0.0, 0.0, 0.0, 0.4]]);
    assert_eq!(t.eval(0.5)[3], 0.4);
    assert_eq!(t.eval(0.4)[3], 0.1);
}

#[test]
fn max_opacity_over_intervals() {
    let t = tf(&[
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.0, 0.0, 0.0, 0.0],
        [0.4, 0.0, 0.0, 0.0, 0.6],
        [0.5, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.0, 0.0, 0.0, 0.9],
        [0.8, 0.0, 0.0, 0.0, 0.1],
    ]);
    assert_eq!(t.max_opacity(0.0, 0.3), 0.0);
    assert_eq!(t.max_opacity(0.5, 0.7 - 1e-9), 0.0);
    assert_eq!(t.max_opacity(0.2, 0.45), 0.6);
    assert_eq!(t.max_opacity(0.45, 0.2), 0.6);
    assert!((t.max_opacity(0.32, 0.35) - 0.3).abs() < 1e-12);
    // The step's upper value counts at its own s, the lower one only left of it.
    assert_eq!(t.max_opacity(0.7, 0.7), 0.9);
    assert_eq!(t.max_opacity(0.6, 0.7), 0.9);
    assert!((t.max_opacity(0.75, 1.0) - 0.5).abs() < 1e-12);
    assert_eq!(t.max_opacity(0.9, 1.0), 0.1);
}

#[test]
fn to_json_round_trips() {
    for name in presets().iter().map(|p| p.name) {
        let t = preset(name).expect("preset");
        let text = t.to_json();
        assert_eq!(parse_str(&text, 0.0, 1.0).expect("round trip"), t, "{name}:\n{text}");
    }
    let t = tf(&[[0.0, 0.1, 0.2, 0.3, 1e-20], [1.0 / 3.0, 1.0, 1.0, 1.0, 0.123456789012345]]);
    assert_eq!(parse_str(&t.to_json(), 0.0, 1.0).expect("round trip"), t);
}

#[test]
fn presets_are_valid_and_equal_their_files() {
    let names: Vec<&str> = presets().iter().map(|p| p.name).collect();
    for want in ["grey-ramp", "phantom", "ct-bone", "mri-brain", "engine"] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    for p in presets() {
        assert!(p.tf().is_some(), "{} invalid", p.name);
        assert!(!p.description.is_empty());
        assert_eq!(preset(p.name), p.tf());
    }
    assert!(preset("no-such").is_none());
    for (name, file) in [
        ("grey-ramp", "conformance/tfs/ramp.json"),
        ("phantom", "conformance/tfs/phantom.json"),
        ("ct-bone", "conformance/tfs/ct.json"),
        ("mri-brain", "conformance/tfs/brain.json"),
        ("engine", "peers/tfs/engine.json"),
    ] {
        let from_file = load(&shared(file), 0.0, 1.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(preset(name), Some(from_file), "{name} vs {file}");
    }
    // grey-ramp: rgb = s.
    let g = preset("grey-ramp").expect("grey-ramp");
    for s in [0.0, 0.25, 1.0] {
        let v = g.eval(s);
        assert!(v[0] == s && v[1] == s && v[2] == s && v[3] <= 0.3);
    }
}

/// `tests/fixtures/tf/paraview_colormaps_subset.json`: three of ParaView's
/// ColorMaps.json presets (trailing commas as ParaView writes them) and an
/// indexed one.
fn colormaps() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tf/paraview_colormaps_subset.json");
    std::fs::read_to_string(p).expect("fixture")
}

fn read(name: Option<&str>, rescale: Option<bool>) -> ocray::tf::TfRead {
    ocray::tf::TfRead { values: None, name: name.map(str::to_owned), rescale }
}

#[test]
fn a_named_preset_is_rescaled_and_given_an_opacity_ramp() {
    use ocray::tf::parse_str_with;
    let text = colormaps();
    assert_eq!(
        ocray::tf::preset_names(&text).unwrap(),
        ["Cool to Warm", "Black-Body Radiation", "X Ray", "Qualitative"].map(|n| Some(n.to_string()))
    );
    // Rescaled: the preset's x range 0..1 onto lo..hi, whatever they are,
    // so s = x; opacity from 0 at the first x to 1 at the last (SPEC 8).
    let want = tf(&[
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.4, 0.901960784314, 0.0, 0.0, 0.4],
        [0.8, 0.901960784314, 0.901960784314, 0.0, 0.8],
        [1.0, 1.0, 1.0, 1.0, 1.0],
    ]);
    for (lo, hi) in [(0.0, 255.0), (-1024.0, 3071.0), (10.0, 2.0)] {
        let (got, warnings) = parse_str_with(&text, &read(Some("Black-Body Radiation"), None), lo, hi).unwrap();
        assert!(warnings.is_empty());
        for s in probes(&want, 40) {
            assert!(close(got.eval(s), want.eval(s), 1e-12), "s = {s}: {:?} vs {:?}", got.eval(s), want.eval(s));
        }
    }
    // Case is forgiven where the match is unique.
    let (a, _) = parse_str_with(&text, &read(Some("x ray"), None), 0.0, 1.0).unwrap();
    assert_eq!(a.eval(0.25), [0.75, 0.75, 0.75, 0.25]);
    // Not rescaled: x stays a data value mapped with lo, hi; the ramp too.
    let (b, _) = parse_str_with(&text, &read(Some("X Ray"), Some(false)), 0.0, 4.0).unwrap();
    assert_eq!(b.eval(0.125), [0.5, 0.5, 0.5, 0.5]);
    assert_eq!(b.eval(0.5), [0.0, 0.0, 0.0, 1.0]);
    // Without a name the first preset is taken, opacity 1, no rescaling;
    // the Diverging colour space warns.
    let (c, w) = parse_str_with(&text, &read(None, None), 0.0, 2.0).unwrap();
    assert_eq!(c.eval(1.0)[3], 1.0);
    assert!(close(c.eval(0.25), [0.865, 0.865, 0.865, 1.0], 1e-12));
    assert_eq!(w.len(), 1, "{w:?}");
    // Rescaling asked for on a single file: s = x over its range, opacity 1.
    let (d, _) = parse_str_with(&text, &read(None, Some(true)), 0.0, 2.0).unwrap();
    assert!(close(d.eval(0.5), [0.865, 0.865, 0.865, 1.0], 1e-12));
}

#[test]
fn preset_names_that_do_not_fit_are_refused_in_one_line() {
    use ocray::tf::parse_str_with;
    let text = colormaps();
    let e = parse_str_with(&text, &read(Some("Cool"), None), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("no preset named 'Cool'") && e.contains("'Cool to Warm'") && !e.contains('\n'), "{e}");
    let e = parse_str_with(&text, &read(Some("Qualitative"), None), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("indexed"), "{e}");
    let spec = r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}"#;
    let e = parse_str_with(spec, &read(None, Some(true)), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("rescaling applies to ParaView"), "{e}");
    let e = parse_str_with(spec, &read(Some("x"), None), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("no preset named 'x' among the file's 1 presets"), "{e}");
}

#[test]
fn window_and_level_make_a_grey_ramp_in_data_values() {
    // Window 400 at level 40 (a CT soft-tissue window) on data -1000..3000.
    let t = ocray::tf::window_level(400.0, 40.0, -1000.0, 3000.0).unwrap();
    let s = |x: f64| (x + 1000.0) / 4000.0;
    assert_eq!(t.eval(s(-160.0)), [0.0; 4]);
    assert!(close(t.eval(s(40.0)), [0.5; 4], 1e-12));
    assert!(close(t.eval(s(240.0)), [1.0; 4], 1e-12));
    assert_eq!(t.eval(s(2000.0)), [1.0; 4]);
    assert_eq!(t.eval(s(-900.0)), [0.0; 4]);
    for (w, l) in [(0.0, 40.0), (-5.0, 0.0), (f64::NAN, 0.0), (10.0, f64::INFINITY)] {
        assert!(ocray::tf::window_level(w, l, 0.0, 1.0).is_err(), "{w} {l}");
    }
}

#[test]
fn slicer_presets_are_in_data_values() {
    let all = ocray::tf::data_presets();
    assert!(all.len() >= 18);
    for p in all {
        p.tf(-1024.0, 3071.0).unwrap_or_else(|e| panic!("{}: {e}", p.name));
    }
    // CT-Bone: transparent up to -16.4458 HU, 0.715686 at 641.385 HU.
    let bone = all.iter().find(|p| p.name == "CT-Bone").unwrap();
    let (lo, hi) = (-1024.0, 3071.0);
    let t = bone.tf(lo, hi).unwrap();
    let s = |x: f64| (x - lo) / (hi - lo);
    assert_eq!(t.eval(s(-500.0))[3], 0.0);
    assert!((t.eval(s(641.385))[3] - 0.715686).abs() < 1e-9);
    assert!(close(t.eval(s(641.385)), [0.905882, 0.815686, 0.552941, 0.715686], 1e-9));
    // Opacity and colour points at different x merge exactly (CT-Fat's
    // colour has points where its opacity has none).
    let fat = all.iter().find(|p| p.name == "CT-Fat").unwrap().tf(-1000.0, 3000.0).unwrap();
    let sf = |x: f64| (x + 1000.0) / 4000.0;
    assert!((fat.eval(sf(-80.0))[3] - 0.15).abs() < 1e-12);
    assert_eq!(fat.eval(sf(0.0))[3], 0.0);
}

#[test]
fn the_automatic_tf_hides_the_background_and_shows_the_object() {
    use ocray::render::Normalise;
    use ocray::volume::{Volume, Voxels};
    // 70% background at 10 (noise 8..12), 30% object at 150..230.
    let n = 20 * 20 * 20;
    let v: Vec<u8> = (0..n).map(|i| if i % 10 < 7 { 8 + (i % 5) as u8 } else { 150 + (i % 81) as u8 }).collect();
    let vol = Volume::new([20, 20, 20], [1.0; 3], Voxels::U8(v)).unwrap();
    let norm = Normalise { lo: 0.0, hi: 255.0 };
    let t = ocray::render::auto_tf(&vol, &norm).unwrap();
    for bg in 8..=12 {
        assert_eq!(t.eval(bg as f64 / 255.0)[3], 0.0, "background {bg} is transparent");
    }
    assert!(t.eval(200.0 / 255.0)[3] > 0.0 && t.eval(230.0 / 255.0)[3] > t.eval(160.0 / 255.0)[3]);
    // A one-valued volume still gets a valid TF.
    let flat = Volume::new([4, 4, 4], [1.0; 3], Voxels::U8(vec![7; 64])).unwrap();
    ocray::render::auto_tf(&flat, &norm).unwrap();
}

#[test]
fn volview_opacity_points_read_in_data_values_like_the_slicer_presets() {
    use ocray::tf::parse_str_with;
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tf/volview_presets_subset.json");
    let text = std::fs::read_to_string(p).unwrap();
    let (lo, hi) = (-1024.0, 3071.0);
    for name in ["CT-Bone", "MR-Default"] {
        let (got, w) = parse_str_with(&text, &read(Some(name), Some(false)), lo, hi).unwrap();
        assert!(w.is_empty(), "{w:?}");
        let slicer = ocray::tf::data_presets().iter().find(|p| p.name == name).unwrap().tf(lo, hi).unwrap();
        for s in probes(&slicer, 200) {
            assert!(close(got.eval(s), slicer.eval(s), 1e-12), "{name} s = {s}");
        }
    }
    let both = r#"{"RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1], "Points": [0, 0, 0.5, 0], "OpacityPoints": [0, 0]}"#;
    let e = parse_str_with(both, &read(None, None), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("both"), "{e}");
    let odd = r#"{"RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1], "OpacityPoints": [0, 0, 1]}"#;
    let e = parse_str_with(odd, &read(None, None), 0.0, 1.0).unwrap_err().to_string();
    assert!(e.contains("OpacityPoints") && e.contains("multiple of 2"), "{e}");
}
