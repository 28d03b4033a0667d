//! The exact classification tables of integer volumes, shared by every
//! backend: SPEC 2's TF and SPEC 4's corrections evaluated once per sample
//! numerator (the q-table), per pair of stored values (the CTF pair table
//! and the pre-composited cell table) and per stored value (transparent
//! runs), so that a ray looks values up instead of evaluating them. The
//! CPU march indexes them; the Vulkan backend uploads them.

mod cells;
mod exact;
mod pairs;
mod qtable;
mod runs;

pub use cells::{cell_build_bytes, CellTable, MAX_CELL_BUILD_BYTES, MAX_CELL_SPAN};
pub use exact::ExactTables;
pub(crate) use exact::{has_cells, has_pairs, pairs_pay};
pub use pairs::ctf_pair_table;
pub use qtable::{IntTable, MAX_TABLE};
pub use runs::{transparent_runs, zero_runs, MAX_RUNS_SPAN};
