//! Breakpoints as read, merged into control points: colour and opacity
//! evaluated each from its own list, positions mapped to `s` and clipped
//! to `[0, 1]`.

use super::error::TfError;
use crate::tf::{ControlPoint, TransferFunction};

/// Builds a TF from colour and opacity breakpoints in data values, mapped
/// with `lo, hi` (`lo != hi`), merged as ParaView files are (the built-in
/// Slicer presets).
pub(crate) fn from_data_breaks(
    colour: Vec<(f64, [f64; 3])>,
    opacity: Vec<(f64, f64)>,
    lo: f64,
    hi: f64,
) -> Result<TransferFunction, TfError> {
    if !lo.is_finite() || !hi.is_finite() {
        return Err(TfError::BadRange { lo, hi, why: "the bounds must be finite" });
    }
    if lo == hi {
        return Err(TfError::BadRange { lo, hi, why: "lo == hi leaves no range" });
    }
    TransferFunction::from_points(Breaks { colour, opacity }.merge_map(lo, hi))
}

/// Breakpoints as read from a file, positions not yet mapped.
pub(super) struct Breaks {
    /// `(x, [r, g, b])`, sorted by `x`.
    pub(super) colour: Vec<(f64, [f64; 3])>,
    /// `(x, alpha)`, sorted by `x`; empty means opacity 1 everywhere.
    pub(super) opacity: Vec<(f64, f64)>,
}

/// Left limit and value (right-continuous) at `x` of a piecewise-linear
/// function given by sorted breakpoints, constant beyond the ends. At a
/// repeated `x` the first point there gives the left limit and the last
/// the value.
fn eval_lr<const N: usize>(list: &[(f64, [f64; N])], x: f64) -> ([f64; N], [f64; N]) {
    let first_ge = list.partition_point(|p| p.0 < x);
    let after = list.partition_point(|p| p.0 <= x);
    if first_ge < after {
        // Breakpoints at exactly x: indices first_ge .. after.
        return (list[first_ge].1, list[after - 1].1);
    }
    let v = if first_ge == 0 {
        list[0].1
    } else if first_ge == list.len() {
        list[list.len() - 1].1
    } else {
        let (a, b) = (&list[first_ge - 1], &list[first_ge]);
        let t = (x - a.0) / (b.0 - a.0);
        // The same formula as `TransferFunction::eval`.
        std::array::from_fn(|c| a.1[c] + t * (b.1[c] - a.1[c]))
    };
    (v, v)
}

impl Breaks {
    /// ParaView's opacity for a preset without `Points`: a linear ramp
    /// from 0 at the first colour `x` to 1 at the last.
    pub(super) fn ramp(&self) -> Vec<(f64, f64)> {
        match (self.colour.first(), self.colour.last()) {
            (Some(a), Some(b)) if b.0 > a.0 => vec![(a.0, 0.0), (b.0, 1.0)],
            _ => vec![],
        }
    }

    /// Each list's `x` range mapped onto `[0, 1]` (colour and opacity by
    /// their own ranges, as ParaView rescales its colour and opacity
    /// functions each to the data range); a list whose points share one
    /// `x` is put at 0 (a constant).
    pub(super) fn rescaled(&self) -> Breaks {
        fn unit<T: Copy>(list: &[(f64, T)]) -> Vec<(f64, T)> {
            let (a, b) = match (list.first(), list.last()) {
                (Some(a), Some(b)) => (a.0, b.0),
                _ => return vec![],
            };
            list.iter().map(|&(x, v)| (if b > a { ((x - a) / (b - a)).clamp(0.0, 1.0) } else { 0.0 }, v)).collect()
        }
        Breaks { colour: unit(&self.colour), opacity: unit(&self.opacity) }
    }

    /// SPEC JSON read in `s`: the points as written.
    pub(super) fn spec_points(&self) -> Vec<ControlPoint> {
        self.colour
            .iter()
            .zip(&self.opacity)
            .map(|(c, a)| ControlPoint { s: c.0, rgba: [c.1[0], c.1[1], c.1[2], a.1] })
            .collect()
    }

    /// Merges colour and opacity breakpoints, maps `x` to `s` with
    /// `lo, hi` (`lo != hi`) and clips to `s ∈ [0, 1]`.
    pub(super) fn merge_map(&self, lo: f64, hi: f64) -> Vec<ControlPoint> {
        let opacity: Vec<(f64, [f64; 1])> = self.opacity.iter().map(|&(x, a)| (x, [a])).collect();
        let mut xs: Vec<f64> = self.colour.iter().map(|c| c.0).chain(opacity.iter().map(|a| a.0)).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();

        // In x, left to right: one point where both lists are continuous,
        // two (left limit, then value) where either steps.
        let mut merged: Vec<(f64, [f64; 4])> = Vec::with_capacity(xs.len() * 2);
        for &x in &xs {
            let (cl, cr) = eval_lr(&self.colour, x);
            let (al, ar) = if opacity.is_empty() { ([1.0], [1.0]) } else { eval_lr(&opacity, x) };
            let left = [cl[0], cl[1], cl[2], al[0]];
            let right = [cr[0], cr[1], cr[2], ar[0]];
            merged.push((x, left));
            if right != left {
                merged.push((x, right));
            }
        }

        let mut points: Vec<ControlPoint> =
            merged.into_iter().map(|(x, rgba)| ControlPoint { s: (x - lo) / (hi - lo), rgba }).collect();
        if hi < lo {
            // s decreases with x; reversing keeps the order of each step's
            // pair reversed too, so the smaller-x side holds at the step.
            points.reverse();
        }
        clip_unit(points)
    }
}

/// Right-continuous evaluation of sorted points (as `TransferFunction::eval`,
/// for points not yet validated).
fn eval_points(points: &[ControlPoint], s: f64) -> [f64; 4] {
    let list: Vec<(f64, [f64; 4])> = points.iter().map(|p| (p.s, p.rgba)).collect();
    eval_lr(&list, s).1
}

/// Restricts sorted points to `s ∈ [0, 1]` without changing the function
/// there: drops points outside and puts the value the function had at an
/// end there when points beyond it were dropped and none sits on it.
fn clip_unit(points: Vec<ControlPoint>) -> Vec<ControlPoint> {
    let below = points.iter().any(|p| p.s < 0.0);
    let above = points.iter().any(|p| p.s > 1.0);
    if !below && !above {
        return points;
    }
    let mut kept: Vec<ControlPoint> = points.iter().copied().filter(|p| (0.0..=1.0).contains(&p.s)).collect();
    // With a point on s = 0 kept, the function on [0, first kept) is that
    // point's; without one, the dropped points shaped it.
    if below && kept.first().is_none_or(|p| p.s > 0.0) {
        kept.insert(0, ControlPoint { s: 0.0, rgba: eval_points(&points, 0.0) });
    }
    if above && kept.last().is_none_or(|p| p.s < 1.0) {
        kept.push(ControlPoint { s: 1.0, rgba: eval_points(&points, 1.0) });
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_lr_steps_and_ends() {
        let l = [(0.0, [0.0]), (1.0, [1.0]), (1.0, [3.0]), (2.0, [5.0])];
        assert_eq!(eval_lr(&l, -1.0), ([0.0], [0.0]));
        assert_eq!(eval_lr(&l, 0.5), ([0.5], [0.5]));
        assert_eq!(eval_lr(&l, 1.0), ([1.0], [3.0]));
        assert_eq!(eval_lr(&l, 1.5), ([4.0], [4.0]));
        assert_eq!(eval_lr(&l, 3.0), ([5.0], [5.0]));
    }
}
