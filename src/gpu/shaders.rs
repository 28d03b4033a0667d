//! The SPIR-V that build.rs compiled from `glsl/`.

/// `glsl/fused.comp`: the resident-volume march.
pub const FUSED: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fused.spv"));
/// `glsl/correction_test.comp`: `glsl/lib/correction.glsl` on a table of cells.
pub const CORRECTION_TEST: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/correction_test.spv"));
