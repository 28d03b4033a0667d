//! ParaView's colour-map layout: `RGBPoints`, and `Points` or VolView's
//! `OpacityPoints`, flat lists in data values.

use serde_json::Value;

use super::breaks::Breaks;
use super::error::TfError;
use super::json::{describe, number};
use super::rules::{check_sorted, check_unit};

/// Reads a ParaView colour map's `RGBPoints` and `Points`.
pub(super) fn read_paraview(map: &serde_json::Map<String, Value>) -> Result<(Breaks, Vec<String>), TfError> {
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
