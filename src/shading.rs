//! shading (in progress)
