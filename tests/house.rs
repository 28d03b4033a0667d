//! The repository's own rules, checked so that they stay true: the
//! documents' sizes and links, the figure tables generated from the result
//! files, no source file of several concerns, and which module may know
//! which.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lines(path: &str) -> usize {
    fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}")).lines().count()
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_readmes_stay_short() {
    assert!(lines("README.md") <= 300, "README.md has {} lines (at most 300)", lines("README.md"));
    assert!(lines("bench/README.md") <= 200, "bench/README.md has {} lines (at most 200)", lines("bench/README.md"));
}

#[test]
fn every_relative_link_of_the_documents_resolves() {
    let mut docs = vec![root().join("README.md"), root().join("bench/README.md")];
    for entry in fs::read_dir(root().join("docs")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "md") {
            docs.push(p);
        }
    }
    let mut broken = vec![];
    for doc in &docs {
        let text = fs::read_to_string(doc).unwrap();
        // Markdown links and images: `](target)`.
        for part in text.split("](").skip(1) {
            let Some(end) = part.find(')') else { continue };
            let target = part[..end].split('#').next().unwrap_or("").trim();
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            // `../shared/` lies beside the checkout, not in it.
            if target.starts_with("../shared") || target.starts_with("../../shared") {
                continue;
            }
            let path = doc.parent().unwrap().join(target);
            if !path.exists() {
                broken.push(format!("{}: {target}", doc.strip_prefix(root()).unwrap().display()));
            }
        }
    }
    assert!(broken.is_empty(), "links to nothing: {broken:?}");
}

#[test]
fn the_figure_tables_are_the_result_files_own() {
    let out = Command::new("python3")
        .arg(root().join("bench/tables.py"))
        .arg("--check")
        .current_dir(root())
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "docs/performance.md is stale (run `python3 bench/tables.py`): {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn no_source_file_passes_800_lines() {
    let mut files = vec![];
    rust_files(&root().join("src"), &mut files);
    assert!(files.len() > 50, "found only {} source files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = fs::read_to_string(f).unwrap().lines().count();
            (n > 800).then(|| format!("{} ({n})", f.strip_prefix(root()).unwrap().display()))
        })
        .collect();
    assert!(long.is_empty(), "split these: {long:?}");
}

/// `dir` never names `what` (outside comments).
fn never_names(dir: &str, what: &[&str]) -> Vec<String> {
    let mut files = vec![];
    rust_files(&root().join(dir), &mut files);
    let mut found = vec![];
    for f in files {
        for (i, line) in fs::read_to_string(&f).unwrap().lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for w in what {
                if code.contains(w) {
                    found.push(format!("{}:{}: {w}", f.strip_prefix(root()).unwrap().display(), i + 1));
                }
            }
        }
    }
    found
}

#[test]
fn modules_know_only_what_they_build_on() {
    let mut bad = never_names("src/gpu", &["crate::cpu"]);
    bad.extend(never_names("src/render", &["crate::gpu", "crate::cpu", "crate::cluster"]));
    bad.extend(never_names("src/tf", &["crate::render", "crate::volume", "crate::cpu", "crate::gpu"]));
    bad.extend(never_names("src/tables", &["crate::cpu", "crate::gpu"]));
    bad.extend(never_names(
        "src/correction",
        &["crate::render", "crate::volume", "crate::tf", "crate::tables", "crate::cpu", "crate::gpu"],
    ));
    assert!(bad.is_empty(), "layering broken: {bad:?}");
}
