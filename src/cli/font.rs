//! A tiny bitmap font (being written).
