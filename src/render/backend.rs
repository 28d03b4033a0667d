//! The one interface every backend implements.

use super::{Frame, RenderError, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::{Peek, Volume};

/// One interface for every backend (CPU, Vulkan, cluster).
pub trait Backend: Send {
    /// A short name (`cpu`, `vulkan`).
    fn name(&self) -> &str;
    /// Renders `params.region` (or the whole image) of `vol` through `tf`.
    fn render(&mut self, vol: &Volume, tf: &TransferFunction, params: &RenderParams) -> Result<Frame, RenderError>;
    /// Warnings gathered since the last call (e.g. an unusable pipeline
    /// cache file), for the caller to show; the library never prints.
    fn take_warnings(&mut self) -> Vec<String> {
        vec![]
    }
    /// Makes ahead what a first render with `params` would make before it
    /// looks at a volume (the CPU backend's worker threads), so that a
    /// caller can do it while it loads one, outside the timed render; a
    /// render makes whatever is still missing.
    fn warm_up(&mut self, params: &RenderParams) -> Result<(), RenderError> {
        let _ = params;
        Ok(())
    }
    /// Makes what renders of `vol` with `params` need that depends on the
    /// volume alone (the CPU backend's brick ranges, for empty-space
    /// skipping), so that a caller can do it once, after the load and
    /// outside a timed render, as a peer builds its min-max volume in an
    /// untimed first frame; a render makes it itself where this was not
    /// called.
    fn index(&mut self, vol: &Volume, params: &RenderParams) -> Result<(), RenderError> {
        let _ = (vol, params);
        Ok(())
    }
    /// Starts making, while the caller loads a volume whose values `peek`
    /// describes, what a first render of it through `tf` with `params`
    /// would make before it looks at a voxel (the CPU backend's
    /// classification tables, on a helper thread), and returns at once.
    /// Only ahead of time: a render takes what was made only where its
    /// volume, TF and parameters turn out to need exactly that, and makes
    /// it itself otherwise.
    fn prefetch(&mut self, peek: &Peek, tf: &TransferFunction, params: &RenderParams) {
        let _ = (peek, tf, params);
    }
}
