//! (filled in by the TF work)
/// A preset.
pub struct Preset;
/// Lookup.
pub fn preset(_n: &str) -> Option<super::TransferFunction> {
    None
}
/// All.
pub fn presets() -> &'static [Preset] {
    &[]
}
