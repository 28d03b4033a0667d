//! SPEC JSON's layout: `{"points": [[s, r, g, b, a], ...]}`.

use serde_json::Value;

use super::breaks::Breaks;
use super::error::TfError;
use super::json::{describe, number};
use super::rules::{check_sorted, check_unit, COMPONENTS};

/// Reads SPEC JSON's `points`, checking each point's components (with the
/// file's point numbers) so the later steps only see numbers in `[0, 1]`.
pub(super) fn read_spec(points: &Value) -> Result<Breaks, TfError> {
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
