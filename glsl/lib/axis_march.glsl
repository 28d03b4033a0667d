// The axis-view march's parameters and lattice helpers, shared by
// fused.comp (the paper's per-sample path) and fused_tables.comp (the
// CPU's exact tables) and glsl/gradient_volume.comp. The includer declares
// `uint vol[]` and, for the TF functions, `vec4 tf_points[]`; a march
// reading the gradient volume (`view_gradient`) defines GRADIENT_VOLUME and
// declares `float gx[], gy[], gz[]`.
#ifndef OCRAY_AXIS_MARCH_GLSL
#define OCRAY_AXIS_MARCH_GLSL

layout(std140, set = 0, binding = 3) uniform Params {
    ivec4 geo;      // image width, height, depth (slices), dtype (0 u8, 1 u16, 2 i16, 3 f32)
    ivec4 strides;  // column, row, depth strides (voxels), origin
    ivec4 region;   // x, y, width, height
    ivec4 mode;     // N, correction, shading, ert
    vec4 norm;      // lo, 1/(hi-lo), step (1 when hi == lo), tf point count
    vec4 scaling;   // slope, inter, scaled (1/0), skipping (1/0)
    vec4 phong;     // ka, kd, ks, shininess
    vec4 spacing;   // column, row, depth spacing
    ivec4 span_cells; // the cells [x, y) to composite, view order (a slab's, or all);
                      // z: the view's gradient components (`view_gradient`)
};

#include "lib/tf_buffer.glsl"
#include "lib/tf.glsl"
#include "lib/correction.glsl"
#include "lib/shading.glsl"
#include "lib/volume.glsl"

// Normalised, clamped scalar of a value (SPEC 1).
float normalise(float v) {
    if (norm.z != 0.0) {
        return v > norm.x ? 1.0 : 0.0;
    }
    return clamp((v - norm.x) * norm.y, 0.0, 1.0);
}

float value_at(int i) {
    float x = voxel(i, geo.w);
    return apply_scaling(scaling, x);
}

float s_at(int c, int r, int m) {
    return normalise(value_at(strides.w + c * strides.x + r * strides.y + m * strides.z));
}

// Gradient (column, row, depth) of s at lattice point (c, r, m), given s
// at depths m - 1, m and m + 1 of the same ray (the march keeps them as
// it moves on, so a cell fetches five values for its exit gradient, not
// seven; unused where the neighbour does not exist).
vec3 gradient_along(int c, int r, int m, float before, float here, float after) {
    bool pc = c > 0, nc = c + 1 < geo.x;
    bool pr = r > 0, nr = r + 1 < geo.y;
    bool pm = m > 0, nm = m + 1 < geo.z;
    return vec3(
        gradient_component(pc, pc ? s_at(c - 1, r, m) : 0.0, here, nc, nc ? s_at(c + 1, r, m) : 0.0, spacing.x),
        gradient_component(pr, pr ? s_at(c, r - 1, m) : 0.0, here, nr, nr ? s_at(c, r + 1, m) : 0.0, spacing.y),
        gradient_component(pm, before, here, nm, after, spacing.z));
}

// s at depth m of the ray (c, r), 0 outside the lattice.
float s_depth(int c, int r, int m) {
    return m >= 0 && m < geo.z ? s_at(c, r, m) : 0.0;
}

// The gradients of cell m's entry face (g0: kept from the cell before
// unless `fresh`) and exit face (g1), with s at depths m and m + 1 of the
// ray (s_m, s_m1) carried from cell to cell.
void face_gradients(int c, int r, int m, bool fresh, inout vec3 g0, out vec3 g1, inout float s_m, inout float s_m1) {
    if (fresh) {
        s_m = s_at(c, r, m);
        s_m1 = s_at(c, r, m + 1);
        g0 = gradient_along(c, r, m, s_depth(c, r, m - 1), s_m, s_m1);
    }
    float s_m2 = s_depth(c, r, m + 2);
    g1 = gradient_along(c, r, m + 1, s_m, s_m1, s_m2);
    s_m = s_m1;
    s_m1 = s_m2;
}

#ifdef GRADIENT_VOLUME
// The gradient at lattice point i in the view's (column, row, depth)
// components from the gradient volume's lattice ones: span_cells.z holds,
// per view component k, the lattice axis (bits 2k, 2k + 1) and whether the
// view runs against it (bit 6 + k). Against the axis, every difference
// `gradient_along` takes is the lattice one's with its operands swapped,
// and so exactly its negation (round to nearest is symmetric): the same
// bits as `face_gradients`.
vec3 view_gradient(int i) {
    vec3 l = vec3(gx[i], gy[i], gz[i]);
    int map = span_cells.z;
    vec3 g;
    for (int k = 0; k < 3; k++) {
        float v = l[(map >> (2 * k)) & 3];
        g[k] = ((map >> (6 + k)) & 1) != 0 ? -v : v;
    }
    return g;
}
#endif

#endif
