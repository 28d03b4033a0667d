#version 450
// Slice pipeline with the CPU's exact tables (integer volumes, axis views;
// lib/exact_cell.glsl, the same tables and maths as glsl/fused_tables.comp):
// one dispatch composites a whole batch of cells, every slice of which the
// ring already holds, into the accumulation buffer (I, T). The cell's two
// stored face values give every sample by its q-table numerator, so there
// are no intermediate slices; the transparent runs test the cell, unshaded
// cells of 8-bit ranges composite in one lookup; the face gradients are
// taken from the ring's slices as the fused march takes them from the
// volume (so the images are the fused path's bit for bit), for the cells
// that are shaded only.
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

layout(std430, set = 0, binding = 2) buffer Accum { vec4 accum[]; }; // (I_r, I_g, I_b, T)
layout(std430, set = 0, binding = 3) readonly buffer QTable { vec4 qtab[]; };
layout(std430, set = 0, binding = 4) readonly buffer Runs { int runs[]; };
layout(std430, set = 0, binding = 5) readonly buffer Pairs { float pairs[]; };
layout(std430, set = 0, binding = 6) readonly buffer Cells { vec4 cells[]; };

#include "lib/exact_cell.glsl"
#include "lib/slice_gradient.glsl"

// Push constants: slots.x the ring slot of the batch's first cell's near
// face, slots.y the ring's slots; cell.x, cell.y the batch's cells [x, y).
// The slot after `slot` (no integer division: it costs a scalar loop per
// lane on a CPU device).
int next_slot(int slot) {
    return slot + 1 == slots.y ? 0 : slot + 1;
}

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    uint px = gid.y * uint(region.z) + gid.x;
    vec4 acc = accum[px];
    float T = acc.w;
    float thr = mode.w != 0 ? 1e-4 : 0.0;
    if (T < thr) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    int smin = tab.x, span = tab.y;
    const bool shading = SPEC_SHADING != 0;
    vec3 I = acc.rgb;
    // Ring slots of slices k and k + 1.
    int sk = slots.x, sk1 = next_slot(slots.x);
    int v0 = slice_stored(sk, c, r) - smin;
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    // With g0: s at slices k and k + 1 of this ray.
    float s_k = 0.0, s_k1 = 0.0;
    for (int k = cell.x; k < cell.y; k++, sk = sk1, sk1 = next_slot(sk1)) {
        int v1 = slice_stored(sk1, c, r) - smin;
        if (T < thr) {
            break;
        }
        if (SPEC_RUNS != 0 && exact_empty(v0, v1, smin)) {
            v0 = v1;
            have_g0 = false;
            continue;
        }
        if (SPEC_CELLS != 0 && exact_whole_cell(v0, v1, span, thr, I, T)) {
            v0 = v1;
            continue;
        }
        vec3 g1 = vec3(0.0);
        if (shading) {
            if (!have_g0) {
                s_k = slice_s(sk, c, r);
                s_k1 = slice_s(sk1, c, r);
                float before = k > 0 ? slice_s(sk == 0 ? slots.y - 1 : sk - 1, c, r) : 0.0;
                g0 = slice_gradient(sk, c, r, k > 0, before, s_k, true, s_k1);
            }
            float s_k2 = k + 2 < geo.z ? slice_s(next_slot(sk1), c, r) : 0.0;
            g1 = slice_gradient(sk1, c, r, true, s_k, s_k1, k + 2 < geo.z, s_k2);
            s_k = s_k1;
            s_k1 = s_k2;
        }
        exact_samples(SPEC_N, SPEC_MODE, shading, SPEC_PAIRS != 0, v0, v1, span, g0, g1, phong, thr, I, T);
        v0 = v1;
        g0 = g1;
        have_g0 = shading;
    }
    accum[px] = vec4(I, T);
}
