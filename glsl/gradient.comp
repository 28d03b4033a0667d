#version 450
// Slice pipeline, step 1 of a cell: the gradient of s at lattice slice m
// (central differences; slices m - 1 and m + 1 from the ring), kept in one
// of two gradient slots so the next cell reuses it.
// The work group's shape (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;
#include "lib/slice_params.glsl"
#include "lib/shading.glsl"
#include "lib/slice_gradient.glsl"

layout(std430, set = 0, binding = 2) writeonly buffer Grad { vec4 grad[]; }; // 2 slots × region pixels

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    int prev = slots.x, here = slots.y, next = slots.z;
    vec3 g = slice_gradient(here, c, r, prev >= 0, prev >= 0 ? slice_s(prev, c, r) : 0.0, slice_s(here, c, r),
                            next >= 0, next >= 0 ? slice_s(next, c, r) : 0.0);
    uint px = gid.y * uint(region.z) + gid.x;
    grad[uint(cell.y) * uint(region.z * region.w) + px] = vec4(g, 0.0);
}
