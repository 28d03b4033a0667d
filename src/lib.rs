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
