//! Batch manifests: parsing, list expansion, templates and the command
//! lines they give (with `render`'s option kinds). Parsed from memory.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ocray::manifest::{parse, JobCommand, Options, Takes, MAX_JOBS};
use std::path::Path;

struct RenderOptions;

impl Options for RenderOptions {
    fn lookup(&self, _: JobCommand, key: &str) -> Option<(String, Takes)> {
        let long = if key == "N" { "oversample" } else { key };
        let takes = match long {
            "rgba" | "validate" | "no-pipeline-cache" | "allow-external-data" => Takes::Flag,
            "dims" | "spacing" => Takes::Many,
            "oversample" | "correction" | "shading" | "ert" | "skipping" | "view" | "view-dir" | "azimuth"
            | "elevation" | "up" | "size" | "pixel-spacing" | "opacity-unit-distance" | "background" | "lo" | "hi"
            | "tf" | "tf-preset" | "backend" | "gpu-mode" | "threads" | "dtype" | "scale" => Takes::One,
            _ => return None,
        };
        Some((long.to_string(), takes))
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(jobs) = parse(text, Path::new("base"), &RenderOptions) {
        assert!(!jobs.is_empty() && jobs.len() <= MAX_JOBS);
        for (i, j) in jobs.iter().enumerate() {
            assert_eq!(j.index, i);
            assert!(!j.outputs.is_empty());
        }
    }
});
