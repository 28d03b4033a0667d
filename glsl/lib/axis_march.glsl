// The axis-view march's parameters and lattice helpers, shared by
// fused.comp (the paper's per-sample path) and fused_tables.comp (the
// CPU's exact tables). The includer declares `uint vol[]` and, for the
// TF functions, `vec4 tf_points[]`.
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
    ivec4 span_cells; // the cells [x, y) to composite, view order (a slab's, or all)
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
    return scaling.z != 0.0 ? scaling.x * x + scaling.y : x;
}

float s_at(int c, int r, int m) {
    return normalise(value_at(strides.w + c * strides.x + r * strides.y + m * strides.z));
}

// Gradient (column, row, depth) of s at lattice point (c, r, m).
vec3 gradient(int c, int r, int m) {
    float here = s_at(c, r, m);
    bool pc = c > 0, nc = c + 1 < geo.x;
    bool pr = r > 0, nr = r + 1 < geo.y;
    bool pm = m > 0, nm = m + 1 < geo.z;
    return vec3(
        gradient_component(pc, pc ? s_at(c - 1, r, m) : 0.0, here, nc, nc ? s_at(c + 1, r, m) : 0.0, spacing.x),
        gradient_component(pr, pr ? s_at(c, r - 1, m) : 0.0, here, nr, nr ? s_at(c, r + 1, m) : 0.0, spacing.y),
        gradient_component(pm, pm ? s_at(c, r, m - 1) : 0.0, here, nm, nm ? s_at(c, r, m + 1) : 0.0, spacing.z));
}

#endif
