//! (filled in by the image I/O work)
