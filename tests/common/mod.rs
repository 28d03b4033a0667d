//! Helpers shared by the integration tests.

/// Random scenes for the differential tests.
#[allow(dead_code)]
pub mod random;

use ocray::conformance::{load_cases, run_case};
use ocray::render::Backend;
use std::path::Path;

/// Runs every axis conformance case on `backend`; panics listing the
/// failures.
#[allow(dead_code)]
pub fn assert_conformance(backend: &mut dyn Backend) {
    assert_suite(backend, "cases.json", 93);
}

/// Runs every oblique conformance case (SPEC 7) on `backend`.
#[allow(dead_code)]
pub fn assert_oblique_conformance(backend: &mut dyn Backend) {
    assert_suite(backend, "oblique/cases.json", 25);
}

/// Every views case (SPEC 10–12) of `../shared/conformance/views/`.
#[allow(dead_code)]
pub fn assert_views_conformance(backend: &mut dyn Backend) {
    assert_suite(backend, "views/cases.json", 31);
}

/// Runs the suite `../shared/conformance/<suite>` (`count` cases).
fn assert_suite(backend: &mut dyn Backend, suite: &str, count: usize) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance").join(suite);
    let (base, cases) = load_cases(&path).expect("the conformance suite in ../shared");
    assert_eq!(cases.len(), count);
    let mut failed = vec![];
    for case in &cases {
        let r = run_case(backend, &base, case);
        if !r.passed() {
            failed.push(format!(
                "{}: max diff {:e} > {:e} {}",
                r.name,
                r.max_diff,
                r.tolerance,
                r.error.unwrap_or_default()
            ));
        }
    }
    assert!(failed.is_empty(), "{} failed:\n{}", failed.len(), failed.join("\n"));
}

/// The oblique directions CPU and Vulkan are compared along on the engine:
/// principal axes z and y (the viewer on the -y side). None has a cell a
/// hair from a slice's edge (tests/oblique.rs checks it).
#[allow(dead_code)]
pub const ENGINE_OBLIQUE_DIRS: &[[f64; 3]] = &[[1.0, 0.6, 2.0], [0.45, -1.0, 0.3]];

/// The same for the MNI template: principal axes x (the viewer on the +x
/// side) and z (from below).
#[allow(dead_code)]
pub const MNI_OBLIQUE_DIRS: &[[f64; 3]] = &[[1.0, 0.35, -0.5], [0.3, -0.4, -1.0]];

/// The band of rows compared along an oblique view: 20 rows across the
/// whole width at mid-height (so it holds rays that leave the lattice at
/// both sides).
#[allow(dead_code)]
pub fn oblique_band(vol: &ocray::volume::Volume, view: &ocray::render::ViewSpec) -> ocray::render::Region {
    let p = ocray::render::RenderParams { view: view.clone(), ..Default::default() };
    let (w, h) = ocray::render::prepare(vol, &p).expect("a view").image_size();
    ocray::render::Region { x: 0, y: h / 2 - 10, width: w, height: 20 }
}

/// A fresh directory under the system temp dir, removed with all in it
/// when dropped (a leaked one per call once filled /tmp).
#[allow(dead_code)]
pub struct TempDir(pub std::path::PathBuf);

#[allow(dead_code)]
impl TempDir {
    /// `ocray-TAG-PID-N`, N counting calls in this process.
    pub fn new(tag: &str) -> TempDir {
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("ocray-{tag}-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("temp dir {}: {e}", dir.display()));
        TempDir(dir)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A file in a [`TempDir`] of its own: the path, and the directory's guard.
#[allow(dead_code)]
pub struct TempFile {
    /// Removes the file's directory when dropped.
    pub dir: TempDir,
    /// The file.
    pub path: std::path::PathBuf,
}

impl std::ops::Deref for TempFile {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for TempFile {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

/// The numbers of a JSON list (expected values of the fixtures).
#[allow(dead_code)]
pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect()).unwrap_or_default()
}

/// Every stored voxel as f64, x fastest.
#[allow(dead_code)]
pub fn stored_values(v: &ocray::volume::Volume) -> Vec<f64> {
    use ocray::volume::Voxels;
    match v.voxels() {
        Voxels::U8(a) => a.iter().map(|&x| x as f64).collect(),
        Voxels::U16(a) => a.iter().map(|&x| x as f64).collect(),
        Voxels::I16(a) => a.iter().map(|&x| x as f64).collect(),
        Voxels::F32(a) => a.iter().map(|&x| x as f64).collect(),
    }
}

/// Reads a child's pipe to its end on a thread of its own (so that a full
/// stdout cannot block a child writing stderr); the text, lossily UTF-8.
#[allow(dead_code)]
pub fn drain(mut pipe: impl std::io::Read + Send + 'static) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = pipe.read_to_end(&mut s);
        String::from_utf8_lossy(&s).into_owned()
    })
}

/// Waits for `child`, polling; one still running after `hang` is killed
/// and fails the test (`what` names it).
#[allow(dead_code)]
pub fn wait_or_kill(
    child: &mut std::process::Child,
    hang: std::time::Duration,
    what: &str,
) -> std::process::ExitStatus {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait for the child") {
            return s;
        }
        if start.elapsed() > hang {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} hung for more than {hang:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Partial images of slabs (alpha `1 − T`), front first, composited with
/// the over operator `(I, T) = (I_front + T_front·I_back, T_front·T_back)`
/// as rank 0 of `--cluster slabs` composites them.
#[allow(dead_code)]
pub fn over(parts: &[Vec<[f32; 4]>]) -> Vec<[f32; 4]> {
    let len = parts.first().map_or(0, Vec::len);
    (0..len)
        .map(|i| {
            let (mut c, mut t) = ([0.0f32; 3], 1.0f32);
            for part in parts {
                let px = part[i];
                for k in 0..3 {
                    c[k] = t.mul_add(px[k], c[k]);
                }
                t *= 1.0 - px[3];
            }
            [c[0], c[1], c[2], 1.0 - t]
        })
        .collect()
}

/// One slab of sort-last rendering (see [`slabs`]).
#[allow(dead_code)]
pub struct Slab {
    /// The slab volume: its cells' planes and the one beside them on each
    /// side (their gradients read it), cropped from the whole.
    pub vol: ocray::volume::Volume,
    /// The view-order cells to march: of the whole lattice for an oblique
    /// view, of the slab volume for an axis view.
    pub cells: (usize, usize),
    /// The whole lattice's plane that is the slab volume's first.
    pub plane0: usize,
}

/// `vol` cut along axis `a` into three slabs of whole cells, front first
/// for a viewer looking along `+a` where `positive` (else along `−a`); the
/// cells counted as an oblique view counts them (`oblique`: the whole
/// lattice's) or as an axis view does (the slab volume's).
#[allow(dead_code)]
pub fn slabs(vol: &ocray::volume::Volume, a: usize, positive: bool, oblique: bool) -> Vec<Slab> {
    let len = vol.dims()[a];
    let cuts = [0, (len - 1) / 3, 2 * (len - 1) / 3 + 1, len - 1];
    let mut out: Vec<Slab> = cuts
        .windows(2)
        .map(|w| {
            let (c0, c1) = (w[0], w[1]);
            let (lo, hi) = (c0.saturating_sub(1), (c1 + 1).min(len - 1));
            let slab = vol.crop(a, lo, hi).expect("a slab of the volume");
            // View order: from the viewer's side.
            let (n, c0, c1) = if oblique { (len, c0, c1) } else { (hi - lo + 1, c0 - lo, c1 - lo) };
            let cells = if positive { (c0, c1) } else { (n - 1 - c1, n - 1 - c0) };
            Slab { vol: slab, cells, plane0: lo }
        })
        .collect();
    if !positive {
        out.reverse();
    }
    out
}

/// Every file and folder under `root` with its bytes (a symbolic link
/// with its target's name, a folder with `/`), to show that a refused command changed and added
/// nothing.
#[allow(dead_code)]
pub fn snapshot(root: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    fn walk(p: &Path, out: &mut std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>) {
        let m = std::fs::symlink_metadata(p).expect("stat");
        if m.file_type().is_symlink() {
            out.insert(p.to_path_buf(), std::fs::read_link(p).expect("link").into_os_string().into_encoded_bytes());
        } else if m.is_dir() {
            // A folder counts too (a command must not leave an empty one).
            out.insert(p.to_path_buf(), b"/".to_vec());
            for e in std::fs::read_dir(p).expect("read folder").flatten() {
                walk(&e.path(), out);
            }
        } else {
            out.insert(p.to_path_buf(), std::fs::read(p).expect("read"));
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(root, &mut out);
    out
}
