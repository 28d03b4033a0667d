//! Reading, validating and writing transfer functions (SPEC 2 and 8).
//!
//! Two file formats load:
//!
//! - SPEC JSON, `{"points": [[s, r, g, b, a], ...]}`, positions in `s`.
//! - ParaView colour-map JSON (one object, or a list of presets of which the
//!   first is taken, or the one named): `RGBPoints` a flat list of
//!   `(x, r, g, b)`, `Points` a flat list of `(x, alpha, midpoint,
//!   sharpness)` (or VolView's `OpacityPoints`, flat `(x, alpha)`), `x` in
//!   data values.
//!
//! ParaView breakpoints are merged exactly: the merged TF has a control
//! point at every `x` of either list, with colour and opacity each
//! evaluated piecewise-linearly from their own list (constant beyond its
//! ends; no `Points` means opacity 1), and a step wherever either list has
//! one. Then `x` is mapped to `s = (x - lo) / (hi - lo)`, and the TF is
//! clipped to `s ∈ [0, 1]` (points outside are replaced by the value at
//! the end they pass), which leaves it unchanged on `[0, 1]`, the only
//! place SPEC 1's clamped `s` can reach.
//!
//! Inverted ramps (`hi < lo`): `s` decreases with `x`, so the merged points
//! are reversed. The result is right-continuous in `s`, as SPEC 2 requires:
//! at a step's exact position the value from the smaller-`x` side holds
//! (that side is the larger-`s` side).
//!
//! Points in messages are counted from 1, as a person reading the file
//! counts them.
//!
//! This file holds the entry points (text, files, the positions' reading);
//! `json` reads the text (ParaView's trailing commas too), `pick` the
//! entries of a file of presets, `spec` and `paraview` the two layouts,
//! `breaks` merges and maps their breakpoints, `rules` checks SPEC 2's
//! rules, and `error` says why a TF was refused.

mod breaks;
mod error;
mod json;
mod paraview;
mod pick;
mod rules;
mod spec;

pub(crate) use breaks::from_data_breaks;
pub use error::TfError;
pub use pick::{load_preset_names, preset_names};
pub use rules::validate;

use std::fmt;
use std::path::Path;

use serde_json::Value;

use super::TransferFunction;
use breaks::Breaks;
use json::json_of;
use paraview::read_paraview;
use pick::pick_preset;
use spec::read_spec;

/// Where a TF file's positions live (conformance cases' `tf_values`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TfValues {
    /// Normalised scalars `s` (SPEC JSON's native reading).
    S,
    /// Data values, mapped to `s` with `lo, hi` (ParaView's native reading).
    Data,
}

impl TfValues {
    /// The native reading of a format: [`TfValues::S`] for SPEC JSON,
    /// [`TfValues::Data`] for ParaView.
    fn native(paraview: bool) -> TfValues {
        if paraview {
            TfValues::Data
        } else {
            TfValues::S
        }
    }
}

impl std::str::FromStr for TfValues {
    type Err = String;

    /// Parses `s` or `data`, the spellings of the conformance suite.
    fn from_str(text: &str) -> Result<TfValues, String> {
        match text {
            "s" => Ok(TfValues::S),
            "data" => Ok(TfValues::Data),
            other => Err(format!("unknown tf_values '{other}': use 's' or 'data'")),
        }
    }
}

impl fmt::Display for TfValues {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TfValues::S => "s",
            TfValues::Data => "data",
        })
    }
}

/// Parses a TF from JSON text in either accepted format (see the module
/// docs), ParaView positions mapped with `lo, hi`. Warnings are dropped;
/// use [`TransferFunction::parse_with_warnings`] to show them.
pub fn parse_str(text: &str, lo: f64, hi: f64) -> Result<TransferFunction, TfError> {
    parse_str_with_warnings(text, lo, hi).map(|(tf, _)| tf)
}

/// Like [`parse_str`], also returning warnings (one line each) about parts
/// of a ParaView file read differently from ParaView: a midpoint other than
/// 0.5, a sharpness other than 0, or a `ColorSpace` other than `RGB`.
pub fn parse_str_with_warnings(text: &str, lo: f64, hi: f64) -> Result<(TransferFunction, Vec<String>), TfError> {
    parse_str_as(text, None, lo, hi)
}

/// Parses with the positions read as `values` (`None`: each format's own,
/// `s` for SPEC JSON and data values for ParaView). [`TfValues::Data`]
/// maps positions with `lo, hi`; [`TfValues::S`] takes them as `s`
/// (a ParaView file's `x` then must already be normalised, though points
/// outside `[0, 1]` are clipped as for data values).
pub fn parse_str_as(
    text: &str,
    values: Option<TfValues>,
    lo: f64,
    hi: f64,
) -> Result<(TransferFunction, Vec<String>), TfError> {
    parse_str_with(text, &TfRead { values, ..TfRead::default() }, lo, hi)
}

/// How to read a TF file: the positions' reading, a preset picked by name
/// from a file of many, and ParaView's rescaling (SPEC 8).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfRead {
    /// Where positions live (`None`: each format's own).
    pub values: Option<TfValues>,
    /// The `Name` of the preset to take from a list of presets (`None`:
    /// the first, or the one object).
    pub name: Option<String>,
    /// Rescale the preset's `x` range onto `[lo, hi]` (`None`: on with a
    /// name, off otherwise).
    pub rescale: Option<bool>,
}

/// Parses a TF as `read` says (see [`TfRead`]); ParaView positions in
/// data values are mapped with `lo, hi`. A preset picked by name is applied
/// as ParaView applies one: rescaled (its colour points' `x` range, and
/// its opacity points' own range, onto `[lo, hi]`), and without `Points`
/// given an opacity ramp from 0 at the first `x` to 1 at the last.
pub fn parse_str_with(text: &str, read: &TfRead, lo: f64, hi: f64) -> Result<(TransferFunction, Vec<String>), TfError> {
    let json = json_of(text)?;
    let entry = pick_preset(&json, read.name.as_deref())?;
    let (mut breaks, paraview, warnings) = read_layout(entry)?;
    let rescale = read.rescale.unwrap_or(read.name.is_some());
    if rescale && !paraview {
        return Err(TfError::Format(
            "rescaling applies to ParaView colour maps (x in data values); SPEC JSON positions are already s".into(),
        ));
    }
    if read.name.is_some() && paraview && breaks.opacity.is_empty() {
        breaks.opacity = breaks.ramp();
    }
    if rescale {
        let tf = TransferFunction::from_points(breaks.rescaled().merge_map(0.0, 1.0))?;
        return Ok((tf, warnings));
    }
    let values = read.values.unwrap_or(TfValues::native(paraview));
    let points = match (values, paraview) {
        // SPEC JSON in `s`: taken as written, so every rule of SPEC 2 (s in
        // [0, 1] too) is checked against the file's own point numbers.
        (TfValues::S, false) => breaks.spec_points(),
        (TfValues::S, true) => breaks.merge_map(0.0, 1.0),
        (TfValues::Data, _) => {
            if !lo.is_finite() || !hi.is_finite() {
                return Err(TfError::BadRange { lo, hi, why: "the bounds must be finite" });
            }
            if lo == hi {
                return Err(TfError::BadRange { lo, hi, why: "lo == hi leaves no range" });
            }
            breaks.merge_map(lo, hi)
        }
    };
    let tf = TransferFunction::from_points(points)?;
    Ok((tf, warnings))
}

/// Loads a TF file (see [`parse_str`]); errors name the path.
pub fn load(path: &Path, lo: f64, hi: f64) -> Result<TransferFunction, TfError> {
    load_with_warnings(path, lo, hi).map(|(tf, _)| tf)
}

/// Loads a TF file with warnings (see [`parse_str_with_warnings`]); errors
/// and warnings name the path.
pub fn load_with_warnings(path: &Path, lo: f64, hi: f64) -> Result<(TransferFunction, Vec<String>), TfError> {
    load_as(path, None, lo, hi)
}

/// Loads a TF file with its positions read as `values` (see
/// [`parse_str_as`]); errors and warnings name the path.
pub fn load_as(
    path: &Path,
    values: Option<TfValues>,
    lo: f64,
    hi: f64,
) -> Result<(TransferFunction, Vec<String>), TfError> {
    let text = crate::input::read_text(path, crate::input::MAX_TEXT).map_err(|e| TfError::Io(e).in_file(path))?;
    let (tf, warnings) = parse_str_as(&text, values, lo, hi).map_err(|e| e.in_file(path))?;
    let warnings = warnings.into_iter().map(|w| format!("{}: {w}", path.display())).collect();
    Ok((tf, warnings))
}

/// Loads a TF file as [`parse_str_with`] reads text; errors and warnings
/// name the path.
pub fn load_with(path: &Path, read: &TfRead, lo: f64, hi: f64) -> Result<(TransferFunction, Vec<String>), TfError> {
    let text = crate::input::read_text(path, crate::input::MAX_TEXT).map_err(|e| TfError::Io(e).in_file(path))?;
    let (tf, warnings) = parse_str_with(&text, read, lo, hi).map_err(|e| e.in_file(path))?;
    let warnings = warnings.into_iter().map(|w| format!("{}: {w}", path.display())).collect();
    Ok((tf, warnings))
}

/// Writes SPEC JSON, one point a line. Rust prints the shortest decimal
/// that reads back to the same f64, so `parse_str` of the text gives the
/// same TF exactly.
pub fn to_json(tf: &TransferFunction) -> String {
    let lines: Vec<String> = tf
        .points()
        .iter()
        .map(|p| format!("  [{}, {}, {}, {}, {}]", p.s, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]))
        .collect();
    format!("{{\"points\": [\n{}\n]}}\n", lines.join(",\n"))
}

// `tf/mod.rs` re-exports only `load`, `parse_str`, `TfError` and `TfValues`;
// these methods make the rest reachable through the public type.
impl TransferFunction {
    /// Parses JSON text in either format with its positions read as
    /// `values` (`None`: each format's own, `s` for SPEC JSON and data
    /// values for ParaView; [`TfValues::Data`] maps them with `lo, hi`),
    /// returning the TF and one-line warnings about ParaView features read
    /// as linear RGB (midpoint, sharpness, `ColorSpace`).
    pub fn parse_with_warnings(
        text: &str,
        values: Option<TfValues>,
        lo: f64,
        hi: f64,
    ) -> Result<(TransferFunction, Vec<String>), TfError> {
        parse_str_as(text, values, lo, hi)
    }

    /// Loads a TF file as [`TransferFunction::parse_with_warnings`] parses
    /// text; errors and warnings name the path.
    pub fn load_with_warnings(
        path: &Path,
        values: Option<TfValues>,
        lo: f64,
        hi: f64,
    ) -> Result<(TransferFunction, Vec<String>), TfError> {
        load_as(path, values, lo, hi)
    }

    /// The TF as SPEC JSON, one point a line; parsing it gives the same TF
    /// exactly (floats print as the shortest decimal that reads back).
    pub fn to_json(&self) -> String {
        to_json(self)
    }
}

/// Reads either layout into breakpoints; `true` for ParaView.
fn read_layout(obj: &Value) -> Result<(Breaks, bool, Vec<String>), TfError> {
    let Value::Object(map) = obj else {
        return Err(TfError::Format(
            "expected a JSON object: {\"points\": [[s, r, g, b, a], ...]} or a ParaView colour map".into(),
        ));
    };
    if let Some(points) = map.get("points") {
        return Ok((read_spec(points)?, false, Vec::new()));
    }
    if map.contains_key("RGBPoints") || map.contains_key("Points") || map.contains_key("OpacityPoints") {
        let (breaks, warnings) = read_paraview(map)?;
        return Ok((breaks, true, warnings));
    }
    if map.contains_key("IndexedColors") {
        return Err(TfError::Format(
            "an indexed (categorical) colour map has no \"RGBPoints\" to render a volume with".into(),
        ));
    }
    Err(TfError::Format("no \"points\" (SPEC JSON) and no \"RGBPoints\" (ParaView colour map)".into()))
}
