#version 450
// The fused fast path: the volume resident in a storage buffer, one
// invocation per ray marching every cell sample by sample
// (lib/sample_cell.glsl). Same maths as the CPU renderer (glsl/lib
// mirrors src/).

// N is a specialization constant: with the loops over a cell's samples
// bounded by a constant the compiler unrolls them.
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
// 1: shaded cells read the gradient volume (glsl/gradient_volume.comp)
layout(constant_id = 6) const int SPEC_GRADVOL = 0;
#define MAX_N SPEC_N
// The work group's shape, chosen per view (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
// The gradient volume's components (16-byte placeholders without it).
layout(std430, set = 0, binding = 4) readonly buffer GradX { float gx[]; };
layout(std430, set = 0, binding = 5) readonly buffer GradY { float gy[]; };
layout(std430, set = 0, binding = 6) readonly buffer GradZ { float gz[]; };
#define GRADIENT_VOLUME
#include "lib/axis_march.glsl"
#include "lib/sample_cell.glsl"

float sample_value(int j, float v0, float v1, uint px) {
    float w = div_rn(float(j), float(SPEC_N));
    return fma(w, v1 - v0, v0);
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
    bool skipping = scaling.w != 0.0;
    int base = strides.w + c * strides.x + r * strides.y;

    vec3 I = vec3(0.0);
    float T = 1.0;
    float v0 = value_at(base + span_cells.x * strides.z);
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    // With g0: s at depths m and m + 1 of this ray.
    float s_m = 0.0, s_m1 = 0.0;
    for (int m = span_cells.x; m < span_cells.y; m++) {
        float v1 = value_at(base + (m + 1) * strides.z);
        if (T < thr) {
            break;
        }
        if (skipping && tf_max_opacity(normalise(min(v0, v1)), normalise(max(v0, v1))) == 0.0) {
            v0 = v1;
            have_g0 = false;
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
        sample_cell(SPEC_N, SPEC_MODE, shading, v0, v1, 0u, g0, g1, phong, 1.0, DEPTH_LIGHT, thr, I, T);
        v0 = v1;
        g0 = g1;
        have_g0 = shading;
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
