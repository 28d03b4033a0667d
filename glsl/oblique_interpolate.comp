#version 450
// Oblique slice pipeline, per cell: the N - 1 intermediate values between
// the resampled slices k and k + 1 (exact weights j/N, fma as the fused
// path).
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Resampled { vec4 res[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Inter { float inter[]; }; // (N - 1) × region pixels

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    uint px = gid.y * uint(region.z) + gid.x;
    uint plane = uint(region.z * region.w);
    float v0 = res[resampled_index(cell.y, px)].x;
    float v1 = res[resampled_index(cell.z, px)].x;
    int n = mode.x;
    for (int j = 1; j < n; j++) {
        float w = div_rn(float(j), float(n));
        inter[uint(j - 1) * plane + px] = fma(w, v1 - v0, v0);
    }
}
