//! (filled in by the TF work)
use super::ControlPoint;

/// TF errors (placeholder).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct TfError(pub String);

/// Where TF positions live.
#[derive(Clone, Copy, Debug)]
pub enum TfValues {
    /// Normalised scalars.
    S,
}
/// Validates points.
pub fn validate(_p: &[ControlPoint]) -> Result<(), TfError> {
    Ok(())
}
/// Parses.
pub fn parse_str(_t: &str, _lo: f64, _hi: f64) -> Result<super::TransferFunction, TfError> {
    Err(TfError("todo".into()))
}
/// Loads.
pub fn load(_p: &std::path::Path, _lo: f64, _hi: f64) -> Result<super::TransferFunction, TfError> {
    Err(TfError("todo".into()))
}
