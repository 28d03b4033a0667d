//! The JSON text as ParaView reads it (trailing commas accepted), and its
//! numbers and values for the readers and their messages.

use serde_json::Value;

use super::error::TfError;

/// JSON text as ParaView reads it: trailing commas before `]` or `}` are
/// accepted (ParaView's own ColorMaps.json has one).
pub(super) fn json_of(text: &str) -> Result<Value, TfError> {
    match serde_json::from_str(text) {
        Ok(v) => Ok(v),
        Err(e) => serde_json::from_str(&without_trailing_commas(text)).map_err(|_| TfError::NotJson(e.to_string())),
    }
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

/// A JSON number as f64 (serde_json rejects NaN and overflowing literals
/// as not JSON, so a number here is finite; checked anyway).
pub(super) fn number(v: &Value, list: &'static str, i: usize, component: &'static str) -> Result<f64, TfError> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(TfError::NotFinite { list, index: i + 1, component, value: x }),
        None => Err(TfError::Format(format!("{list} {}: {component} is {}, not a number", i + 1, describe(v)))),
    }
}

/// A short description of a JSON value for messages.
pub(super) fn describe(v: &Value) -> String {
    let text = v.to_string();
    if text.chars().count() > 40 {
        format!("{}...", text.chars().take(40).collect::<String>())
    } else {
        text
    }
}
