//! Anatomical views: the pictures 3D Slicer's 3D-view buttons show
//! (orthographic, never mirrored, physical aspect), for a volume whose file
//! states its index-to-patient transform.
//!
//! In RAS+ patient coordinates (view direction `d`, image up, and what lies
//! on the image's right, which is `d × up`, SPEC 7's column vector):
//!
//! | view | d | up | image right |
//! | --- | --- | --- | --- |
//! | anterior | (0,−1,0) | S | patient's left |
//! | posterior | (0,1,0) | S | patient's right |
//! | left | (1,0,0) | S | posterior |
//! | right | (−1,0,0) | S | anterior |
//! | superior | (0,0,−1) | A | patient's right |
//! | inferior | (0,0,1) | A | patient's left |
//!
//! The renderer's physical space is `index · spacing`; with the transform's
//! linear part `A`, patient directions map into it through
//! `B⁻¹ = (A · diag(spacing)⁻¹)⁻¹`. Where `det A < 0` (a left-handed index
//! space: NIfTI qfac −1, many DICOM stacks) the picture SPEC 7 computes for
//! the mapped camera is the mirror image of the patient's, so its columns
//! are flipped: [`render_frame`] does that, for whole images and regions
//! alike.

use super::{Backend, Camera, Frame, Region, RenderError, RenderParams, ViewSpec};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use glam::{DMat3, DVec3};

/// The six anatomical views.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Anatomical {
    /// Looking at the patient's front (along −A).
    Anterior,
    /// Looking at the patient's back (along +A).
    Posterior,
    /// Looking at the patient's left side (along +R).
    Left,
    /// Looking at the patient's right side (along −R).
    Right,
    /// Looking down on the head (along −S).
    Superior,
    /// Looking up from the feet (along +S).
    Inferior,
}

impl Anatomical {
    /// Every view, in Slicer's button order.
    pub const ALL: [Anatomical; 6] = [
        Anatomical::Anterior,
        Anatomical::Posterior,
        Anatomical::Left,
        Anatomical::Right,
        Anatomical::Superior,
        Anatomical::Inferior,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Anatomical::Anterior => "anterior",
            Anatomical::Posterior => "posterior",
            Anatomical::Left => "left",
            Anatomical::Right => "right",
            Anatomical::Superior => "superior",
            Anatomical::Inferior => "inferior",
        }
    }

    /// View direction and up in RAS+.
    pub fn ras(self) -> (DVec3, DVec3) {
        let (s, a) = (DVec3::Z, DVec3::Y);
        match self {
            Anatomical::Anterior => (-DVec3::Y, s),
            Anatomical::Posterior => (DVec3::Y, s),
            Anatomical::Left => (DVec3::X, s),
            Anatomical::Right => (-DVec3::X, s),
            Anatomical::Superior => (-DVec3::Z, a),
            Anatomical::Inferior => (DVec3::Z, a),
        }
    }
}

impl std::str::FromStr for Anatomical {
    type Err = String;
    fn from_str(s: &str) -> Result<Anatomical, String> {
        Anatomical::ALL.into_iter().find(|v| v.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            format!("unknown anatomical view '{s}': use anterior, posterior, left, right, superior or inferior")
        })
    }
}

/// The camera in the renderer's physical space that shows `view` of `vol`
/// (its size, pixel spacing and unit distance from `base`), and whether
/// the picture must be mirrored (columns flipped) to show the patient as
/// the view means.
pub fn anatomical_camera(view: Anatomical, vol: &Volume, base: &Camera) -> Result<(Camera, bool), RenderError> {
    let Some(t) = vol.transform() else {
        return Err(RenderError::Params(format!(
            "--view {}: the volume's file states no orientation in the patient (raw files have none; NIfTI, \
             NRRD with 'space', DICOM and MetaImage do); use --view ±x|±y|±z or --view-dir",
            view.name()
        )));
    };
    let s = vol.spacing();
    let b = t.linear() * DMat3::from_diagonal(DVec3::new(1.0 / s[0], 1.0 / s[1], 1.0 / s[2]));
    let det = b.determinant();
    if !(det.is_finite() && det.abs() > 1e-12) {
        return Err(RenderError::Params(format!(
            "--view {}: the volume's index-to-patient transform is singular",
            view.name()
        )));
    }
    let inv = b.inverse();
    let (d, up) = view.ras();
    let camera = Camera { dir: (inv * d).to_array(), up: Some((inv * up).to_array()), ..base.clone() };
    Ok((camera, det < 0.0))
}

/// `params` with an anatomical view replaced by its camera for `vol`, and
/// whether the picture is to be mirrored; other views unchanged.
pub fn resolve(vol: &Volume, params: &RenderParams) -> Result<(RenderParams, bool), RenderError> {
    match &params.view {
        ViewSpec::Anatomical(view, base) => {
            let (camera, mirror) = anatomical_camera(*view, vol, base)?;
            Ok((RenderParams { view: ViewSpec::Oblique(camera), ..params.clone() }, mirror))
        }
        _ => Ok((params.clone(), false)),
    }
}

/// Renders through `backend` with any view, anatomical ones included:
/// resolves the view for `vol`, and where the picture is mirrored renders
/// the mirrored region and flips its columns.
pub fn render_frame(
    backend: &mut dyn Backend,
    vol: &Volume,
    tf: &TransferFunction,
    params: &RenderParams,
) -> Result<Frame, RenderError> {
    let (resolved, mirror) = resolve(vol, params)?;
    if !mirror {
        return backend.render(vol, tf, &resolved);
    }
    let (w, _) = resolved.setup(vol)?.image_size();
    let wanted = resolved.region;
    let mut inner = resolved;
    if let Some(r) = wanted {
        if r.x + r.width > w {
            return Err(RenderError::Params(format!(
                "region columns {}..{} lie outside the image's {w}",
                r.x,
                r.x + r.width
            )));
        }
        inner.region = Some(Region { x: w - r.x - r.width, ..r });
    }
    let mut frame = backend.render(vol, tf, &inner)?;
    let width = frame.image.width;
    for row in frame.image.pixels.chunks_mut(width.max(1)) {
        row.reverse();
    }
    if let Some(r) = wanted {
        frame.region = r;
    } else {
        frame.region.x = w - frame.region.x - frame.region.width;
    }
    Ok(frame)
}
