#version 450
// Slice pipeline, step 3 of a cell: classify the N samples of every ray
// (the face slice and the intermediates), correct, shade, composite front
// to back into the accumulation buffer (I, T) (lib/sample_cell.glsl);
// early ray termination before every sample; a cell whose value range is
// transparent returns at once.
// N is a specialization constant (see glsl/fused.comp).
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
#define MAX_N SPEC_N
// The work group's shape (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;
#include "lib/slice_params.glsl"

layout(std430, set = 0, binding = 2) readonly buffer Inter { float inter[]; };
layout(std430, set = 0, binding = 3) readonly buffer Grad { vec4 grad[]; };
layout(std430, set = 0, binding = 4) buffer Accum { vec4 accum[]; }; // (I_r, I_g, I_b, T)
layout(std430, set = 0, binding = 5) readonly buffer TfPoints { vec4 tf_points[]; };

#include "lib/tf_buffer.glsl"
#include "lib/sample_cell.glsl"

// The face slice's value, then the intermediates interpolate.comp wrote.
float sample_value(int j, float v0, float v1, uint px) {
    return j == 0 ? v0 : inter[uint(j - 1) * uint(region.z * region.w) + px];
}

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
    float v0 = slice_value(slots.y, c, r);
    float v1 = slice_value(slots.z, c, r);
    if (scaling.w != 0.0 && tf_max_opacity(normalise(min(v0, v1)), normalise(max(v0, v1))) == 0.0) {
        return;
    }
    const bool shading = SPEC_SHADING != 0;
    vec3 g0 = vec3(0.0), g1 = vec3(0.0);
    if (shading) {
        g0 = grad[uint(cell.z) * plane + px].xyz;
        g1 = grad[uint(1 - cell.z) * plane + px].xyz;
    }
    vec3 I = acc.rgb;
    sample_cell(SPEC_N, SPEC_MODE, shading, v0, v1, px, g0, g1, phong, 1.0, DEPTH_LIGHT, thr, I, T);
    accum[px] = vec4(I, T);
}
