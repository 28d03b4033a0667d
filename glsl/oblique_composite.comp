#version 450
// Oblique slice pipeline, per cell: where both of a ray's crossings lie on
// their slices, classify the N samples (the resampled entry value and the
// intermediates), correct with L, shade along the view direction and
// composite into the accumulation buffer (I, T) with lib/sample_cell.glsl;
// a cell whose taps' value range is transparent returns at once.
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Resampled { vec4 res[]; };
layout(std430, set = 0, binding = 2) readonly buffer Inter { float inter[]; };
layout(std430, set = 0, binding = 3) buffer Accum { vec4 accum[]; }; // (I_r, I_g, I_b, T)
layout(std430, set = 0, binding = 4) readonly buffer TfPoints { vec4 tf_points[]; };

#include "lib/tf_buffer.glsl"

#include "lib/sample_cell.glsl"

// The entry crossing's resampled value, then the intermediates
// oblique_interpolate.comp wrote.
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
    uint o0 = resampled_index(cell.y, px), o1 = resampled_index(cell.z, px);
    vec4 r0 = res[o0], r1 = res[o1];
    if (r0.y == 0.0 || r1.y == 0.0) {
        return; // a crossing off its slice: the cell contributes nothing
    }
    if (scaling.w != 0.0 && tf_max_opacity(normalise(min(r0.z, r1.z)), normalise(max(r0.w, r1.w))) == 0.0) {
        return;
    }
    const int n = SPEC_N;
    vec3 g0 = vec3(0.0), g1 = vec3(0.0);
    if (SPEC_SHADING != 0) {
        g0 = res[o0 + 1u].xyz;
        g1 = res[o1 + 1u].xyz;
    }
    vec3 I = acc.rgb;
    sample_cell(n, SPEC_MODE, SPEC_SHADING != 0, r0.x, 0.0, px, g0, g1, phong, spacing.w, light.xyz, thr, I, T);
    accum[px] = vec4(I, T);
}
