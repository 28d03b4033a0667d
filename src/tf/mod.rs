//! Transfer functions (SPEC 2 and 8): control points, exact piecewise-linear
//! evaluation, the maximum opacity over an interval (for empty-space
//! skipping), JSON and ParaView parsing, and built-in presets.

mod auto;
mod parse;
mod presets;

pub use auto::{auto_tf_of, AUTO_BINS};
pub use parse::{
    load, load_as, load_preset_names, load_with, load_with_warnings, parse_str, parse_str_as, parse_str_with,
    parse_str_with_warnings, preset_names, to_json, validate, TfError, TfRead, TfValues,
};
pub use presets::{
    catalogue, data_presets, preset, presets, window_level, DataPreset, Preset, PresetUnits, AUTO_DESCRIPTION,
};

/// One control point: a normalised scalar `s` and its RGBA.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlPoint {
    /// Normalised scalar in `[0, 1]`.
    pub s: f64,
    /// Colour and opacity per unit step, each in `[0, 1]`.
    pub rgba: [f64; 4],
}

/// A validated piecewise-linear RGBA transfer function.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    points: Vec<ControlPoint>,
}

impl TransferFunction {
    /// Builds a TF from points already validated (sorted, non-empty,
    /// components in `[0, 1]`). Use [`parse_str`] / [`load`] for user input.
    pub fn from_points(points: Vec<ControlPoint>) -> Result<TransferFunction, TfError> {
        parse::validate(&points)?;
        Ok(TransferFunction { points })
    }

    /// The control points.
    pub fn points(&self) -> &[ControlPoint] {
        &self.points
    }

    /// Index of the segment `[p_i, p_{i+1})` holding `s`: the last point
    /// with `p.s <= s` (right-continuous at steps); `None` before the first.
    fn segment(&self, s: f64) -> Option<usize> {
        let i = self.points.partition_point(|p| p.s <= s);
        i.checked_sub(1)
    }

    /// Exact evaluation in f64: constant beyond the ends, the later point
    /// holding at a repeated `s`.
    pub fn eval(&self, s: f64) -> [f64; 4] {
        let pts = &self.points;
        match self.segment(s) {
            None => pts[0].rgba,
            Some(i) if i + 1 >= pts.len() => pts[i].rgba,
            Some(i) => {
                let (a, b) = (&pts[i], &pts[i + 1]);
                // a.s <= s < b.s, so b.s > a.s and the weight is in [0, 1).
                let t = (s - a.s) / (b.s - a.s);
                std::array::from_fn(|c| a.rgba[c] + t * (b.rgba[c] - a.rgba[c]))
            }
        }
    }

    /// Largest opacity over the closed interval `[min(s0,s1), max(s0,s1)]`:
    /// the larger endpoint value or any control point inside. Exact, so a
    /// zero here means every sample in the interval is transparent.
    pub fn max_opacity(&self, s0: f64, s1: f64) -> f64 {
        let (lo, hi) = if s0 <= s1 { (s0, s1) } else { (s1, s0) };
        let mut m = self.eval(lo)[3].max(self.eval(hi)[3]);
        for p in &self.points {
            if p.s >= lo && p.s <= hi {
                m = m.max(p.rgba[3]);
            }
        }
        // A step at `lo` leaves the earlier point's value just left of lo,
        // which is outside the interval, so nothing more to add.
        m
    }
}
