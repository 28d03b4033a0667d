//! `ocray compare` (being written).
use super::CliResult;
use clap::Args;
use std::process::ExitCode;
/// Arguments of `ocray compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {}
/// Runs `ocray compare`.
pub fn run(_a: CompareArgs) -> CliResult<ExitCode> {
    Err(super::CliError::Internal("compare is not built yet".into()))
}
