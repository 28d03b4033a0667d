//! Stacking a series into a volume: every slice alike in size, type,
//! orientation, pixel spacing and scaling; the slices ordered along their
//! normal and their gaps checked for evenness; the spacing and the
//! index-to-patient transform taken from their positions.

use super::header::{Geometry, Header, Slice};
use super::pixels::read_pixels;
use crate::volume::io::{finish, slab_dims, with_transform, LoadError, LoadOptions};
use crate::volume::{Scaling, Transform, Volume};
use glam::DVec3;
use std::path::Path;

/// Direction cosines closer than this are the same orientation.
const ORIENTATION_TOL: f64 = 1e-4;
/// Uneven spacing is refused beyond this fraction of the mean gap ...
const GAP_REL_TOL: f64 = 0.01;
/// ... or this many millimetres, whichever is larger.
const GAP_ABS_TOL: f64 = 0.01;

fn name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// `a` and `b` are the same direction cosines.
fn same_orientation(a: &[f64; 6], b: &[f64; 6]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= ORIENTATION_TOL)
}

/// Orders, checks and stacks the series' frames into a volume; `path`
/// names it in errors.
pub(super) fn assemble(
    path: &Path,
    headers: Vec<Header>,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Volume, LoadError> {
    let Some(first) = headers.first() else {
        return Err(LoadError::new(path, "holds no DICOM images"));
    };
    // Every file alike in layout and type.
    for h in &headers[1..] {
        let what =
            if (h.rows, h.cols) != (first.rows, first.cols) {
                Some(format!(
                    "is {}x{} (columns x rows), but {} is {}x{}",
                    h.cols,
                    h.rows,
                    name(&first.path),
                    first.cols,
                    first.rows
                ))
            } else if (h.bits, h.stored, h.signed) != (first.bits, first.stored, first.signed) {
                Some(format!(
                "has BitsAllocated {} BitsStored {} PixelRepresentation {}, but {} has {} {} {} (mixed pixel types)",
                h.bits, h.stored, h.signed as u8, name(&first.path), first.bits, first.stored, first.signed as u8
            ))
            } else if h.photometric != first.photometric {
                Some(format!("is {}, but {} is {}", h.photometric, name(&first.path), first.photometric))
            } else {
                None
            };
        if let Some(msg) = what {
            return Err(LoadError::new(&h.path, msg));
        }
    }
    let mut slices: Vec<Slice> = headers
        .iter()
        .enumerate()
        .flat_map(|(file, h)| (0..h.frames).map(move |frame| Slice { file, frame }))
        .collect();
    let geo = |s: &Slice| headers[s.file].geometry[s.frame];
    let slice_name = |s: &Slice| {
        let h = &headers[s.file];
        if h.frames > 1 {
            format!("{} frame {}", name(&h.path), s.frame + 1)
        } else {
            name(&h.path)
        }
    };
    let slice_path = |s: &Slice| headers[s.file].path.clone();
    // One orientation, one pixel spacing, one scaling.
    let g0 = geo(&slices[0]);
    for s in &slices[1..] {
        let g = geo(s);
        let msg = match (g0.orientation, g.orientation) {
            (Some(a), Some(b)) if !same_orientation(&a, &b) => Some(format!(
                "has ImageOrientationPatient {b:?}, but {} has {a:?} (mixed orientations)",
                slice_name(&slices[0])
            )),
            (Some(_), None) | (None, Some(_)) => {
                Some(format!("mixed orientations: {} has ImageOrientationPatient, this slice has not", slice_name(&slices[0])))
            }
            _ => None,
        }
        .or_else(|| {
            (g.pixel_spacing != g0.pixel_spacing).then(|| {
                format!("has PixelSpacing {:?}, but {} has {:?} (mixed spacing)", g.pixel_spacing, slice_name(&slices[0]), g0.pixel_spacing)
            })
        })
        .or_else(|| {
            ((g.slope, g.inter) != (g0.slope, g0.inter)).then(|| {
                format!(
                    "has RescaleSlope/RescaleIntercept {}/{}, but {} has {}/{}: per-slice rescale is not supported (ocray applies one scaling per volume)",
                    g.slope.unwrap_or(1.0), g.inter.unwrap_or(0.0), slice_name(&slices[0]), g0.slope.unwrap_or(1.0), g0.inter.unwrap_or(0.0)
                )
            })
        });
        if let Some(msg) = msg {
            let who = if headers[s.file].frames > 1 { format!("frame {}: ", s.frame + 1) } else { String::new() };
            return Err(LoadError::new(&slice_path(s), format!("{who}{msg}")));
        }
    }
    let (x, y, z) = (first.cols, first.rows, slices.len());
    let positive = |v: Option<f64>| v.filter(|s| s.is_finite() && *s > 0.0);
    let [row_sp, col_sp] = g0.pixel_spacing.unwrap_or([1.0, 1.0]);
    let sx = positive(Some(col_sp)).unwrap_or(1.0);
    let sy = positive(Some(row_sp)).unwrap_or(1.0);
    // The acquisition order: InstanceNumber, then file name, then frame.
    let order = |s: &Slice| (headers[s.file].instance.unwrap_or(i64::MIN), s.file, s.frame);
    slices.sort_by_key(order);
    let positions: Option<Vec<DVec3>> = slices.iter().map(|s| geo(s).position.map(DVec3::from_array)).collect();
    // The slice normal; without an orientation, the direction from the
    // first slice (by InstanceNumber) to the last.
    let normal = match (g0.orientation, &positions) {
        (Some(o), _) => Some(DVec3::new(o[0], o[1], o[2]).cross(DVec3::new(o[3], o[4], o[5]))),
        (None, Some(p)) if z >= 2 => Some((p[z - 1] - p[0]).normalize_or_zero()),
        (None, _) => None,
    };
    let sz = match (z, positions, normal) {
        (2.., Some(_), Some(n)) if n.length() > 0.5 => {
            // Ordered along the slice normal; the direction kept is the
            // acquisition's (the first slice by InstanceNumber stays first).
            let d = |s: &Slice| geo(s).position.map_or(0.0, |p| DVec3::from_array(p).dot(n));
            let before = (d(&slices[0]), d(&slices[z - 1]));
            slices.sort_by(|a, b| d(a).total_cmp(&d(b)).then_with(|| order(a).cmp(&order(b))));
            if before.0 > before.1 {
                slices.reverse();
            }
            let ds: Vec<f64> = slices.iter().map(d).collect();
            let gaps: Vec<f64> = ds.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
            let mean = (ds[z - 1] - ds[0]).abs() / (z - 1) as f64;
            if let Some(i) = gaps.iter().position(|g| *g < GAP_ABS_TOL) {
                return Err(LoadError::new(
                    path,
                    format!(
                        "{} and {} lie at the same position (a repeated slice?)",
                        slice_name(&slices[i]),
                        slice_name(&slices[i + 1])
                    ),
                ));
            }
            let tol = (GAP_REL_TOL * mean).max(GAP_ABS_TOL);
            let (lo, hi) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), g| (lo.min(*g), hi.max(*g)));
            if hi - mean > tol || mean - lo > tol {
                let what = format!(
                    "uneven slice spacing: gaps from {lo:.4} to {hi:.4} mm (mean {mean:.4}, tolerance {tol:.4})"
                );
                if !opts.allow_uneven {
                    return Err(LoadError::new(path, format!("{what}; --allow-uneven loads it with the mean gap")));
                }
                warnings.push(format!("{}: {what}; loaded with the mean gap (not resampled)", path.display()));
            }
            // The step from slice to slice, as the transform's k column.
            let p: Vec<DVec3> = slices.iter().filter_map(|s| geo(s).position.map(DVec3::from_array)).collect();
            let total: f64 = p.windows(2).map(|w| (w[1] - w[0]).length()).sum();
            positive(Some(total / (z - 1) as f64)).unwrap_or(1.0)
        }
        _ => {
            let between = positive(first.between);
            let thick = positive(g0.thickness);
            if z >= 2 {
                let (by, v) = match (between, thick) {
                    (Some(b), _) => ("SpacingBetweenSlices", b),
                    (None, Some(t)) => ("SliceThickness", t),
                    (None, None) => ("nothing (1 mm assumed)", 1.0),
                };
                warnings.push(format!(
                    "{}: no per-slice positions; slices ordered by InstanceNumber / frame and spaced by {by} ({v} mm)",
                    path.display()
                ));
            }
            between.or(thick).unwrap_or(1.0)
        }
    };
    if first.photometric == "MONOCHROME1" {
        warnings.push(format!("{}: MONOCHROME1: values kept as stored (low values display bright)", path.display()));
    }
    // The spacing and transform come from every slice; only the slab's
    // pixels are read.
    let (slab, sel) = slab_dims(path, [x, y, z], opts)?;
    let voxels = read_pixels(path, &headers, &slices, sel)?;
    let (slope, inter) = (g0.slope.unwrap_or(1.0), g0.inter.unwrap_or(0.0));
    let scaling = (slope != 1.0 || inter != 0.0).then_some(Scaling { slope: slope as f32, inter: inter as f32 });
    let vol = finish(path, slab, [sx, sy, sz], voxels, opts)?
        .try_with_scaling(scaling)
        .map_err(|e| LoadError::values(path, e))?;
    let geos: Vec<Geometry> = slices.iter().map(geo).collect();
    Ok(with_transform(vol, transform(&geos, [sx, sy, sz]), opts))
}

/// Index to patient (RAS+): ImageOrientationPatient's row direction is the
/// i axis (along a row, column index growing), its column direction the j
/// axis, both in LPS; the k axis steps from the first slice's
/// ImagePositionPatient to the last's (in ocray's slice order), or along
/// the normal by the z spacing without per-slice positions. `None` without
/// orientation and position.
fn transform(slices: &[Geometry], [sx, sy, sz]: [f64; 3]) -> Option<Transform> {
    let first = slices.first()?;
    let o = first.orientation?;
    let (row, col) = (DVec3::new(o[0], o[1], o[2]), DVec3::new(o[3], o[4], o[5]));
    let origin = DVec3::from_array(first.position?);
    let k = match slices {
        [.., last] if slices.len() > 1 && last.position.is_some() => {
            (DVec3::from_array(last.position?) - origin) / (slices.len() - 1) as f64
        }
        _ => row.cross(col).normalize_or_zero() * sz,
    };
    let t = Transform::from_lps_columns([row * sx, col * sy, k], origin);
    t.is_valid().then_some(t)
}
