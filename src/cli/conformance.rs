//! `ocray conformance`.

use super::args::{make_backend, GpuArgs};
use super::{CliError, CliResult};
use clap::Args;
use ocray::conformance::{load_cases, run_case};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ocray conformance`.
#[derive(Args, Debug)]
pub struct ConformanceArgs {
    /// The suite's cases.json.
    #[arg(default_value = "../shared/conformance/cases.json")]
    pub cases: PathBuf,
    /// Backend to test.
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    #[command(flatten)]
    pub gpu: GpuArgs,
}

/// Runs `ocray conformance`; exit 1 when any case fails.
pub fn run(a: ConformanceArgs) -> CliResult<ExitCode> {
    let (base, cases) = load_cases(&a.cases).map_err(CliError::input)?;
    let mut backend = make_backend(&a.backend, &a.gpu)?;
    let (mut passed, mut failed) = (0, 0);
    for case in &cases {
        let r = run_case(backend.as_mut(), &base, case);
        if r.passed() {
            passed += 1;
            say!("PASS {:<48} max diff {:.3e} (tolerance {:.1e})", r.name, r.max_diff, r.tolerance);
        } else {
            failed += 1;
            match &r.error {
                Some(e) => say!("FAIL {:<48} {e}", r.name),
                None => say!("FAIL {:<48} max diff {:.3e} (tolerance {:.1e})", r.name, r.max_diff, r.tolerance),
            }
        }
    }
    say!("{passed} passed, {failed} failed");
    Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
