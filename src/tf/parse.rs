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

use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::{ControlPoint, TransferFunction};

/// Why a transfer function was rejected. [`TfError::File`] wraps any other
/// variant with the path it came from; [`TfError::problem`] looks through it.
#[derive(Debug, thiserror::Error)]
pub enum TfError {
    /// The error `source` arose in the file `path`.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong in it.
        source: Box<TfError>,
    },
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// The text is not JSON (serde's message, with line and column).
    #[error("not JSON: {0}")]
    NotJson(String),
    /// Valid JSON, but not a TF in either accepted layout.
    #[error("{0}")]
    Format(String),
    /// No control points at all.
    #[error("no control points")]
    Empty,
    /// A point lies before the one preceding it.
    #[error(
        "{list} {index} ({coord} = {}) is before {list} {prev_index} ({coord} = {}): \
         points must be sorted by {coord}",
        num(*.value),
        num(*.prev_value)
    )]
    Unsorted {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// The position's name: `s` or `x`.
        coord: &'static str,
        /// 1-based index of the offending point.
        index: usize,
        /// Its position.
        value: f64,
        /// 1-based index of the point before it.
        prev_index: usize,
        /// That point's position.
        prev_value: f64,
    },
    /// A component is finite but outside `[0, 1]`.
    #[error("{list} {index}: {component} {} is outside [0, 1]", num(*.value))]
    OutOfRange {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// 1-based index of the point.
        index: usize,
        /// `s`, `red`, `green`, `blue` or `opacity`.
        component: &'static str,
        /// The value.
        value: f64,
    },
    /// A component is NaN or infinite.
    #[error("{list} {index}: {component} is {value}, not a finite number")]
    NotFinite {
        /// `point`, `RGBPoints point` or `Points point`.
        list: &'static str,
        /// 1-based index of the point.
        index: usize,
        /// `s`, `x`, `red`, `green`, `blue` or `opacity`.
        component: &'static str,
        /// The value (NaN or ±inf).
        value: f64,
    },
    /// Data-value positions cannot be mapped to `s` with this `lo, hi`.
    #[error("cannot map data values to s with lo = {lo}, hi = {hi}: {why}")]
    BadRange {
        /// The normalisation's low end.
        lo: f64,
        /// The normalisation's high end.
        hi: f64,
        /// `lo == hi`, or a bound not finite.
        why: &'static str,
    },
}

impl TfError {
    /// The problem itself, without the [`TfError::File`] wrapper.
    pub fn problem(&self) -> &TfError {
        match self {
            TfError::File { source, .. } => source.problem(),
            other => other,
        }
    }

    /// Wraps the error with the file it came from.
    pub fn in_file(self, path: &Path) -> TfError {
        TfError::File { path: path.to_path_buf(), source: Box::new(self) }
    }
}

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

const COMPONENTS: [&str; 5] = ["s", "red", "green", "blue", "opacity"];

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
fn check_unit(list: &'static str, i: usize, component: &'static str, value: f64) -> Result<(), TfError> {
    if !value.is_finite() {
        return Err(TfError::NotFinite { list, index: i + 1, component, value });
    }
    if !(0.0..=1.0).contains(&value) {
        return Err(TfError::OutOfRange { list, index: i + 1, component, value });
    }
    Ok(())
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

/// JSON text as ParaView reads it: trailing commas before `]` or `}` are
/// accepted (ParaView's own ColorMaps.json has one).
fn json_of(text: &str) -> Result<Value, TfError> {
    match serde_json::from_str(text) {
        Ok(v) => Ok(v),
        Err(e) => serde_json::from_str(&without_trailing_commas(text)).map_err(|_| TfError::NotJson(e.to_string())),
    }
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

/// `text` without the commas that stand right before a `]` or `}`
/// (whitespace between), outside strings.
fn without_trailing_commas(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let (mut in_string, mut escaped) = (false, false);
    for (i, &c) in chars.iter().enumerate() {
        if in_string {
            out.push(c);
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        if c == '"' {
            in_string = true;
        } else if c == ',' {
            let next = chars[i + 1..].iter().find(|c| !c.is_whitespace());
            if matches!(next, Some(']') | Some('}')) {
                continue;
            }
        }
        out.push(c);
    }
    out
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

/// The presets of a TF file: each entry's `Name` (`None` where it has
/// none), in file order; one object is a list of one.
pub fn preset_names(text: &str) -> Result<Vec<Option<String>>, TfError> {
    let json = json_of(text)?;
    let entries = match &json {
        Value::Array(list) => list.iter().collect(),
        other => vec![other],
    };
    Ok(entries.into_iter().map(entry_name).collect())
}

/// [`preset_names`] of a file; errors name the path.
pub fn load_preset_names(path: &Path) -> Result<Vec<Option<String>>, TfError> {
    let text = crate::input::read_text(path, crate::input::MAX_TEXT).map_err(|e| TfError::Io(e).in_file(path))?;
    preset_names(&text).map_err(|e| e.in_file(path))
}

/// An entry's `Name`, where it is a string.
fn entry_name(v: &Value) -> Option<String> {
    v.get("Name").and_then(Value::as_str).map(str::to_owned)
}

/// The entry a read takes: the one called `name` (exactly, else the one
/// whose name matches ignoring case), or without a name the first of a
/// list (an object is its own entry).
fn pick_preset<'a>(json: &'a Value, name: Option<&str>) -> Result<&'a Value, TfError> {
    let entries: Vec<&Value> = match json {
        Value::Array(list) => list.iter().collect(),
        other => vec![other],
    };
    let Some(name) = name else {
        return entries.first().copied().ok_or_else(|| TfError::Format("an empty list of presets".into()));
    };
    let names: Vec<Option<String>> = entries.iter().map(|e| entry_name(e)).collect();
    if let Some(i) = names.iter().position(|n| n.as_deref() == Some(name)) {
        return Ok(entries[i]);
    }
    let folded: Vec<usize> =
        (0..names.len()).filter(|&i| names[i].as_deref().is_some_and(|n| n.eq_ignore_ascii_case(name))).collect();
    if let [i] = folded[..] {
        return Ok(entries[i]);
    }
    let wanted = name.to_lowercase();
    let near: Vec<&str> =
        names.iter().flatten().filter(|n| n.to_lowercase().contains(&wanted)).map(String::as_str).take(3).collect();
    let hint = if near.is_empty() {
        String::new()
    } else {
        format!("; did you mean {}?", near.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(", "))
    };
    Err(TfError::Format(format!(
        "no preset named '{name}' among the file's {} presets{hint} (`ocray presets FILE` lists them)",
        entries.len()
    )))
}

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

// `mod.rs` re-exports only `load`, `parse_str`, `TfError` and `TfValues`;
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

/// Breakpoints as read from a file, positions not yet mapped.
struct Breaks {
    /// `(x, [r, g, b])`, sorted by `x`.
    colour: Vec<(f64, [f64; 3])>,
    /// `(x, alpha)`, sorted by `x`; empty means opacity 1 everywhere.
    opacity: Vec<(f64, f64)>,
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

/// Reads SPEC JSON's `points`, checking each point's components (with the
/// file's point numbers) so the later steps only see numbers in `[0, 1]`.
fn read_spec(points: &Value) -> Result<Breaks, TfError> {
    let Value::Array(list) = points else {
        return Err(TfError::Format("\"points\" must be a list of [s, r, g, b, a]".into()));
    };
    if list.is_empty() {
        return Err(TfError::Empty);
    }
    let mut colour = Vec::with_capacity(list.len());
    let mut opacity = Vec::with_capacity(list.len());
    for (i, entry) in list.iter().enumerate() {
        let nums = match entry {
            Value::Array(items) if items.len() == 5 => {
                let mut nums = [0.0; 5];
                for (k, item) in items.iter().enumerate() {
                    nums[k] = number(item, "point", i, COMPONENTS[k])?;
                }
                nums
            }
            _ => {
                return Err(TfError::Format(format!(
                    "point {}: expected 5 numbers [s, r, g, b, a], got {}",
                    i + 1,
                    describe(entry)
                )))
            }
        };
        // s is checked only for finiteness here: in data values it may lie
        // anywhere; validate() checks it in [0, 1] when it is s.
        for (k, &value) in nums.iter().enumerate().skip(1) {
            check_unit("point", i, COMPONENTS[k], value)?;
        }
        colour.push((nums[0], [nums[1], nums[2], nums[3]]));
        opacity.push((nums[0], nums[4]));
    }
    check_sorted("point", "s", colour.iter().map(|c| c.0))?;
    Ok(Breaks { colour, opacity })
}

/// Reads a ParaView colour map's `RGBPoints` and `Points`.
fn read_paraview(map: &serde_json::Map<String, Value>) -> Result<(Breaks, Vec<String>), TfError> {
    let mut warnings = Vec::new();
    if let Some(space) = map.get("ColorSpace") {
        match space.as_str() {
            Some("RGB") => {}
            Some(other) => {
                warnings.push(format!("ColorSpace '{other}' is not RGB: colours are interpolated as linear RGB"))
            }
            None => warnings
                .push(format!("ColorSpace {} is not a name: colours are interpolated as linear RGB", describe(space))),
        }
    }
    let Some(rgb) = map.get("RGBPoints") else {
        return Err(TfError::Format("a ParaView colour map needs \"RGBPoints\"".into()));
    };
    let rgb = flat(rgb, "RGBPoints", "(x, r, g, b)", 4)?;
    if rgb.is_empty() {
        return Err(TfError::Empty);
    }
    let list = "RGBPoints point";
    let mut colour = Vec::with_capacity(rgb.len());
    for (i, q) in rgb.iter().enumerate() {
        for (k, name) in ["red", "green", "blue"].into_iter().enumerate() {
            check_unit(list, i, name, q[k + 1])?;
        }
        colour.push((q[0], [q[1], q[2], q[3]]));
    }
    check_sorted(list, "x", colour.iter().map(|c| c.0))?;

    let mut opacity = Vec::new();
    if let Some(points) = map.get("Points") {
        let pts = flat(points, "Points", "(x, alpha, midpoint, sharpness)", 4)?;
        let list = "Points point";
        let mut odd = Vec::new();
        for (i, q) in pts.iter().enumerate() {
            check_unit(list, i, "opacity", q[1])?;
            if q[2] != 0.5 || q[3] != 0.0 {
                odd.push(i + 1);
            }
            opacity.push((q[0], q[1]));
        }
        check_sorted(list, "x", opacity.iter().map(|c| c.0))?;
        if !odd.is_empty() {
            warnings.push(format!(
                "Points {} {}: a midpoint other than 0.5 or a sharpness other than 0 is read as \
                 linear interpolation",
                if odd.len() == 1 { "point" } else { "points" },
                odd.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")
            ));
        }
        // An empty `Points` list is as good as none: opacity 1.
    }
    // VolView's presets: `OpacityPoints`, flat (x, alpha) pairs.
    if let Some(points) = map.get("OpacityPoints") {
        if map.contains_key("Points") {
            return Err(TfError::Format("both \"Points\" and \"OpacityPoints\": give one opacity list".into()));
        }
        let pts = flat(points, "OpacityPoints", "(x, alpha)", 2)?;
        let list = "OpacityPoints point";
        for (i, q) in pts.iter().enumerate() {
            check_unit(list, i, "opacity", q[1])?;
            opacity.push((q[0], q[1]));
        }
        check_sorted(list, "x", opacity.iter().map(|c| c.0))?;
    }
    Ok((Breaks { colour, opacity }, warnings))
}

/// A flat list of numbers in groups of `width`.
fn flat(v: &Value, key: &str, shape: &str, width: usize) -> Result<Vec<[f64; 4]>, TfError> {
    let Value::Array(items) = v else {
        return Err(TfError::Format(format!("\"{key}\" must be a flat list of {shape}")));
    };
    if items.len() % width != 0 {
        return Err(TfError::Format(format!(
            "\"{key}\" holds {} numbers, not a multiple of {width} {shape}",
            items.len()
        )));
    }
    let names =
        if key == "RGBPoints" { ["x", "red", "green", "blue"] } else { ["x", "opacity", "midpoint", "sharpness"] };
    let list = match key {
        "RGBPoints" => "RGBPoints point",
        "OpacityPoints" => "OpacityPoints point",
        _ => "Points point",
    };
    items
        .chunks(width)
        .enumerate()
        .map(|(i, chunk)| {
            let mut q = [0.0; 4];
            for (k, item) in chunk.iter().enumerate() {
                q[k] = number(item, list, i, names[k])?;
            }
            Ok(q)
        })
        .collect()
}

/// A JSON number as f64 (serde_json rejects NaN and overflowing literals
/// as not JSON, so a number here is finite; checked anyway).
fn number(v: &Value, list: &'static str, i: usize, component: &'static str) -> Result<f64, TfError> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(TfError::NotFinite { list, index: i + 1, component, value: x }),
        None => Err(TfError::Format(format!("{list} {}: {component} is {}, not a number", i + 1, describe(v)))),
    }
}

/// A short description of a JSON value for messages.
fn describe(v: &Value) -> String {
    let text = v.to_string();
    if text.chars().count() > 40 {
        format!("{}...", text.chars().take(40).collect::<String>())
    } else {
        text
    }
}

/// Positions must not decrease (equal = a step).
fn check_sorted(list: &'static str, coord: &'static str, xs: impl Iterator<Item = f64>) -> Result<(), TfError> {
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
    fn ramp(&self) -> Vec<(f64, f64)> {
        match (self.colour.first(), self.colour.last()) {
            (Some(a), Some(b)) if b.0 > a.0 => vec![(a.0, 0.0), (b.0, 1.0)],
            _ => vec![],
        }
    }

    /// Each list's `x` range mapped onto `[0, 1]` (colour and opacity by
    /// their own ranges, as ParaView rescales its colour and opacity
    /// functions each to the data range); a list whose points share one
    /// `x` is put at 0 (a constant).
    fn rescaled(&self) -> Breaks {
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
    fn spec_points(&self) -> Vec<ControlPoint> {
        self.colour
            .iter()
            .zip(&self.opacity)
            .map(|(c, a)| ControlPoint { s: c.0, rgba: [c.1[0], c.1[1], c.1[2], a.1] })
            .collect()
    }

    /// Merges colour and opacity breakpoints, maps `x` to `s` with
    /// `lo, hi` (`lo != hi`) and clips to `s ∈ [0, 1]`.
    fn merge_map(&self, lo: f64, hi: f64) -> Vec<ControlPoint> {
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

/// A number for an error line: plain where that is short, else in
/// scientific notation (`-1e-300` rather than 300 digits).
pub(crate) fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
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
