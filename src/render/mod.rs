//! What every backend renders: the parameters, the view set-up (SPEC 3's
//! axis views and SPEC 7's cameras), image regions, the frame, and the
//! backend trait.

pub mod anatomy;
mod backend;
pub mod camera;
mod frame;
mod histogram;
mod params;
pub mod rays;
mod report;
mod view;

pub use anatomy::{render_frame, Anatomical};
pub use backend::Backend;
pub use camera::{prepare, Camera, Oblique, Setup, ViewSpec};
pub use frame::{Frame, Stats};
pub use histogram::{auto_tf, normalised_histogram};
pub use params::{
    BackendFault, LatticePart, Normalise, Region, RenderError, RenderParams, SlabPlacement, ERT_THRESHOLD,
};
pub use rays::{Blend, Cuts, Pinhole, Projection, RayPlan, RaySetup};
pub use report::camera_json;
pub use view::{AxisMap, View, ViewGeometry};
