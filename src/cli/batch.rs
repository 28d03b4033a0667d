//! `ocray batch MANIFEST.json`: many renders (and comparison panels) in one
//! process. The manifest is checked whole before anything renders (exit 2
//! on any problem); then jobs run grouped by volume, so that each volume is
//! loaded once and one is resident at a time, on backends that live for
//! the whole batch (a Vulkan device uploads a volume once for all its
//! jobs). A job that fails is reported and the rest go on (exit 1).

use super::compare::{stage_panel, CompareArgs};
use super::inputs::Inputs;
use super::outputs::{Kind, Outputs};
use super::progress::Progress;
use super::render_args::{Plan, RenderArgs};
use super::{clap_line, CliError, CliResult};
use clap::{Args, CommandFactory, FromArgMatches, Parser};
use ocray::manifest::{self, Job, JobCommand, Options, Takes};
use ocray::profile::Profile;
use ocray::render::{Backend, RenderParams};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

const ABOUT: &str = "\
MANIFEST is JSON: {\"defaults\": {...}, \"jobs\": [{...}, ...]}. A job's keys are `volume`,
`output` (a name or a list of names), `command` (\"render\", the default, or \"compare\")
and the long options of that command without the dashes (tf, tf-preset, N or oversample,
correction, shading, view, view-dir, size, backend, gpu-mode, dims, dtype, ...). A list
value expands the job over every choice (for output, dims, spacing, background, view-dir,
up and size: a list of lists). Output names are templates over the job's keys, {volume}
(the file's stem), {tf} and {index}, e.g. out/{volume}_{correction}_N{N}.png. Relative
paths are relative to the manifest's folder; missing output folders are made.
Exit 0: all jobs done; 1: some job failed (the rest were rendered); 2: invalid manifest.";

/// Arguments of `ocray batch`.
#[derive(Args, Debug)]
#[command(after_help = ABOUT)]
pub struct BatchArgs {
    /// The manifest (JSON).
    pub manifest: PathBuf,
    /// Write the per-job summary as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub summary: Option<PathBuf>,
    /// No progress bar (it is hidden anyway when stderr is not a terminal).
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Per-stage GPU timings of every frame, as JSON (Vulkan jobs).
    #[arg(long, value_name = "FILE.json")]
    pub profile: Option<PathBuf>,
    /// A Chrome trace of every frame, one track per job (Vulkan jobs).
    #[arg(long, value_name = "FILE.json")]
    pub trace: Option<PathBuf>,
}

/// `render`'s options, parsed from a job's command line.
#[derive(Parser)]
#[command(name = "ocray batch job", no_binary_name = false)]
struct RenderJob {
    #[command(flatten)]
    args: RenderArgs,
}

/// `compare`'s options, parsed from a job's command line.
#[derive(Parser)]
#[command(name = "ocray batch job")]
struct CompareJob {
    #[command(flatten)]
    args: CompareArgs,
}

/// The options of `render` and `compare`, as clap declares them.
struct ClapOptions {
    render: clap::Command,
    compare: clap::Command,
}

impl Options for ClapOptions {
    fn lookup(&self, command: JobCommand, key: &str) -> Option<(String, Takes)> {
        let cmd = if command == JobCommand::Compare { &self.compare } else { &self.render };
        let mut chars = key.chars();
        let short = match (chars.next(), chars.next()) {
            (Some(c), None) => Some(c),
            _ => None,
        };
        let arg =
            cmd.get_arguments().find(|a| a.get_long() == Some(key) || (short.is_some() && a.get_short() == short))?;
        let long = arg.get_long()?.to_string();
        let takes = if !arg.get_action().takes_values() {
            Takes::Flag
        } else if arg.get_num_args().is_some_and(|r| r.max_values() > 1) {
            Takes::Many
        } else if matches!(arg.get_action(), clap::ArgAction::Append) {
            Takes::Repeated
        } else {
            Takes::One
        };
        Some((long, takes))
    }
}

/// A job's parsed command.
enum Parsed {
    Render(Box<RenderArgs>, Plan),
    Compare(Box<CompareArgs>, RenderParams),
}

impl Parsed {
    fn volume_args(&self) -> String {
        match self {
            Parsed::Render(a, _) => format!("{:?}", a.vol),
            Parsed::Compare(a, _) => format!("{:?}", a.vol),
        }
    }

    fn opts(&self) -> &super::args::RenderOpts {
        match self {
            Parsed::Render(a, _) => &a.opts,
            Parsed::Compare(a, _) => &a.opts,
        }
    }
}

/// A job ready to run: its command, its checked outputs.
struct Ready {
    job: Job,
    parsed: Parsed,
    files: Outputs,
}

/// What a job gave.
struct Outcome {
    index: usize,
    ok: bool,
    error: Option<String>,
    seconds: Option<f64>,
    summary: Value,
    profile: Option<(f64, Profile)>,
}

/// Parses one job's command line with the command's own parser, so a
/// value means what it means on the command line.
fn parse_job(job: &Job) -> CliResult<Parsed> {
    let fail = |e: clap::Error| CliError::input(format!("job {}: {}", job.index, clap_line(&e)));
    Ok(match job.command {
        JobCommand::Render => {
            let m = RenderJob::command().try_get_matches_from(&job.args).map_err(fail)?;
            let a = RenderJob::from_arg_matches(&m).map_err(fail)?.args;
            let plan = a.plan().map_err(|e| prefixed(job.index, e))?;
            Parsed::Render(Box::new(a), plan)
        }
        JobCommand::Compare => {
            let m = CompareJob::command().try_get_matches_from(&job.args).map_err(fail)?;
            let a = CompareJob::from_arg_matches(&m).map_err(fail)?.args;
            let params = a.plan().map_err(|e| prefixed(job.index, e))?;
            Parsed::Compare(Box::new(a), params)
        }
    })
}

/// `e` with "job N: " in front.
fn prefixed(index: usize, e: CliError) -> CliError {
    match e {
        CliError::Input(m) => CliError::Input(format!("job {index}: {m}")),
        CliError::Internal(m) => CliError::Internal(format!("job {index}: {m}")),
    }
}

/// The message of an error.
fn message(e: &CliError) -> String {
    match e {
        CliError::Input(m) | CliError::Internal(m) => m.clone(),
    }
}

/// Checks the whole manifest: every job's options and outputs, that no
/// two jobs (nor the batch's own files) write one file and that none
/// writes a file any job reads; returns the jobs and those inputs.
fn prepare(a: &BatchArgs) -> CliResult<(Vec<Ready>, Inputs)> {
    let text = ocray::input::read_text(&a.manifest, 16 << 20)
        .map_err(|e| CliError::input(format!("{}: {e}", a.manifest.display())))?;
    let base = match a.manifest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let options = ClapOptions { render: RenderJob::command(), compare: CompareJob::command() };
    let jobs = manifest::parse(&text, &base, &options)
        .map_err(|e| CliError::input(format!("{}: {e}", a.manifest.display())))?;
    let parsed: Vec<Parsed> = jobs.iter().map(parse_job).collect::<CliResult<_>>()?;
    for (job, p) in jobs.iter().zip(&parsed) {
        let o = p.opts();
        ocray::backends::check_backend(&o.backend, &o.gpu.options())
            .map_err(|e| CliError::input(format!("job {}: {e}", job.index)))?;
    }
    // Every file any job reads (its volume's data files too): no job may
    // write one, whichever runs first, so the whole manifest is refused
    // before any job renders.
    let mut inputs = Inputs::default();
    inputs.file(&a.manifest);
    for p in &parsed {
        match p {
            Parsed::Render(r, _) => r.read_into(&mut inputs),
            Parsed::Compare(c, _) => c.read_into(&mut inputs),
        }
    }
    // The batch's own outputs, then each job's: one name, one writer.
    let own = own_outputs(a);
    Outputs::check(&own, &inputs)?;
    let mut writers: HashMap<PathBuf, String> = HashMap::new();
    for (p, _) in &own {
        writers.insert(canonical(p), "the batch".into());
    }
    let mut ready = vec![];
    for (job, parsed) in jobs.into_iter().zip(parsed) {
        let planned: Vec<(PathBuf, Kind)> = match &parsed {
            Parsed::Render(_, plan) => plan.planned.clone(),
            Parsed::Compare(c, _) => vec![(c.output.clone(), Kind::Image)],
        };
        for (o, _) in &planned {
            if let Some(dir) = o.parent().filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
                std::fs::create_dir_all(dir).map_err(|e| {
                    CliError::input(format!("job {}: {}: cannot make the folder: {e}", job.index, dir.display()))
                })?;
            }
            let who = format!("job {}", job.index);
            if let Some(first) = writers.insert(canonical(o), who.clone()) {
                return Err(CliError::input(format!("{first} and {who} both write {}", o.display())));
            }
        }
        let files = Outputs::check(&planned, &inputs).map_err(|e| prefixed(job.index, e))?;
        ready.push(Ready { job, parsed, files });
    }
    Ok((ready, inputs))
}

/// The batch's own files: `--summary`, `--profile`, `--trace`.
fn own_outputs(a: &BatchArgs) -> Vec<(PathBuf, Kind)> {
    [&a.summary, &a.profile, &a.trace].into_iter().flatten().map(|p| (p.clone(), Kind::Json)).collect()
}

/// A path with its folder made canonical (the file itself may not exist).
fn canonical(p: &Path) -> PathBuf {
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let dir = dir.canonicalize().unwrap_or(dir);
    match p.file_name() {
        Some(n) => dir.join(n),
        None => dir,
    }
}

/// What makes two jobs share a loaded volume: the file and how it is read.
type VolumeKey = (Option<PathBuf>, String);

/// Runs `ocray batch`.
pub fn run(a: BatchArgs) -> CliResult<ExitCode> {
    let start = Instant::now();
    let (mut ready, inputs) = prepare(&a)?;
    let total = ready.len();
    // One volume resident at a time: jobs grouped by volume (and how it
    // is read), groups in the order they first appear.
    let key = |r: &Ready| (r.job.volume.clone(), r.parsed.volume_args());
    let mut order: Vec<VolumeKey> = vec![];
    for r in &ready {
        if !order.contains(&key(r)) {
            order.push(key(r));
        }
    }
    ready.sort_by_key(|r| order.iter().position(|k| *k == key(r)));

    let progress = Progress::new(total as u64, a.quiet);
    let mut backends: HashMap<String, Box<dyn Backend>> = HashMap::new();
    let mut outcomes: Vec<Outcome> = vec![];
    let mut warnings: Vec<String> = vec![];
    let mut loaded = 0usize;
    let mut current: Option<(VolumeKey, CliResult<ocray::volume::Volume>)> = None;
    for r in ready {
        let k = key(&r);
        if current.as_ref().map(|c| &c.0) != Some(&k) {
            // The previous volume goes before the next one is read.
            drop(current.take());
            let vol = match &r.parsed {
                Parsed::Render(a, _) => a.load().map(|(v, _)| v),
                Parsed::Compare(c, _) => c.vol.load(&c.volume),
            };
            loaded += usize::from(vol.is_ok());
            current = Some((k, vol));
        }
        let Some((_, vol)) = &current else { continue };
        progress.start(&r.job.outputs.first().map(|o| o.display().to_string()).unwrap_or_default());
        let job_start = start.elapsed().as_secs_f64();
        let outcome = match vol {
            Ok(v) => run_job(r, v, &mut backends, &mut warnings, job_start),
            Err(e) => failed(r.job.index, &r.job, message(e)),
        };
        progress.finish_one();
        outcomes.push(outcome);
    }
    progress.done();
    for w in &warnings {
        complain!("warning", "{w}");
    }
    outcomes.sort_by_key(|o| o.index);
    let failed_count = outcomes.iter().filter(|o| !o.ok).count();
    print_table(&outcomes);
    say!(
        "{} jobs, {} failed, {} volume(s) loaded, {:.2} s",
        outcomes.len(),
        failed_count,
        loaded,
        start.elapsed().as_secs_f64()
    );
    write_batch_files(&a, &inputs, &outcomes, loaded, start.elapsed().as_secs_f64())?;
    Ok(if failed_count == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// A job that failed before rendering.
fn failed(index: usize, job: &Job, error: String) -> Outcome {
    let mut summary = Value::Object(job.fields.clone());
    summary["outputs"] = json!(job.outputs.iter().map(|o| o.display().to_string()).collect::<Vec<_>>());
    Outcome { index, ok: false, error: Some(error), seconds: None, summary, profile: None }
}

/// Renders one job on `vol` with the batch's backend of its kind.
fn run_job(
    r: Ready,
    vol: &ocray::volume::Volume,
    backends: &mut HashMap<String, Box<dyn Backend>>,
    warnings: &mut Vec<String>,
    job_start: f64,
) -> Outcome {
    let Ready { job, parsed, mut files } = r;
    let opts = parsed.opts();
    let backend_key = format!("{} {:?}", opts.backend, opts.gpu);
    if !backends.contains_key(&backend_key) {
        match opts.backend() {
            Ok(b) => {
                backends.insert(backend_key.clone(), b);
            }
            Err(e) => return failed(job.index, &job, message(&e)),
        }
    }
    let Some(backend) = backends.get_mut(&backend_key) else {
        return failed(job.index, &job, "the backend was not made".into());
    };
    let result = match &parsed {
        Parsed::Render(a, plan) => a.render_into(plan, vol, backend.as_mut(), &mut files, None).map(|(frame, w)| {
            let name = job.volume.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "phantom".into());
            let summary = a.summary(plan, vol, &name, &frame, backend.name(), None);
            (summary, frame.stats.seconds, frame.profile, w)
        }),
        Parsed::Compare(c, params) => c.panel(params, vol, backend.as_mut()).and_then(|(panel, w)| {
            stage_panel(&mut files, 0, &panel)?;
            let seconds: f64 = panel.renders.iter().map(|r| r.1).sum();
            let summary = json!({
                "command": "compare",
                "volume": c.volume.display().to_string(),
                "N": params.oversample,
                "view": params.view.to_string(),
                "backend": backend.name(),
                "seconds": seconds,
                "samples": panel.samples,
                "samples_per_s": if seconds > 0.0 { panel.samples as f64 / seconds } else { 0.0 },
                "max_difference": panel.max_diff,
                "outputs": [c.output.display().to_string()],
                "width": panel.width,
                "height": panel.height,
            });
            Ok((summary, seconds, None, w))
        }),
    };
    match result.and_then(|r| files.commit().map(|_| r)) {
        Ok((mut summary, seconds, profile, w)) => {
            warnings.extend(w.into_iter().map(|w| format!("job {}: {w}", job.index)));
            summary["index"] = json!(job.index);
            summary["ok"] = json!(true);
            summary["error"] = Value::Null;
            Outcome {
                index: job.index,
                ok: true,
                error: None,
                seconds: Some(seconds),
                summary,
                profile: profile.map(|p| (job_start, p)),
            }
        }
        Err(e) => failed(job.index, &job, message(&e)),
    }
}

/// The table on stdout: one row per job.
fn print_table(outcomes: &[Outcome]) {
    say!("{:>5}  {:<6}  {:>9}  output / error", "job", "status", "seconds");
    for o in outcomes {
        let secs = o.seconds.map(|s| format!("{s:.4}")).unwrap_or_else(|| "-".into());
        let what = match &o.error {
            Some(e) => super::one_line(e),
            None => o.summary["outputs"]
                .as_array()
                .map(|v| v.iter().filter_map(|s| s.as_str()).collect::<Vec<_>>().join(", "))
                .unwrap_or_default(),
        };
        say!("{:>5}  {:<6}  {:>9}  {}", o.index, if o.ok { "ok" } else { "FAILED" }, secs, what);
    }
}

/// `--summary`, `--profile`, `--trace`: written all or none.
fn write_batch_files(
    a: &BatchArgs,
    inputs: &Inputs,
    outcomes: &[Outcome],
    loaded: usize,
    seconds: f64,
) -> CliResult<()> {
    let own = own_outputs(a);
    if own.is_empty() {
        return Ok(());
    }
    let mut files = Outputs::check(&own, inputs)?;
    let mut i = 0;
    if a.summary.is_some() {
        let jobs: Vec<Value> = outcomes
            .iter()
            .map(|o| {
                let mut s = o.summary.clone();
                s["index"] = json!(o.index);
                s["ok"] = json!(o.ok);
                s["error"] = json!(o.error);
                s["seconds"] = json!(o.seconds);
                s
            })
            .collect();
        let doc = json!({
            "command": "batch",
            "manifest": a.manifest.display().to_string(),
            "jobs": jobs,
            "failed": outcomes.iter().filter(|o| !o.ok).count(),
            "volumes_loaded": loaded,
            "seconds": seconds,
        });
        files.stage(i, |t| std::fs::write(t, doc.to_string()))?;
        i += 1;
    }
    let frames: Vec<(usize, f64, &Profile)> =
        outcomes.iter().filter_map(|o| o.profile.as_ref().map(|(t, p)| (o.index, *t, p))).collect();
    if a.profile.is_some() {
        let doc = ocray::profile::jobs_json(&frames);
        files.stage(i, |t| std::fs::write(t, doc.to_string()))?;
        i += 1;
    }
    if a.trace.is_some() {
        let doc = ocray::profile::jobs_trace(&frames);
        files.stage(i, |t| std::fs::write(t, doc.to_string()))?;
    }
    files.commit()
}
