//! What the formats with detached data share (NRRD `data file`,
//! MetaImage `ElementDataFile`): resolving data file names against the
//! header, the external-data rule, the `LIST` and printf-style multi-file
//! forms, and stitching the files' voxels together.

use super::io::{LoadError, LoadOptions, Select};
use super::Voxels;
use std::path::{Path, PathBuf};

/// Most data files a header may name (one per slice of a big volume is
/// a few thousand; more is a corrupt or hostile header).
const MAX_FILES: usize = 1 << 20;

/// A data file name resolved against the header's folder (absolute names
/// stay as they are).
pub(super) fn resolve(header: &Path, name: &str) -> PathBuf {
    let p = Path::new(name);
    let dir = header.parent().unwrap_or(Path::new(""));
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        dir.join(p)
    }
}

/// True when `data` (resolved, links followed) lies in the folder of
/// `header` or below it.
fn inside_folder_of(header: &Path, data: &Path) -> bool {
    let dir = header.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (dir.canonicalize(), data.canonicalize()) {
        (Ok(d), Ok(f)) => f.starts_with(d),
        // A missing data file is reported when it is opened.
        (Ok(_), Err(_)) => true,
        _ => false,
    }
}

/// Refuses a data file outside the header's folder unless the user allowed
/// it (`--allow-external-data`): a header from an untrusted upload must not
/// pull in any file of the machine.
pub(super) fn check_external(header: &Path, data: &Path, opts: &LoadOptions) -> Result<(), LoadError> {
    if opts.allow_external_data || inside_folder_of(header, data) {
        return Ok(());
    }
    Err(LoadError::new(
        header,
        format!("data file {} lies outside the header's folder; --allow-external-data reads it anyway", data.display()),
    ))
}

/// Expands the formatted multi-file form `pattern min max step`: one name
/// per index, `pattern` holding exactly one printf integer conversion
/// (`%d`, `%03d`, `%5i`; `%%` is a literal percent).
pub(super) fn expand_pattern(pattern: &str, min: i64, max: i64, step: i64) -> Result<Vec<String>, String> {
    let bad = |why: &str| format!("bad data file pattern '{pattern} {min} {max} {step}': {why}");
    let span = max.checked_sub(min).ok_or_else(|| bad("too many files"))?;
    if step == 0 || span.signum() * step.signum() < 0 {
        return Err(bad("the step must be non-zero and go from min towards max"));
    }
    let count = span / step + 1;
    if count as u64 > MAX_FILES as u64 {
        return Err(bad("too many files"));
    }
    // Split the pattern around its one conversion.
    let (mut prefix, mut suffix, mut spec) = (String::new(), String::new(), None);
    let mut chars = pattern.chars().peekable();
    while let Some(c) = chars.next() {
        let out = if spec.is_some() { &mut suffix } else { &mut prefix };
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        if spec.is_some() {
            return Err(bad("more than one % conversion"));
        }
        let mut flags = String::new();
        while let Some(&d) = chars.peek().filter(|d| d.is_ascii_digit()) {
            flags.push(d);
            chars.next();
        }
        match chars.next() {
            Some('d' | 'i' | 'u') => {}
            _ => return Err(bad("only %d-style integer conversions are supported")),
        }
        let zero = flags.starts_with('0');
        let width: usize = flags.parse().unwrap_or(0);
        spec = Some((zero, width));
    }
    let Some((zero, width)) = spec else {
        return Err(bad("no % conversion for the file number"));
    };
    Ok((0..count)
        .map(|i| {
            let n = min + i * step;
            let num = if zero { format!("{n:0width$}") } else { format!("{n:width$}") };
            format!("{prefix}{num}{suffix}")
        })
        .collect())
}

/// Checks a header's file list against the files the layout needs.
pub(super) fn check_count(names: &[String], needed: usize) -> Result<(), String> {
    if names.len() != needed {
        return Err(format!("the data file list names {} files, the sizes need {needed}", names.len()));
    }
    Ok(())
}

/// Reads `files` one after another, each holding `per_file` voxels (read by
/// `read_one` with its part of `sel`), into one array of the voxels `sel`
/// selects; a file holding none of them is not opened. Errors name the
/// file they are in.
pub(super) fn read_parts(
    files: &[PathBuf],
    per_file: usize,
    sel: Select,
    mut read_one: impl FnMut(&Path, Select) -> Result<Voxels, String>,
) -> Result<Voxels, String> {
    let mut acc: Option<Voxels> = None;
    let total = sel.count(per_file.saturating_mul(files.len()));
    for (k, f) in files.iter().enumerate() {
        let part = sel.starting_at(k * per_file);
        if part.count(per_file) == 0 {
            continue;
        }
        let voxels = read_one(f, part).map_err(|m| format!("data file {}: {m}", f.display()))?;
        match &mut acc {
            None => acc = Some(with_capacity(voxels, total)?),
            Some(a) => append(a, voxels),
        }
    }
    acc.ok_or_else(|| "no data files".to_string())
}

/// `v` with room reserved for `total` voxels (so appending the other
/// files never reallocates).
fn with_capacity(mut v: Voxels, total: usize) -> Result<Voxels, String> {
    fn grow<T>(v: &mut Vec<T>, total: usize) -> Result<(), String> {
        v.try_reserve_exact(total.saturating_sub(v.len())).map_err(|e| format!("cannot reserve {total} voxels: {e}"))
    }
    match &mut v {
        Voxels::U8(a) => grow(a, total)?,
        Voxels::U16(a) => grow(a, total)?,
        Voxels::I16(a) => grow(a, total)?,
        Voxels::F32(a) => grow(a, total)?,
    }
    Ok(v)
}

/// Appends `part` (read with the same type) to `acc`.
fn append(acc: &mut Voxels, part: Voxels) {
    match (acc, part) {
        (Voxels::U8(a), Voxels::U8(b)) => a.extend(b),
        (Voxels::U16(a), Voxels::U16(b)) => a.extend(b),
        (Voxels::I16(a), Voxels::I16(b)) => a.extend(b),
        (Voxels::F32(a), Voxels::F32(b)) => a.extend(b),
        // Every part is read with the one type of the header.
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns() {
        assert_eq!(expand_pattern("s%03d.raw", 0, 2, 1).unwrap_or_default(), ["s000.raw", "s001.raw", "s002.raw"]);
        assert_eq!(expand_pattern("a%d_%%.r", 5, 1, -2).unwrap_or_default(), ["a5_%.r", "a3_%.r", "a1_%.r"]);
        assert!(expand_pattern("plain.raw", 0, 2, 1).is_err());
        assert!(expand_pattern("s%d%d", 0, 2, 1).is_err());
        assert!(expand_pattern("s%d", 0, 2, -1).is_err());
        assert!(expand_pattern("s%s", 0, 2, 1).is_err());
        assert!(expand_pattern("s%d", i64::MIN, i64::MAX, 1).is_err());
    }
}
