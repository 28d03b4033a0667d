#version 450
// Slice pipeline, step 1 of a cell: the gradient of s at lattice slice m
// (central differences; slices m - 1 and m + 1 from the ring), kept in one
// of two gradient slots so the next cell reuses it.
// The work group's shape (src/gpu/backend.rs).
layout(local_size_x_id = 8, local_size_y_id = 9) in;
#include "lib/slice_params.glsl"
#include "lib/shading.glsl"

layout(std430, set = 0, binding = 2) writeonly buffer Grad { vec4 grad[]; }; // 2 slots × region pixels

float s_of(int slot, int c, int r) {
    return normalise(slice_value(slot, c, r));
}

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    int prev = slots.x, here = slots.y, next = slots.z;
    float s = s_of(here, c, r);
    bool pc = c > 0, nc = c + 1 < geo.x, pr = r > 0, nr = r + 1 < geo.y;
    vec3 g = vec3(
        gradient_component(pc, pc ? s_of(here, c - 1, r) : 0.0, s, nc, nc ? s_of(here, c + 1, r) : 0.0, spacing.x),
        gradient_component(pr, pr ? s_of(here, c, r - 1) : 0.0, s, nr, nr ? s_of(here, c, r + 1) : 0.0, spacing.y),
        gradient_component(prev >= 0, prev >= 0 ? s_of(prev, c, r) : 0.0, s, next >= 0, next >= 0 ? s_of(next, c, r) : 0.0, spacing.z));
    uint px = gid.y * uint(region.z) + gid.x;
    grad[uint(cell.y) * uint(region.z * region.w) + px] = vec4(g, 0.0);
}
