#version 450
// Per-ray slice pipeline, once a frame: the plan of every ray of the
// region (lib/rays.glsl, float64) into the plans buffer (lib/ray_plans.glsl)
// that the per-slice resampling and the per-cell composite read, so no
// dispatch plans a ray twice.
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_params.glsl"
#define RAYS_PARAMS_BINDING 1
#include "lib/rays.glsl"
#include "lib/ray_plans.glsl"
layout(std430, set = 0, binding = 2) writeonly buffer Plans { PackedPlan plans[]; };

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    plans[gid.y * uint(region.z) + gid.x] = pack_plan(ray_plan(region.x + int(gid.x), region.y + int(gid.y)));
}
