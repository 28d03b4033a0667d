#version 450
// Slice pipeline, step 2 of a cell: the N - 1 intermediate slices between
// the cell's faces, linear in the raw values with exact weights j/N
// (texel fetches and fma, never a sampler: SPEC 3).
// The work group's shape (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;
#include "lib/slice_params.glsl"

layout(std430, set = 0, binding = 2) writeonly buffer Inter { float inter[]; }; // (N - 1) × region pixels

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    float v0 = slice_value(slots.y, c, r);
    float v1 = slice_value(slots.z, c, r);
    int n = mode.x;
    uint px = gid.y * uint(region.z) + gid.x;
    uint plane = uint(region.z * region.w);
    for (int j = 1; j < n; j++) {
        float w = div_rn(float(j), float(n));
        inter[uint(j - 1) * plane + px] = fma(w, v1 - v0, v0);
    }
}
