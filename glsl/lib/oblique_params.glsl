// The oblique shaders' frame parameters (std140; written by
// `frame::oblique_params` in src/gpu/frame.rs). The includer defines
// OBLIQUE_PARAMS_BINDING.
#ifndef OCRAY_OBLIQUE_PARAMS_GLSL
#define OCRAY_OBLIQUE_PARAMS_GLSL
#include "lib/math.glsl"

layout(std140, set = 0, binding = OBLIQUE_PARAMS_BINDING) uniform Params {
    ivec4 dims;     // lattice X, Y, Z, dtype (0 u8, 1 u16, 2 i16, 3 f32)
    ivec4 axes;     // principal axis a, slice axes u and v (0 x, 1 y, 2 z), slices n_a
    ivec4 region;   // x, y, width, height
    ivec4 mode;     // N, correction, shading, ert
    vec4 norm;      // lo, 1/(hi-lo), step (1 when hi == lo), tf point count
    vec4 scaling;   // slope, inter, scaled (1/0), skipping (1/0)
    vec4 phong;     // ka, kd, ks, shininess
    vec4 spacing;   // x, y, z spacing, cell length L
    vec4 light;     // unit view direction d (x, y, z), unused
    ivec4 layout_;  // words per ring slot (slice pipeline), viewer looks along +a (1/0), unused, unused
    dvec4 steps;    // (u, v) per image column, (u, v) per image row
    // The part the volume buffer holds (a slab of sort-last rendering, or
    // the whole lattice): the cells [x, y) to march (oblique: view order;
    // per-ray: lattice cells, between planes c and c + 1), the lattice
    // plane along a that is the buffer's first, the buffer's planes along a.
    ivec4 part;
};

// Normalised, clamped scalar of a value (SPEC 1).
float normalise(float v) {
    if (norm.z != 0.0) {
        return v > norm.x ? 1.0 : 0.0;
    }
    return clamp((v - norm.x) * norm.y, 0.0, 1.0);
}

// A stored value with the NIfTI slope and intercept applied.
float scaled(float x) {
    return apply_scaling(scaling, x);
}

// Lattice plane of view-order slice k (0 nearest the viewer).
int plane_of(int k) {
    return layout_.y != 0 ? k : axes.w - 1 - k;
}

// The volume buffer's plane of lattice plane m (a slab holds planes
// part.z .. part.z + part.w - 1).
int local_plane(int m) {
    return m - part.z;
}

#endif
