//! The CPU's exact classification tables on the device (`--gpu-tables on`,
//! the default): built by [`crate::tables::ExactTables`] once per (volume, TF,
//! normalisation, N, correction, shading, skipping) and kept between
//! frames, read by `glsl/fused_tables.comp` (fused path) and
//! `glsl/composite_tables.comp` (slice pipeline) through
//! `glsl/lib/exact_cell.glsl`.

use super::device::Device;
use super::frame::{storage_buffer, words_f32};
use super::memory::Buffer;
use super::GpuError;
use crate::render::RenderParams;
use crate::tables::ExactTables;
use crate::tf::TransferFunction;
use crate::volume::Volume;
use std::sync::Arc;

/// What the tables depend on.
#[derive(Clone, Debug, PartialEq)]
struct Key {
    volume: u64,
    tf: TransferFunction,
    lo: u64,
    hi: u64,
    n: usize,
    mode: crate::correction::Correction,
    shading: bool,
    skipping: bool,
}

/// The tables in storage buffers (a 16-byte placeholder where one is not
/// used: every binding needs a buffer).
pub(super) struct GpuTables {
    key: Key,
    /// Lowest stored value and the number of values.
    pub push: [i32; 4],
    /// The table shaders' specialisation constants 3..5: pairs, cells, runs.
    pub flags: [u32; 3],
    pub qtab: Buffer,
    pub runs: Buffer,
    pub pairs: Buffer,
    pub cells: Buffer,
}

fn key(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Key {
    let (lo, hi) = p.lo_hi(vol);
    Key {
        volume: vol.id(),
        tf: tf.clone(),
        lo: lo.to_bits(),
        hi: hi.to_bits(),
        n: p.oversample,
        mode: p.correction,
        shading: p.shading,
        skipping: p.skipping,
    }
}

/// Device bytes of the tables of `vol` at N = `n` (an upper bound, for the
/// memory budget); 0 where there would be none.
pub(super) fn table_bytes(vol: &Volume, n: usize) -> u64 {
    match vol.integer_range() {
        Some((a, b)) => {
            let span = (b as i64 - a as i64 + 1) as u64;
            let cells = if span <= crate::tables::MAX_CELL_SPAN as u64 { span * span * 20 } else { 0 };
            ((span - 1) * n as u64 + 1) * 16 + span * 4 + cells
        }
        None => 0,
    }
}

impl GpuTables {
    /// The tables for this frame: `cached` where it is for the same
    /// settings, else built and uploaded; `None` where the volume has no
    /// q-table (float data, ranges too wide).
    pub fn get(
        cached: &mut Option<GpuTables>,
        device: &Arc<Device>,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
    ) -> Result<bool, GpuError> {
        let k = key(vol, tf, p);
        if cached.as_ref().is_some_and(|t| t.key == k) {
            return Ok(true);
        }
        *cached = None;
        let Some(t) = ExactTables::build(vol, tf, p) else {
            return Ok(false);
        };
        let f32s = |v: &[[f32; 4]]| words_f32(v).collect::<Vec<u8>>();
        let placeholder = [0u8; 16];
        let qtab = storage_buffer(device, "q-table", &f32s(&t.qtab))?;
        let runs = match &t.runs {
            Some(r) => storage_buffer(device, "runs", &r.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())?,
            None => storage_buffer(device, "runs", &placeholder)?,
        };
        let pairs = match &t.pairs {
            Some(p) => storage_buffer(device, "pairs", &p.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())?,
            None => storage_buffer(device, "pairs", &placeholder)?,
        };
        let cells = match &t.cells {
            Some(c) => storage_buffer(device, "cells", &f32s(c))?,
            None => storage_buffer(device, "cells", &placeholder)?,
        };
        *cached = Some(GpuTables {
            key: k,
            push: [t.smin, t.span as i32, 0, 0],
            flags: [t.pairs.is_some() as u32, t.cells.is_some() as u32, t.runs.is_some() as u32],
            qtab,
            runs,
            pairs,
            cells,
        });
        Ok(true)
    }
}
