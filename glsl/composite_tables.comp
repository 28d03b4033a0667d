#version 450
// Slice pipeline, step 3 of a cell with the CPU's exact tables (integer
// volumes, axis views; lib/exact_cell.glsl, the same tables and maths as
// glsl/fused_tables.comp): the cell's two stored face values give every
// sample by its q-table numerator, so no intermediate slices are needed;
// the transparent runs test the cell, unshaded cells of 8-bit ranges
// composite in one lookup. Composites into the accumulation buffer (I, T).
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
layout(constant_id = 3) const int SPEC_PAIRS = 0;   // 1: CTF factor from the pair table
layout(constant_id = 4) const int SPEC_CELLS = 0;   // 1: pre-composited cells (unshaded)
layout(constant_id = 5) const int SPEC_RUNS = 0;    // 1: transparent runs (skipping)
#define MAX_N SPEC_N
// The work group's shape (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;
#define SLICE_TABLES
#include "lib/slice_params.glsl"

layout(std430, set = 0, binding = 2) readonly buffer Grad { vec4 grad[]; };
layout(std430, set = 0, binding = 3) buffer Accum { vec4 accum[]; }; // (I_r, I_g, I_b, T)
layout(std430, set = 0, binding = 4) readonly buffer QTable { vec4 qtab[]; };
layout(std430, set = 0, binding = 5) readonly buffer Runs { int runs[]; };
layout(std430, set = 0, binding = 6) readonly buffer Pairs { float pairs[]; };
layout(std430, set = 0, binding = 7) readonly buffer Cells { vec4 cells[]; };

#include "lib/exact_cell.glsl"

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    uint px = gid.y * uint(region.z) + gid.x;
    uint plane = uint(region.z * region.w);
    vec4 acc = accum[px];
    float T = acc.w;
    float thr = mode.w != 0 ? 1e-4 : 0.0;
    if (T < thr) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    int smin = tab.x, span = tab.y;
    int v0 = slice_stored(slots.y, c, r) - smin;
    int v1 = slice_stored(slots.z, c, r) - smin;
    if (SPEC_RUNS != 0 && exact_empty(v0, v1, smin)) {
        return;
    }
    vec3 I = acc.rgb;
    if (SPEC_CELLS != 0 && exact_whole_cell(v0, v1, span, thr, I, T)) {
        accum[px] = vec4(I, T);
        return;
    }
    const bool shading = SPEC_SHADING != 0;
    vec3 g0 = vec3(0.0), g1 = vec3(0.0);
    if (shading) {
        g0 = grad[uint(cell.z) * plane + px].xyz;
        g1 = grad[uint(1 - cell.z) * plane + px].xyz;
    }
    exact_samples(SPEC_N, SPEC_MODE, shading, SPEC_PAIRS != 0, v0, v1, span, g0, g1, phong, thr, I, T);
    accum[px] = vec4(I, T);
}
