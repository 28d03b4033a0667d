#version 450
// The fused path with the CPU's exact tables (integer volumes, axis views;
// lib/exact_cell.glsl): the same images as fused.comp within float32
// rounding, and the same as the CPU's table path.

layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
layout(constant_id = 3) const int SPEC_PAIRS = 0;   // 1: CTF factor from the pair table
layout(constant_id = 4) const int SPEC_CELLS = 0;   // 1: pre-composited cells (unshaded)
layout(constant_id = 5) const int SPEC_RUNS = 0;    // 1: transparent runs (skipping)
// 1: shaded cells read the gradient volume (glsl/gradient_volume.comp)
layout(constant_id = 6) const int SPEC_GRADVOL = 0;
#define MAX_N SPEC_N
// The work group's shape, chosen per view (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
layout(std430, set = 0, binding = 4) readonly buffer QTable { vec4 qtab[]; };
layout(std430, set = 0, binding = 5) readonly buffer Runs { int runs[]; };
layout(std430, set = 0, binding = 6) readonly buffer Pairs { float pairs[]; };
layout(std430, set = 0, binding = 7) readonly buffer Cells { vec4 cells[]; };
// smin (the range's lowest stored value), span (values in the range).
layout(push_constant) uniform Tables { ivec4 tab; };

// The gradient volume's components (16-byte placeholders without it).
layout(std430, set = 0, binding = 8) readonly buffer GradX { float gx[]; };
layout(std430, set = 0, binding = 9) readonly buffer GradY { float gy[]; };
layout(std430, set = 0, binding = 10) readonly buffer GradZ { float gz[]; };
#define GRADIENT_VOLUME
#include "lib/axis_march.glsl"
#include "lib/exact_cell.glsl"

int stored_at(int i) {
    return int(voxel(i, geo.w));
}

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x);
    int r = region.y + int(gid.y);
    const bool shading = SPEC_SHADING != 0;
    float thr = mode.w != 0 ? 1e-4 : 0.0;
    int smin = tab.x, span = tab.y;
    int base = strides.w + c * strides.x + r * strides.y;

    vec3 I = vec3(0.0);
    float T = 1.0;
    int v0 = stored_at(base + span_cells.x * strides.z) - smin;
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    // With g0: s at depths m and m + 1 of this ray.
    float s_m = 0.0, s_m1 = 0.0;
    for (int m = span_cells.x; m < span_cells.y; m++) {
        int v1 = stored_at(base + (m + 1) * strides.z) - smin;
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
            if (SPEC_GRADVOL != 0) {
                int i = base + m * strides.z;
                g0 = have_g0 ? g0 : view_gradient(i);
                g1 = view_gradient(i + strides.z);
            } else {
                face_gradients(c, r, m, !have_g0, g0, g1, s_m, s_m1);
            }
        }
        exact_samples(SPEC_N, SPEC_MODE, shading, SPEC_PAIRS != 0, v0, v1, span, g0, g1, phong, thr, I, T);
        v0 = v1;
        g0 = g1;
        have_g0 = shading;
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
