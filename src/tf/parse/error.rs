//! Why a transfer function was refused, and how its numbers are printed.

use std::path::{Path, PathBuf};

/// Why a transfer function was rejected. [`TfError::File`] wraps any other
/// variant with the path it came from; [`TfError::problem`] looks through it.
#[derive(Debug, thiserror::Error)]
pub enum TfError {
    /// The error `source` arose in the file `path`.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong in it.
        source: Box<TfError>,
    },
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// The text is not JSON (serde's message, with line and column).
    #[error("not JSON: {0}")]
    NotJson(String),
    /// Valid JSON, but not a TF in either accepted layout.
    #[error("{0}")]
    Format(String),
    /// No control points at all.
    #[error("no control points")]
    Empty,
    /// A point lies before the one preceding it.
    #[error(
        "{list} {index} ({coord} = {}) is before {list} {prev_index} ({coord} = {}): \
         points must be sorted by {coord}",
        num(*.value),
        num(*.prev_value)
    )]
    Unsorted {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// The position's name: `s` or `x`.
        coord: &'static str,
        /// 1-based index of the offending point.
        index: usize,
        /// Its position.
        value: f64,
        /// 1-based index of the point before it.
        prev_index: usize,
        /// That point's position.
        prev_value: f64,
    },
    /// A component is finite but outside `[0, 1]`.
    #[error("{list} {index}: {component} {} is outside [0, 1]", num(*.value))]
    OutOfRange {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// 1-based index of the point.
        index: usize,
        /// `s`, `red`, `green`, `blue` or `opacity`.
        component: &'static str,
        /// The value.
        value: f64,
    },
    /// A component is NaN or infinite.
    #[error("{list} {index}: {component} is {value}, not a finite number")]
    NotFinite {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// 1-based index of the point.
        index: usize,
        /// `s`, `x`, `red`, `green`, `blue` or `opacity`.
        component: &'static str,
        /// The value (NaN or ±inf).
        value: f64,
    },
    /// Data-value positions cannot be mapped to `s` with this `lo, hi`.
    #[error("cannot map data values to s with lo = {lo}, hi = {hi}: {why}")]
    BadRange {
        /// The normalisation's low end.
        lo: f64,
        /// The normalisation's high end.
        hi: f64,
        /// `lo == hi`, or a bound not finite.
        why: &'static str,
    },
}

impl TfError {
    /// The problem itself, without the [`TfError::File`] wrapper.
    pub fn problem(&self) -> &TfError {
        match self {
            TfError::File { source, .. } => source.problem(),
            other => other,
        }
    }

    /// Wraps the error with the file it came from.
    pub fn in_file(self, path: &Path) -> TfError {
        TfError::File { path: path.to_path_buf(), source: Box::new(self) }
    }
}

/// A number for an error line: plain where that is short, else in
/// scientific notation (`-1e-300` rather than 300 digits).
pub(crate) fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
