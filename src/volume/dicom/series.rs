//! Finding a series' files: the folder walk (DICOMDIR files skipped), a
//! DICOMDIR given as the input, and the choice of one series of several.

use super::header::{read_header, Header};
use super::open::sniff;
use crate::volume::io::{LoadError, LoadOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Deepest folder nesting scanned (DICOMDIR trees are a few levels deep).
const MAX_DEPTH: usize = 16;

/// The headers of the series in a folder tree (`opts.series` picks one of
/// several).
pub(super) fn folder_series(dir: &Path, opts: &LoadOptions) -> Result<Vec<Header>, LoadError> {
    let files = folder_files(dir)?;
    if files.is_empty() {
        return Err(LoadError::new(dir, "is a folder with no DICOM files (none has 'DICM' or a DICOM header)"));
    }
    let headers = files.iter().map(|f| read_header(f)).collect::<Result<Vec<_>, _>>()?;
    pick_series(dir, headers, opts)
}

/// The header of one DICOM file, or for a DICOMDIR (which names no pixels
/// itself) those of the folder it indexes; and the path errors name.
pub(super) fn file_series(path: &Path, opts: &LoadOptions) -> Result<(PathBuf, Vec<Header>), LoadError> {
    if let Some(dir) = dicomdir_folder(path) {
        return Ok((dir.to_path_buf(), folder_series(dir, opts)?));
    }
    let header = read_header(path)?;
    Ok((path.to_path_buf(), pick_series(path, vec![header], opts)?))
}

/// The DICOM files of a folder tree (DICOMDIR files left out), sorted:
/// every one has its header read, whichever series is loaded.
pub(super) fn folder_files(dir: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let mut files = Vec::new();
    scan(dir, 0, &mut files)?;
    files.sort();
    Ok(files)
}

/// The folder a DICOMDIR indexes, for a path named DICOMDIR.
pub(super) fn dicomdir_folder(path: &Path) -> Option<&Path> {
    path.file_name()
        .is_some_and(|n| n.eq_ignore_ascii_case("DICOMDIR"))
        .then(|| path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")))
}

/// Collects the DICOM files under `dir` (symbolic links to folders are not
/// followed, so a cycle cannot loop).
fn scan(dir: &Path, depth: usize, files: &mut Vec<PathBuf>) -> Result<(), LoadError> {
    if depth > MAX_DEPTH {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
    for entry in entries {
        let entry = entry.map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            scan(&path, depth + 1, files)?;
        } else if path.file_name().is_some_and(|n| n.eq_ignore_ascii_case("DICOMDIR")) {
            continue;
        } else if path.is_file() && sniff(&path).is_some() {
            files.push(path);
        }
    }
    Ok(())
}

/// Groups the headers by series and keeps the one asked for (or the only one).
fn pick_series(path: &Path, headers: Vec<Header>, opts: &LoadOptions) -> Result<Vec<Header>, LoadError> {
    let mut by_series: BTreeMap<String, Vec<Header>> = BTreeMap::new();
    for h in headers {
        by_series.entry(h.series.clone()).or_default().push(h);
    }
    let list = |m: &BTreeMap<String, Vec<Header>>| {
        m.iter()
            .map(|(uid, hs)| {
                let n: usize = hs.iter().map(|h| h.frames).sum();
                let uid = if uid.is_empty() { "(none)" } else { uid.as_str() };
                match hs[0].description.as_str() {
                    "" => format!("{uid} ({n} slices)"),
                    d => format!("{uid} ({d:?}, {n} slices)"),
                }
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    match &opts.series {
        Some(uid) => match by_series.remove(uid.trim()) {
            Some(hs) => Ok(hs),
            None => Err(LoadError::new(path, format!("has no series {uid}; it holds: {}", list(&by_series)))),
        },
        None if by_series.len() > 1 => Err(LoadError::new(
            path,
            format!("holds {} series; choose one with --series UID: {}", by_series.len(), list(&by_series)),
        )),
        None => Ok(by_series.into_values().next().unwrap_or_default()),
    }
}
