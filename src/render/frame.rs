//! A rendered region and its statistics.

use super::Region;
use crate::image::Image;

/// What a render did and how long it took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    /// Wall-clock seconds of the render call.
    pub seconds: f64,
    /// SPEC samples of the rendered region: `(n_a - 1)·N·pixels`.
    pub samples: u64,
    /// Cells (ray × cell) skipped as empty.
    pub cells_skipped: u64,
    /// The part of `seconds` spent before the march (CPU: the worker
    /// pool and the frame's tables, near 0 when a backend reuses them).
    pub setup_seconds: f64,
}

impl Stats {
    /// SPEC samples per second.
    pub fn samples_per_second(&self) -> f64 {
        if self.seconds > 0.0 {
            self.samples as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// A rendered region.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The pixels of `region` (`region.width × region.height`).
    pub image: Image,
    /// Which part of the full image this is.
    pub region: Region,
    /// Full image width.
    pub full_width: usize,
    /// Full image height.
    pub full_height: usize,
    /// Timing and counts.
    pub stats: Stats,
    /// Per-stage device timings (GPU backends).
    pub profile: Option<crate::profile::Profile>,
}
