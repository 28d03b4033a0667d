//! Commands, argument parsing and exit codes: 2 for bad input (one line on
//! stderr), 1 for an internal failure, 0 otherwise.

/// `println!` that ends the process quietly when stdout has been closed
/// (`ocray info vol | head`) instead of panicking on the broken pipe.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

/// One line on stderr (`ocray: <kind>: <message>`), control characters
/// escaped and the length capped; a stderr that cannot be written (`2>
/// /dev/full`) is ignored rather than panicking.
macro_rules! complain {
    ($kind:expr, $($arg:tt)*) => {{
        use std::io::Write as _;
        let line = $crate::cli::one_line(&format!($($arg)*));
        let _ = writeln!(std::io::stderr(), "ocray: {}: {}", $kind, line);
    }};
}

mod args;
mod batch;
mod cluster;
mod compare;
mod conformance;
mod font;
mod info;
mod inputs;
mod outputs;
mod progress;
mod render;
mod render_args;
mod turntable;
mod view;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// A failed command: bad input (exit 2) or an internal failure (exit 1).
#[derive(Debug)]
pub enum CliError {
    /// The user's input is wrong.
    Input(String),
    /// Something failed that the user did not cause.
    Internal(String),
}

impl CliError {
    /// A bad-input error.
    pub fn input(msg: impl std::fmt::Display) -> CliError {
        CliError::Input(msg.to_string())
    }
}

// The exit code of every library error is decided here, by its kind:
// what the user or the machine's set-up can fix is `Input` (exit 2), a
// fault is `Internal` (exit 1).

impl From<ocray::render::RenderError> for CliError {
    fn from(e: ocray::render::RenderError) -> CliError {
        if e.is_user_fixable() {
            CliError::Input(e.to_string())
        } else {
            CliError::Internal(e.to_string())
        }
    }
}

impl From<ocray::volume::LoadError> for CliError {
    /// Every load error is a bad file, a bad option or too little memory.
    fn from(e: ocray::volume::LoadError) -> CliError {
        CliError::Input(e.to_string())
    }
}

impl From<ocray::backends::BackendError> for CliError {
    fn from(e: ocray::backends::BackendError) -> CliError {
        match e {
            ocray::backends::BackendError::Gpu(g) if !g.is_user_fixable() => CliError::Internal(g.to_string()),
            other => CliError::Input(other.to_string()),
        }
    }
}

/// Result of a command.
pub type CliResult<T> = Result<T, CliError>;

pub use ocray::one_line;

/// A clap error as one line: its first line, without clap's own "error: "
/// prefix and the usage block.
pub fn clap_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("invalid arguments").trim_start_matches("error: ");
    // "the following required arguments were not provided:" names them on
    // the lines after it.
    match first.strip_suffix(':') {
        Some(head) => {
            let named: Vec<&str> = lines.take_while(|l| l.starts_with('-') || l.starts_with('<')).collect();
            if named.is_empty() {
                head.to_string()
            } else {
                format!("{head}: {}", named.join(", "))
            }
        }
        None => first.to_string(),
    }
}

const EXAMPLES: &str = "\
Examples:
  ocray render                                   # the paper's Figure 1 phantom -> ocray.png
  ocray render ../shared/data/engine_256x256x128_uint8.raw --tf-preset engine -N 5 -o engine.png
  ocray render head.nii.gz --tf-preset ct-bone --view=-y --correction classic -o a.png -o a.npy
  ocray render vol.bin --dims 256 256 128 --dtype u16 --endian big --lo=-1000 --hi 3000 -o v.png
  ocray info ../shared/data/tooth.nrrd
  ocray compare ../shared/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz --tf-preset mri-brain -N 5 -o panel.png
  ocray conformance ../shared/conformance/cases.json --backend cpu
  ocray view ../shared/data/engine_256x256x128_uint8.raw --tf-preset engine --view-dir=1,0.6,2
  ocray presets";

/// ocray: a headless volume ray caster with exact opacity correction.
#[derive(Parser)]
#[command(name = "ocray", version, about, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a volume (or, with none, the built-in Figure 1 phantom) to PNG / .npy.
    #[command(after_help = EXAMPLES)]
    Render(Box<render_args::RenderArgs>),
    /// Print a volume's dims, type, spacing, value range and histogram.
    Info(info::InfoArgs),
    /// The paper's Figures 5 and 7 in one picture: none, classic, CTF and |classic - CTF|.
    Compare(Box<compare::CompareArgs>),
    /// Render many images in one process from a JSON manifest (see `batch --help`).
    Batch(batch::BatchArgs),
    /// Render K views around an axis: frame_0000.png ... and an animated PNG.
    Turntable(Box<turntable::TurntableArgs>),
    /// Run the conformance suite and print PASS/FAIL per case.
    Conformance(conformance::ConformanceArgs),
    /// List the built-in transfer-function presets, or the presets of a file (ParaView's ColorMaps.json).
    Presets(PresetsArgs),
    /// List the Vulkan devices with their limits and timestamp support.
    Devices(ListArgs),
    /// Serve interactive views of volumes to a web browser (prints the URL; see docs/viewer.md).
    View(Box<view::ViewArgs>),
}

/// Options of the listing commands.
#[derive(clap::Args, Debug)]
struct ListArgs {
    /// One line of JSON instead of the text.
    #[arg(long)]
    json: bool,
}

/// Options of `presets`.
#[derive(clap::Args, Debug)]
struct PresetsArgs {
    /// A TF file of many presets: list the names `--tf FILE --tf-name NAME` takes.
    file: Option<std::path::PathBuf>,
    /// One line of JSON instead of the text.
    #[arg(long)]
    json: bool,
}

/// `ocray presets [FILE]`.
fn list_presets(a: PresetsArgs) -> CliResult<ExitCode> {
    if let Some(path) = &a.file {
        let names = ocray::tf::load_preset_names(path).map_err(CliError::input)?;
        if a.json {
            say!("{}", serde_json::json!({ "file": path.display().to_string(), "presets": names }));
        } else {
            for (i, n) in names.iter().enumerate() {
                match n {
                    Some(n) => say!("{n}"),
                    None => say!("(preset {} has no Name)", i + 1),
                }
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    let all = ocray::tf::catalogue();
    if a.json {
        let list: Vec<_> = all
            .iter()
            .map(|(name, description, units)| {
                serde_json::json!({"name": name, "description": description, "units": units.name()})
            })
            .collect();
        say!("{}", serde_json::json!({ "presets": list }));
    } else {
        for (name, description, _) in &all {
            say!("{name:<28} {description}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs the command line.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) || e.exit_code() == 0 {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            if matches!(e.kind(), ErrorKind::MissingSubcommand | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand) {
                complain!(
                    "error",
                    "a command is needed: render, batch, turntable, view, info, compare, conformance, presets or devices (see --help)"
                );
                return ExitCode::from(2);
            }
            complain!("error", "{} (see --help)", clap_line(&e));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        // `--cluster` (every rank of an mpirun) and one process are two
        // commands that share only the arguments.
        Command::Render(a) => match a.cluster.clone() {
            Some(mode) => cluster::run(*a, &mode),
            None => render::run(*a),
        },
        Command::Info(a) => info::run(a),
        Command::Compare(a) => compare::run(*a),
        Command::Batch(a) => batch::run(a),
        Command::Turntable(a) => turntable::run(*a),
        Command::Conformance(a) => conformance::run(a),
        Command::Devices(l) => list_devices(l.json),
        Command::Presets(a) => list_presets(a),
        Command::View(a) => view::run(*a),
    };
    match result {
        Ok(code) => {
            args::print_warnings(&args::take_deferred_warnings());
            code
        }
        Err(CliError::Input(m)) => {
            complain!("error", "{m}");
            ExitCode::from(2)
        }
        Err(CliError::Internal(m)) => {
            complain!("internal error", "{m}");
            ExitCode::from(1)
        }
    }
}

/// `ocray devices`.
fn list_devices(json: bool) -> CliResult<ExitCode> {
    let devices = ocray::gpu::describe_devices().map_err(CliError::input)?;
    if json {
        let list: Vec<_> = devices
            .iter()
            .map(|d| {
                serde_json::json!({
                    "index": d.index, "name": d.name, "kind": d.kind, "api": d.api,
                    "max_storage_buffer_range": d.max_storage_buffer_range,
                    "device_local_bytes": d.device_local_bytes,
                    "max_workgroup_invocations": d.max_workgroup_invocations,
                    "timestamp_bits": d.timestamp_bits, "timestamp_period_ns": d.timestamp_period,
                    "transfer_queue": d.transfer_queue, "shader_float64": d.shader_float64,
                    "usable": d.refusal.is_none(), "refusal": d.refusal,
                })
            })
            .collect();
        say!("{}", serde_json::json!({ "devices": list }));
        return Ok(ExitCode::SUCCESS);
    }
    if devices.is_empty() {
        say!("no Vulkan devices");
    }
    for d in devices {
        say!("{}: {} ({}, Vulkan {})", d.index, d.name, d.kind, d.api);
        say!(
            "   maxStorageBufferRange {} B, maxComputeWorkGroupInvocations {}, timestamps {} bits at {} ns, transfer queue {}, shaderFloat64 {} (oblique views)",
            d.max_storage_buffer_range,
            d.max_workgroup_invocations,
            d.timestamp_bits,
            d.timestamp_period,
            if d.transfer_queue { "yes" } else { "no" },
            if d.shader_float64 { "yes" } else { "no" }
        );
        match d.refusal {
            Some(r) => say!("   not usable: {r}"),
            None => say!("   usable"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
