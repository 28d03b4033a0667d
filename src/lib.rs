//! ocray: a headless volume ray caster with exact opacity correction.
//!
//! The maths (`correction`, `shading`, `tf`) are pure functions shared by
//! every backend; `render` holds the backend interface and view set-up;
//! `cpu` is the multi-threaded reference renderer; `gpu` the Vulkan backend.
#![deny(missing_docs)]

pub mod backends;
#[cfg(feature = "mpi")]
pub mod cluster;
pub mod conformance;
pub mod correction;
pub mod cpu;
pub mod gpu;
pub mod image;
pub mod image_io;
pub mod input;
pub mod manifest;
pub mod options;
pub mod profile;
pub mod reference;
pub mod render;
pub mod shading;
pub mod tables;
pub mod tf;
pub mod view;
pub mod volume;

/// Longest message [`one_line`] keeps, in characters.
const MAX_LINE: usize = 1000;

/// A message as one printable line: control characters (a newline in a
/// file name, raw header bytes) escaped, at most 1000 characters. The CLI's
/// errors and the viewer's `{"error": ...}` answers are such lines.
pub fn one_line(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len().min(MAX_LINE + 16));
    for (n, c) in msg.chars().enumerate() {
        if n == MAX_LINE {
            out.push_str("… (cut)");
            break;
        }
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\x{:02x}", c as u32)),
            c => out.push(c),
        }
    }
    out
}
