//! Cluster rendering under `mpirun` (feature `mpi`): every mode, 1 to 4
//! ranks (oversubscribed on a small machine), both tile sizes, axis and
//! oblique views, on the engine and a conformance phantom, gives exactly
//! the single-process image (CPU backend: bit-identical); a failing rank,
//! a rank that never answers and bad input end the job with one line and a
//! non-zero exit, and no image.
#![cfg(feature = "mpi")]

mod common;

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ocray");

fn shared(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel).display().to_string()
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ocray-cluster-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    took: Duration,
    /// `mpirun` died of a signal after its own crash report.
    launcher_crashed: bool,
}

/// `mpirun --quiet --oversubscribe -np P ocray ARGS` (as root, OpenMPI's
/// permission variables set).
///
/// Two faults of OpenMPI 4.1's launcher, not of ocray, are met here about
/// once in a few hundred jobs on this box, under the load of the other
/// tests: after a rank's `MPI_Abort` its event loop may print `[warn] Epoll
/// MOD(1) on fd N failed ...` (dropped from stderr: it is the launcher's,
/// not a rank's), or `mpirun` may go on waiting for ranks that have all
/// exited (a launch still running after [`MPIRUN_LIMIT`] is killed and run
/// once more; a second such launch fails the test, so a rank that really
/// hangs still does), or `mpirun` itself may die of a segfault in
/// `PMIx_server_finalize` while it tears an aborted job down (a known
/// OpenMPI fault, open-mpi/ompi#13650; run once more, likewise). A rank's
/// own crash does not look like that: `mpirun` then exits with a code.
fn mpirun(np: usize, args: &[&str], env: &[(&str, &str)]) -> Run {
    for attempt in 1..=2 {
        match launch(np, args, env) {
            Some(run) if run.launcher_crashed => {
                eprintln!("mpirun {args:?} (attempt {attempt}) crashed itself: {}", run.stderr)
            }
            Some(run) => return run,
            None => eprintln!("mpirun {args:?} (attempt {attempt}) still running after {MPIRUN_LIMIT:?}: killed"),
        }
    }
    panic!("mpirun {args:?} hung or crashed twice");
}

/// One `mpirun`; `None` when it outlives [`MPIRUN_LIMIT`] (killed).
fn launch(np: usize, args: &[&str], env: &[(&str, &str)]) -> Option<Run> {
    let mut cmd = Command::new("mpirun");
    cmd.args(["--quiet", "--oversubscribe", "-np", &np.to_string(), BIN]).args(args);
    cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1").env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    // One job at a time: two mpiruns at once on this 2-core box once left
    // a launcher waiting for ranks that had all exited (OpenMPI 4.1).
    let _one = MPIRUN.lock().unwrap_or_else(|e| e.into_inner());
    let t = Instant::now();
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mpirun (openmpi-bin) must be installed for the mpi feature's tests");
    let out_reader = common::drain(child.stdout.take().expect("stdout is piped"));
    let reader = common::drain(child.stderr.take().expect("stderr is piped"));
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait for mpirun") {
            break st;
        }
        if t.elapsed() >= MPIRUN_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            // The readers are left: a stray daemon may hold the pipes.
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let stderr: String = reader
        .join()
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with("[warn] Epoll MOD"))
        .map(|l| format!("{l}\n"))
        .collect();
    let stdout = out_reader.join().unwrap_or_default();
    // Killed by a signal: only the launcher itself dies so (see above).
    let launcher_crashed = status.signal().is_some() && stderr.contains("*** Process received signal ***");
    Some(Run { code: status.code(), stdout, stderr, took: t.elapsed(), launcher_crashed })
}

/// mpirun jobs of the tests, one at a time.
static MPIRUN: Mutex<()> = Mutex::new(());

/// The longest an mpirun of these tests may take (the slowest takes
/// seconds; the watchdog case about 2 s).
const MPIRUN_LIMIT: Duration = Duration::from_secs(90);

/// `mpirun -np P ocray render SCENE --threads 1 CLUSTER -o OUT` must
/// succeed (`what` names the case); returns the image's values.
fn cluster_image(np: usize, scene: &[&str], cluster: &[&str], out: &Path, what: &str) -> Vec<f32> {
    let o = out.display().to_string();
    let mut args = vec!["render"];
    args.extend(scene);
    args.extend(["--threads", "1"]);
    args.extend(cluster);
    args.extend(["-o", o.as_str()]);
    let r = mpirun(np, &args, &[]);
    assert_eq!(r.code, Some(0), "{what}: {}", r.stderr);
    ocray::image_io::read_npy(out).unwrap().1
}

/// The largest difference of two images' values.
fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max)
}

/// `--cluster slabs` (with `--broadcast-volume` where `sent(np)`) on each
/// of `ranks` stays within `tol` of the single-process image of `scene`;
/// files in `dir` named by `tag`.
fn assert_slabs_match(dir: &Path, tag: &str, scene: &[&str], ranks: &[usize], tol: f32, sent: impl Fn(usize) -> bool) {
    let want = dir.join(format!("{tag}_single.npy"));
    single(scene, &want);
    let (_, a) = ocray::image_io::read_npy(&want).unwrap();
    for &np in ranks {
        let out = dir.join(format!("{tag}_{np}.npy"));
        let cluster: &[&str] =
            if sent(np) { &["--cluster", "slabs", "--broadcast-volume"] } else { &["--cluster", "slabs"] };
        let what = format!("{tag} np {np}");
        let b = cluster_image(np, scene, cluster, &out, &what);
        let d = max_diff(&a, &b);
        assert!(d <= tol, "{what}: slabs differ by {d}");
    }
}

fn single(args: &[&str], out: &Path) {
    let o = out.display().to_string();
    let mut a = vec!["render"];
    a.extend(args);
    a.extend(["--threads", "1", "-o", o.as_str()]);
    let s = Command::new(BIN).args(&a).output().unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
}

/// Every mode and rank count gives the single-process image, bit for bit.
fn assert_all_modes(tag: &str, scene: &[&str]) {
    let dir = temp(tag);
    let want = dir.join("single.npy");
    single(scene, &want);
    let want = std::fs::read(&want).unwrap();
    let modes: [(&str, &str); 4] =
        [("static", "16"), ("static-interleaved", "16"), ("dynamic", "8"), ("dynamic", "16")];
    for np in 1..=4 {
        for (mode, tile) in modes {
            let out = dir.join(format!("{mode}_{tile}_{np}.npy")).display().to_string();
            let mut args = vec!["render"];
            args.extend(scene);
            args.extend(["--threads", "1", "--cluster", mode, "--tile", tile, "-o", out.as_str()]);
            let r = mpirun(np, &args, &[]);
            assert_eq!(r.code, Some(0), "{tag} {mode} tile {tile} np {np}: {}", r.stderr);
            assert!(
                std::fs::read(&out).unwrap() == want,
                "{tag} {mode} tile {tile} np {np}: not the single-process image"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_mode_gives_the_single_process_image_of_the_engine() {
    let e = shared("data/engine_256x256x128_uint8.raw");
    let tf = shared("peers/tfs/engine.json");
    assert_all_modes("engine_axis", &[&e, "--tf", &tf, "-N", "2", "--view=-x"]);
    assert_all_modes("engine_oblique", &[&e, "--tf", &tf, "-N", "2", "--view-dir", "1,0.6,2"]);
}

#[test]
fn every_mode_gives_the_single_process_image_of_the_phantom() {
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let tf = shared("conformance/tfs/phantom.json");
    assert_all_modes("phantom_axis", &[&p, "--tf", &tf, "-N", "5", "--correction", "classic"]);
    assert_all_modes("phantom_oblique", &[&p, "--tf", &tf, "-N", "3", "--view-dir", "-0.7,1.9,0.4"]);
}

/// A mirrored anatomical view (a left-handed NIfTI seen from the front):
/// the ranks render the unmirrored picture's parts, rank 0 flips the whole.
#[test]
fn every_mode_gives_the_single_process_image_of_a_mirrored_anatomical_view() {
    let v = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/anatomy/nifti_las_left_handed_qform.nii");
    assert_all_modes("anatomical", &[v, "--view", "anterior", "-N", "2", "--size", "13,9"]);
}

/// `slabs` on formats with a header (NIfTI gzip i16, whose ranks normalise
/// by the reduced range; a DICOM series): each rank reads only its planes
/// and the image is the single-process one within SPEC 9's tolerance (with
/// a preset; the default `auto` TF has a test of its own below); a
/// loader's warning is printed once, not by every rank.
#[test]
fn slabs_of_other_formats_give_the_single_process_image() {
    let dir = temp("slabs-formats");
    let t2 = shared("data/T2w.nii.gz");
    let dcm = shared("data/mr_t1_sag_dicom");
    let scenes: [(Vec<&str>, usize); 3] = [
        (vec![&t2, "--tf-preset", "mri-brain", "-N", "2", "--view=+x", "--ert", "off"], 2),
        (vec![&t2, "--tf-preset", "mri-brain", "-N", "2", "--view=-z", "--ert", "off"], 3),
        (vec![&dcm, "--tf-preset", "mri-brain", "-N", "2", "--view=+y", "--ert", "off"], 2),
    ];
    for (i, (scene, np)) in scenes.iter().enumerate() {
        let want = dir.join(format!("single{i}.npy"));
        single(scene, &want);
        let (_, a) = ocray::image_io::read_npy(&want).unwrap();
        let out = dir.join(format!("f{i}.npy"));
        let b = cluster_image(*np, scene, &["--cluster", "slabs"], &out, &format!("scene {i} np {np}"));
        let d = max_diff(&a, &b);
        assert!(d <= 1e-5, "scene {i} np {np}: slabs differ by {d}");
    }
    let uneven = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dicom/uneven").display().to_string();
    let out = dir.join("uneven.npy").display().to_string();
    let args = ["render", &uneven, "--tf-preset", "grey-ramp", "--allow-uneven", "--cluster", "slabs", "-o", &out];
    let r = mpirun(2, &args, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(r.stderr.matches("uneven slice spacing").count(), 1, "{}", r.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `slabs` without a TF: every rank uses the `auto` TF of the whole volume
/// (the histogram summed over the slabs, each plane counted once, and the
/// whole lattice's depth), so 1–4 ranks give the single-process image
/// within SPEC 9's tolerance, on a NIfTI gzip i16 volume (along z and y)
/// and a raw u8 one (along x, where a slab's planes are strided).
#[test]
fn slabs_without_a_tf_use_the_whole_volumes_automatic_tf() {
    let dir = temp("slabs-auto");
    let t2 = shared("data/T2w.nii.gz");
    let e = shared("data/engine_256x256x128_uint8.raw");
    let scenes: [Vec<&str>; 3] = [
        vec![&t2, "-N", "2", "--view=+z", "--ert", "off"],
        vec![&t2, "-N", "2", "--view=-y", "--ert", "off"],
        vec![&e, "-N", "2", "--view=+x", "--ert", "off"],
    ];
    for (i, scene) in scenes.iter().enumerate() {
        assert_slabs_match(&dir, &format!("scene{i}"), scene, &[1, 2, 3, 4], 1e-5, |_| false);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `slabs` (sort-last): 1–4 ranks, all six axis views' kinds (±z, ±x, -y),
/// give the single-process image within SPEC 9's tolerance: 1e-5 with
/// early termination off; with it on 1e-4·max|C| more (a back slab cannot
/// know that a front one ended the ray).
#[test]
fn slabs_give_the_single_process_image_within_tolerance() {
    let dir = temp("slabs");
    let e = shared("data/engine_256x256x128_uint8.raw");
    let tf = shared("peers/tfs/engine.json");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let ptf = shared("conformance/tfs/phantom.json");
    let scenes: [(Vec<&str>, f32); 5] = [
        (vec![&e, "--tf", &tf, "-N", "3", "--view=+z", "--ert", "off"], 1e-5),
        (vec![&e, "--tf", &tf, "-N", "2", "--view=-z", "--ert", "off", "--correction", "classic"], 1e-5),
        (vec![&e, "--tf", &tf, "-N", "2", "--view=+x", "--ert", "off"], 1e-5),
        (vec![&p, "--tf", &ptf, "-N", "5", "--view=-y", "--ert", "off"], 1e-5),
        (vec![&p, "--tf", &ptf, "-N", "5", "--view=+z"], 1e-5 + 1e-4),
    ];
    for (i, (scene, tol)) in scenes.iter().enumerate() {
        assert_slabs_match(&dir, &format!("scene{i}"), scene, &[1, 2, 3, 4], *tol, |_| false);
    }
    // A view of the patient is refused, with one line.
    let out = dir.join("o.npy").display().to_string();
    let r = mpirun(2, &["render", &p, "--view", "anterior", "--cluster", "slabs", "-o", &out], &[]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `slabs` of oblique views (SPEC 7): the set-up is the whole lattice's,
/// each rank marches its slab's cells. 1–4 ranks, principal axes z, y and
/// x, positive and negative directions, every correction, N up to 5,
/// shading on, files read in slabs and one sent by rank 0: within 1e-5
/// of the single-process image with early termination off (they differ
/// by at most 1.5e-6), 1e-4·max|C| more with it on. Vulkan ranks (both
/// pipelines, the validation layer on) give the single-process Vulkan
/// image within 1e-5, principal axes z and x.
#[test]
fn oblique_slabs_give_the_single_process_image_within_tolerance() {
    let dir = temp("oblique_slabs");
    let e = shared("data/engine_256x256x128_uint8.raw");
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let ptf = shared("conformance/tfs/phantom.json");
    let mni = shared("data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz");
    let off = ["--ert", "off"];
    let scenes: [(Vec<&str>, &[&str], f32); 6] = [
        // z, positive.
        (vec![&e, "--tf-preset", "engine", "-N", "2", "--view-dir", "1,0.6,2"], &off, 1e-5),
        // y, a negative x component.
        (vec![&p, "--tf", &ptf, "-N", "5", "--view-dir=-0.3,1,0.4"], &off, 1e-5),
        // x, negative; classic.
        (vec![&p, "--tf", &ptf, "-N", "3", "--view-dir=-2,0.5,0.3", "--correction", "classic"], &off, 1e-5),
        // y of a NIfTI read in slabs, no correction.
        (
            vec![&mni, "--tf-preset", "mri-brain", "-N", "2", "--view-dir=-0.3,1,0.4", "--correction", "none"],
            &off,
            1e-5,
        ),
        // z, negative; the auto TF of the whole volume; N = 1.
        (vec![&mni, "-N", "1", "--azimuth", "30", "--elevation=-70"], &off, 1e-5),
        // z, negative; quadratic CTF; early termination on.
        (
            vec![&p, "--tf", &ptf, "-N", "4", "--view-dir", "1,0.6,-2", "--correction", "ctf-quadratic"],
            &[],
            1e-5 + 1e-4,
        ),
    ];
    for (i, (scene, ert, tol)) in scenes.iter().enumerate() {
        let scene: Vec<&str> = scene.iter().chain(ert.iter()).copied().collect();
        // Scene 2 at 3 ranks with the volume sent by rank 0.
        assert_slabs_match(&dir, &format!("scene{i}"), &scene, &[1, 2, 3, 4], *tol, |np| i == 2 && np == 3);
    }
    // Vulkan ranks render oblique slabs on both pipelines.
    if !vulkan_usable() {
        eprintln!("no Vulkan device: the Vulkan ranks skipped");
        return;
    }
    for (i, view) in ["--view-dir=1,0.6,2", "--view-dir=-2,0.5,0.3"].into_iter().enumerate() {
        for mode in ["fused", "slices"] {
            let flags = "-N 3 --ert off --backend vulkan --validate --no-pipeline-cache --gpu-mode";
            let scene: Vec<&str> =
                [p.as_str(), "--tf", &ptf, view].into_iter().chain(flags.split(' ')).chain([mode]).collect();
            assert_slabs_match(&dir, &format!("vulkan{i}_{mode}"), &scene, &[2, 3], 1e-5, |_| false);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// True when a Vulkan device can render (else the Vulkan cases skip).
fn vulkan_usable() -> bool {
    ocray::gpu::describe_devices().map(|d| d.iter().any(|d| d.refusal.is_none())).unwrap_or(false)
}

/// Vulkan ranks (lavapipe here, validation on): static and dynamic give
/// the single-process Vulkan image (regions are crops of it, so bit for
/// bit), slabs within SPEC 9's tolerance of it on the fused path and of
/// the single-process slice-pipeline image on the slice pipeline (its
/// cell range streamed).
#[test]
fn vulkan_ranks_give_the_single_process_vulkan_image() {
    if !vulkan_usable() {
        eprintln!("no Vulkan device: skipped");
        return;
    }
    let dir = temp("vulkan");
    let e = shared("conformance/volumes/engine_48x40x32_u8.raw");
    let scene =
        [e.as_str(), "--tf-preset", "engine", "-N", "3", "--backend", "vulkan", "--validate", "--no-pipeline-cache"];
    let want = dir.join("single.npy");
    single(&scene, &want);
    for (mode, np) in [("static", 2), ("dynamic", 3), ("static-interleaved", 2)] {
        let out = dir.join(format!("{mode}.npy")).display().to_string();
        let mut args = vec!["render"];
        args.extend(scene);
        args.extend(["--cluster", mode, "--tile", "8", "-o", out.as_str()]);
        let r = mpirun(np, &args, &[]);
        assert_eq!(r.code, Some(0), "{mode}: {}", r.stderr);
        assert!(std::fs::read(&out).unwrap() == std::fs::read(&want).unwrap(), "{mode}: not the single-process image");
    }
    // Slabs on the fused path, and on the slice pipeline (each rank's cell
    // range streamed): within SPEC 9's tolerance (ERT on) of the
    // single-process image of the same pipeline.
    assert_slabs_match(&dir, "fused_slabs", &scene, &[2, 3], 1e-5 + 1e-4, |_| false);
    let slices: Vec<&str> = scene.iter().copied().chain(["--gpu-mode", "slices"]).collect();
    assert_slabs_match(&dir, "slices_slabs", &slices, &[2, 3], 1e-5 + 1e-4, |_| false);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--broadcast-volume`: rank 0 reads the volume, the others receive it
/// (16-bit with a spacing override, and a NIfTI with its scaling): the
/// same image; with slabs each rank receives only its slab.
#[test]
fn a_broadcast_volume_gives_the_same_image() {
    let dir = temp("broadcast");
    let head = shared("data/cthead_256x256x113_uint16.raw");
    let mni = shared("data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz");
    let scenes: [Vec<&str>; 2] = [
        vec![&head, "--spacing", "1", "1", "2", "--tf-preset", "ct-bone", "--view-dir", "0,1,0", "--up", "0,0,-1"],
        vec![&mni, "--tf-preset", "mri-brain", "-N", "2"],
    ];
    for (i, scene) in scenes.iter().enumerate() {
        let want = dir.join(format!("single{i}.npy"));
        single(scene, &want);
        let out = dir.join(format!("b{i}.npy")).display().to_string();
        let mut args = vec!["render"];
        args.extend(scene.iter().copied());
        args.extend(["--threads", "1", "--cluster", "static", "--broadcast-volume", "-o", out.as_str()]);
        let r = mpirun(3, &args, &[]);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&want).unwrap(),
            "scene {i}: not the single-process image"
        );
    }
    // Slabs sent by rank 0: each rank receives only its slab.
    let e = shared("data/engine_256x256x128_uint8.raw");
    let scene = [e.as_str(), "--tf-preset", "engine", "-N", "2", "--view=-z", "--ert", "off"];
    assert_slabs_match(&dir, "sent_slabs", &scene, &[2, 4], 1e-5, |_| true);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--repeat K` renders K warm frames on the same ranks: the image is the
/// single-process one, `--json` lists every frame's time and reports
/// their median.
#[test]
fn repeated_frames_report_each_time_and_their_median() {
    let dir = temp("repeat");
    let e = shared("data/engine_256x256x128_uint8.raw");
    // ERT off: a back slab cannot know that a front one ended the ray.
    let scene = [e.as_str(), "--tf-preset", "engine", "-N", "2", "--ert", "off"];
    let want = dir.join("single.npy");
    single(&scene, &want);
    for (mode, np) in [("static", 2), ("dynamic", 3), ("slabs", 2)] {
        let out = dir.join(format!("{mode}.npy")).display().to_string();
        let mut args = vec!["render"];
        args.extend(scene);
        args.extend(["--threads", "1", "--cluster", mode, "--repeat", "3", "--json", "-o", out.as_str()]);
        let r = mpirun(np, &args, &[]);
        assert_eq!(r.code, Some(0), "{mode}: {}", r.stderr);
        let j: serde_json::Value = serde_json::from_str(r.stdout.trim()).expect("one JSON line");
        let t: Vec<f64> =
            j["repeat_seconds"].as_array().expect("repeat_seconds").iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(t.len(), 3, "{mode}: {t:?}");
        let mut sorted = t.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(j["seconds"].as_f64(), Some(sorted[1]), "{mode}: the median of {t:?}");
        let (_, a) = ocray::image_io::read_npy(&want).unwrap();
        let (_, b) = ocray::image_io::read_npy(Path::new(&out)).unwrap();
        let d = max_diff(&a, &b);
        // Static and dynamic are bit-identical; slabs within SPEC 9.
        assert!(if mode == "slabs" { d <= 1e-5 } else { d == 0.0 }, "{mode}: {d}");
    }
    let bad = Command::new(BIN).args(["render", "--repeat", "2", "-o"]).arg(dir.join("x.png")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&bad.stderr).trim(), "ocray: error: --repeat needs --cluster");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A failing rank, a stuck rank and bad input end the job: one line on
/// stderr naming the rank, a non-zero exit, within the watchdog's time, and
/// no image.
#[test]
fn faults_end_the_job_with_one_line() {
    let dir = temp("faults");
    let out = dir.join("f.npy").display().to_string();
    let e = shared("conformance/volumes/engine_48x40x32_u8.raw");
    // (mode, environment, what the line says, exit code)
    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], &'a str, Option<i32>);
    let cases: [Case; 3] = [
        ("dynamic", &[("OCRAY_FAULT_RANK", "2")], "rank 2: cluster: fault injected", Some(1)),
        ("static", &[("OCRAY_FAULT_HANG_RANK", "1"), ("OCRAY_CLUSTER_TIMEOUT", "2")], "no progress for 2 s", Some(1)),
        ("static-interleaved", &[], "rank 0: ", Some(2)),
    ];
    for (i, (mode, env, needle, code)) in cases.iter().enumerate() {
        let vol = if i == 2 { dir.join("missing.raw").display().to_string() } else { e.clone() };
        let r = mpirun(3, &["render", &vol, "--cluster", mode, "-o", &out], env);
        assert_eq!(r.code, *code, "{mode} {env:?}: {}", r.stderr);
        assert_eq!(r.stderr.lines().count(), 1, "{mode} {env:?}: {}", r.stderr);
        assert!(r.stderr.starts_with("ocray: error: rank ") && r.stderr.contains(needle), "{}", r.stderr);
        assert!(r.took < Duration::from_secs(30), "{mode}: took {:?}", r.took);
        assert!(!Path::new(&out).exists(), "{mode}: an image was written");
    }
    let r = mpirun(2, &["render", &e, "--cluster", "sideways", "-o", &out], &[]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The random scenes of tests/random.rs (tiny volumes of every stored type,
/// any TF, window, camera and setting) as files, through `mpirun` in every
/// mode and 1 to 4 ranks (more ranks than image rows or cells included):
/// the single-process image, bit for bit, and within SPEC 9 for slabs.
#[test]
fn random_small_scenes_give_the_single_process_image() {
    let (seed, cases) = common::random::schedule(8);
    let dir = temp("random");
    let modes = ["static", "static-interleaved", "dynamic", "slabs"];
    for &i in &cases {
        let mut c = common::random::case(seed, i);
        if c.vol.scaling().is_some() {
            // A raw file holds no slope and intercept.
            continue;
        }
        (c.params.region, c.params.cells) = (None, None);
        let d = c.vol.dims();
        let raw = dir.join(format!("v{i}.raw"));
        std::fs::write(&raw, c.vol.voxels().to_le_bytes()).unwrap();
        let tf = dir.join(format!("tf{i}.json"));
        let points: Vec<String> =
            c.tf.points()
                .iter()
                .map(|p| format!("[{}, {}, {}, {}, {}]", p.s, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]))
                .collect();
        std::fs::write(&tf, format!("{{\"points\": [{}]}}", points.join(", "))).unwrap();
        let p = &c.params;
        let sp = c.vol.spacing();
        let mut scene: Vec<String> = vec![raw.display().to_string(), "--dims".into()];
        scene.extend(d.iter().map(|x| x.to_string()));
        scene.extend(["--dtype".into(), c.vol.dtype().name().into(), "--spacing".into()]);
        scene.extend(sp.iter().map(|x| x.to_string()));
        scene.extend(["--tf".into(), tf.display().to_string(), "-N".into(), p.oversample.to_string()]);
        scene.extend(["--correction".into(), p.correction.name().into()]);
        let on = |b: bool| if b { "on" } else { "off" }.to_string();
        scene.extend([
            "--shading".into(),
            on(p.shading),
            "--ert".into(),
            on(p.ert),
            "--skipping".into(),
            on(p.skipping),
        ]);
        if let (Some(lo), Some(hi)) = (p.lo, p.hi) {
            scene.extend([format!("--lo={lo}"), format!("--hi={hi}")]);
        }
        let list = |v: [f64; 3]| format!("{},{},{}", v[0], v[1], v[2]);
        match &p.view {
            ocray::render::ViewSpec::Axis(v) => scene.extend(["--view".into(), v.name().into()]),
            ocray::render::ViewSpec::Oblique(cam) => {
                scene.push(format!("--view-dir={}", list(cam.dir)));
                scene.extend(cam.up.map(|u| format!("--up={}", list(u))));
                scene.extend(cam.size.map(|(w, h)| format!("--size={w},{h}")));
                scene.extend(cam.pixel_spacing.map(|s| format!("--pixel-spacing={s}")));
                scene.extend(cam.unit_distance.map(|u| format!("--opacity-unit-distance={u}")));
            }
            other => panic!("case {i}: a random scene has no {other:?}"),
        }
        let scene: Vec<&str> = scene.iter().map(|s| s.as_str()).collect();
        let want = dir.join(format!("single{i}.npy"));
        single(&scene, &want);
        let (_, a) = ocray::image_io::read_npy(&want).unwrap();
        let mut r = common::random::Rng::new(seed ^ 0xC1, i);
        for mode in modes {
            let np = r.int(1, 4);
            let tile = r.pick(&["8", "16"]);
            let out = dir.join(format!("c{i}_{mode}.npy"));
            let what = format!("case {i} (seed {seed}) {mode} np {np} tile {tile}: {}", c.describe());
            let b = cluster_image(np, &scene, &["--cluster", mode, "--tile", tile], &out, &what);
            let tol = if mode == "slabs" { c.tolerance() } else { 0.0 };
            let d = max_diff(&a, &b);
            assert!(d <= tol, "{what}: differs from the single-process image by {d}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// SPEC 10–12 views on the ranks: a perspective view, a cut view (crop
/// box and an oblique clip plane), a perspective MIP from an eye inside
/// the volume whose rays cross the planes both ways (a wide field along a
/// diagonal), and a thin-slab average. The image-splitting modes give the
/// single-process image bit for bit; slabs (each pixel's partials in its
/// own ray's order, the projection modes by their raw reductions) within
/// SPEC 9's 1e-5.
#[test]
fn per_ray_views_in_every_mode() {
    let p = shared("conformance/volumes/phantom_40x36x32_u8.raw");
    let tf = shared("conformance/tfs/phantom.json");
    let common = [p.as_str(), "--tf", tf.as_str(), "--ert", "off"];
    let scenes: [(&str, &[&str]); 4] = [
        ("persp", &["-N", "3", "--projection", "perspective", "--view-dir", "1,0.6,2"]),
        (
            "cut",
            &[
                "-N",
                "2",
                "--view-dir=-0.3,1,0.4",
                "--crop",
                "3.5,35.2,2.5,30.5,1.5,28.5",
                "--clip",
                "20,18,16,1,0.3,-0.5",
            ],
        ),
        (
            "mip_inside",
            &[
                "-N",
                "2",
                "--blend",
                "mip",
                "--projection",
                "perspective",
                "--eye",
                "5,5,16",
                "--look-at",
                "30,31,17",
                "--fov",
                "120",
            ],
        ),
        ("slab_average", &["-N", "3", "--blend", "average", "--slab", "9.5", "--view", "+x"]),
    ];
    let dir = temp("per_ray_slabs");
    for (tag, extra) in scenes {
        let scene: Vec<&str> = common.iter().chain(extra.iter()).copied().collect();
        assert_all_modes(&format!("per_ray_{tag}"), &scene);
        assert_slabs_match(&dir, tag, &scene, &[1, 2, 3, 4], 1e-5, |np| np == 3);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
