//! SPEC 2's rules for control points: at least one, sorted, every
//! component finite and in `[0, 1]`.

use super::error::TfError;
use crate::tf::ControlPoint;

pub(super) const COMPONENTS: [&str; 5] = ["s", "red", "green", "blue", "opacity"];

/// Checks SPEC 2's rules: at least one point, sorted by `s` (equal `s`
/// allowed: a step), every component (`s` included) finite and in `[0, 1]`.
pub fn validate(points: &[ControlPoint]) -> Result<(), TfError> {
    if points.is_empty() {
        return Err(TfError::Empty);
    }
    for (i, p) in points.iter().enumerate() {
        let values = [p.s, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]];
        for (value, component) in values.into_iter().zip(COMPONENTS) {
            check_unit("point", i, component, value)?;
        }
        if i > 0 && p.s < points[i - 1].s {
            return Err(TfError::Unsorted {
                list: "point",
                coord: "s",
                index: i + 1,
                value: p.s,
                prev_index: i,
                prev_value: points[i - 1].s,
            });
        }
    }
    Ok(())
}

/// Checks one component: finite, then in `[0, 1]`. `i` is 0-based.
pub(super) fn check_unit(list: &'static str, i: usize, component: &'static str, value: f64) -> Result<(), TfError> {
    if !value.is_finite() {
        return Err(TfError::NotFinite { list, index: i + 1, component, value });
    }
    if !(0.0..=1.0).contains(&value) {
        return Err(TfError::OutOfRange { list, index: i + 1, component, value });
    }
    Ok(())
}

/// Positions must not decrease (equal = a step).
pub(super) fn check_sorted(
    list: &'static str,
    coord: &'static str,
    xs: impl Iterator<Item = f64>,
) -> Result<(), TfError> {
    let mut prev: Option<f64> = None;
    for (i, x) in xs.enumerate() {
        if let Some(p) = prev {
            if x < p {
                return Err(TfError::Unsorted { list, coord, index: i + 1, value: x, prev_index: i, prev_value: p });
            }
        }
        prev = Some(x);
    }
    Ok(())
}
