#version 450
// Per-ray slice pipeline, once a frame after the last cell, projection
// modes only: each ray's reduction (glsl/rays_composite.comp) to its pixel
// TF(s*) as (a·r, a·g, a·b, a), in place.
layout(constant_id = 3) const int SPEC_BLEND = 1; // 1 mip, 2 minip, 3 average
layout(constant_id = 4) const int SPEC_PARTIAL = 0; // 1: sort-last partials, not pixels
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) buffer Accum { uvec4 accum[]; };
layout(std430, set = 0, binding = 2) readonly buffer TfPoints { vec4 tf_points[]; };
#include "lib/tf_buffer.glsl"

// Unused here: lib/rays_blend.glsl's reduce_cell asks for it.
float sample_value(int j, float v0, float v1, uint px) {
    return v0;
}

#include "lib/rays_blend.glsl"

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    uint px = gid.y * uint(region.z) + gid.x;
    accum[px] = floatBitsToUint(reduction_out(SPEC_BLEND, reduction_load(accum[px]), SPEC_PARTIAL != 0));
}
