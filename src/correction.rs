//! correction (in progress)
