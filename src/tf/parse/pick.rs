//! The entries of a file of presets: their names, and the one a read takes.

use std::path::Path;

use serde_json::Value;

use super::error::TfError;
use super::json::json_of;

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
pub(super) fn pick_preset<'a>(json: &'a Value, name: Option<&str>) -> Result<&'a Value, TfError> {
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
