//! The camera a frame was rendered with, as `render --json` reports it:
//! every setting that reproduces the image (`--view-dir`, `--up`, `--size`
//! and `--pixel-spacing` or `--eye`, `--look-at` and `--fov`).

use super::camera::{prepare, Setup};
use super::{RenderError, RenderParams};
use crate::volume::Volume;
use serde_json::{json, Value};

/// The camera of `p`'s view of `vol` as JSON: projection, unit direction,
/// up (minus the image's down), image size, principal axis, opacity unit
/// distance, and the pixel spacing (orthographic) or the eye, look-at
/// point and field of view (perspective); `mirrored` for an anatomical view
/// whose columns are flipped.
pub fn camera_json(vol: &Volume, p: &RenderParams) -> Result<Value, RenderError> {
    let (q, mirrored) = super::anatomy::resolve(vol, p)?;
    let setup = prepare(vol, &q)?;
    let axis_name = |a: usize| ["x", "y", "z"][a];
    let mut out = match &setup {
        Setup::Axis(g) => {
            let (w, h) = g.image_size();
            let mut dir = [0.0; 3];
            dir[g.depth.axis] = if g.depth.stride > 0 { 1.0 } else { -1.0 };
            let mut up = [0.0; 3];
            up[g.row.axis] = -1.0;
            json!({
                "projection": "orthographic",
                "direction": dir,
                "up": up,
                "size": [w, h],
                "pixel_spacing": [g.col.spacing, g.row.spacing],
                "principal_axis": axis_name(g.depth.axis),
                "unit_distance": g.depth.spacing,
            })
        }
        Setup::Oblique(o) => json!({
            "projection": "orthographic",
            "direction": o.dir.to_array(),
            "up": (-o.down).to_array(),
            "size": [o.width, o.height],
            "pixel_spacing": [o.pixel.0, o.pixel.1],
            "principal_axis": axis_name(o.axis),
            "unit_distance": o.unit,
        }),
        Setup::Rays(r) => {
            let o = &r.o;
            let mut v = json!({
                "projection": if r.is_perspective() { "perspective" } else { "orthographic" },
                "direction": o.dir.to_array(),
                "up": (-o.down).to_array(),
                "size": [o.width, o.height],
                "principal_axis": axis_name(o.axis),
                "unit_distance": o.unit,
                "blend": r.blend.name(),
            });
            match &r.pinhole {
                Some(ph) => {
                    v["eye"] = json!(ph.eye.to_array());
                    v["look_at"] = json!(ph.look_at.to_array());
                    v["fov"] = json!(ph.fov);
                }
                None => v["pixel_spacing"] = json!([o.pixel.0, o.pixel.1]),
            }
            if let Some(c) = p.cuts.crop {
                v["crop"] = json!(c);
            }
            if !p.cuts.planes.is_empty() {
                v["clip_planes"] = json!(p.cuts.planes);
            }
            if let Some(t) = p.cuts.slab {
                v["slab"] = json!(t);
            }
            if let Some(c) = p.cuts.crop_ras {
                v["crop_ras"] = json!(c);
            }
            v
        }
    };
    out["mirrored"] = json!(mirrored);
    Ok(out)
}
