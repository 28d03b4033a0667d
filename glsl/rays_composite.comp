#version 450
// Per-ray slice pipeline, per cell: the cell of view slices cell.x and
// cell.x + 1 of the sweep whose rays cross the planes in the direction
// cell.w (+1 or -1). Each ray maps it to its own cell index by its plan
// (glsl/rays_plan.comp) and returns where it has no such cell (another
// sweep's ray, behind the eye, outside the cells its cuts keep samples
// of) or where a crossing lies off its slice. Composite: the N samples
// (the resampled entry value and the intermediates) classified, the
// removed ones transparent before the correction with the ray's own L,
// shaded along the ray's own direction, composited into (I, T) with early
// termination; projection modes: the kept samples reduced into the ray's
// running value (lib/rays_blend.glsl). Skipping as glsl/fused_rays.comp.
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on (composite only)
layout(constant_id = 3) const int SPEC_BLEND = 0;   // 0 composite, 1 mip, 2 minip, 3 average
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Resampled { vec4 res[]; };
layout(std430, set = 0, binding = 2) readonly buffer Inter { float inter[]; };
// Composite: (I_r, I_g, I_b, T) as float bits; otherwise the reduction
// (lib/rays_blend.glsl).
layout(std430, set = 0, binding = 3) buffer Accum { uvec4 accum[]; };
layout(std430, set = 0, binding = 4) readonly buffer TfPoints { vec4 tf_points[]; };
#include "lib/ray_plan.glsl"
#include "lib/ray_plans.glsl"
layout(std430, set = 0, binding = 5) readonly buffer Plans { PackedPlan plans[]; };

#include "lib/tf_buffer.glsl"
#include "lib/sample_cell.glsl"
#include "lib/rays_blend.glsl"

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
    const int n = SPEC_N;
    const int blend = SPEC_BLEND;
    const bool shading = SPEC_SHADING != 0 && blend == BLEND_COMPOSITE;
    int sweep = cell.w;
    int m = sweep > 0 ? cell.x : axes.w - 1 - cell.x;
    RayPlan p = unpack_plan(plans[px]);
    int k = (m - p.m0) * p.step;
    ivec2 span = ray_kept_cells(p);
    if (p.cells == 0 || p.step != sweep || k < span.x || k >= span.y) {
        return;
    }
    uvec4 slot = accum[px];
    float T = uintBitsToFloat(slot.w);
    float thr = (mode.w != 0 && blend == BLEND_COMPOSITE) ? 1e-4 : 0.0;
    bool skipping = scaling.w != 0.0;
    Reduction red = reduction_load(slot);
    if (blend == BLEND_COMPOSITE ? T < thr : (skipping && reduction_done(blend, red))) {
        return;
    }
    uint o0 = resampled_index(cell.y, px), o1 = resampled_index(cell.z, px);
    vec4 r0 = res[o0], r1 = res[o1];
    if (r0.y == 0.0 || r1.y == 0.0) {
        return; // a crossing off its slice: the cell contributes nothing
    }
    if (skipping) {
        float a = normalise(min(r0.z, r1.z)), b = normalise(max(r0.w, r1.w));
        bool skip = blend == BLEND_COMPOSITE ? tf_max_opacity(a, b) == 0.0
                                             : reduction_skips(blend, red, min(a, b), max(a, b));
        if (skip) {
            return;
        }
    }
    ivec2 kept = ray_cell_kept(p, k, n);
    if (blend != BLEND_COMPOSITE) {
        reduce_cell(blend, n, r0.x, 0.0, px, kept, red);
        accum[px] = reduction_store(red);
        return;
    }
    vec3 g0 = vec3(0.0), g1 = vec3(0.0);
    if (shading) {
        g0 = res[o0 + 1u].xyz;
        g1 = res[o1 + 1u].xyz;
    }
    vec3 I = uintBitsToFloat(slot.xyz);
    sample_cell_kept(n, SPEC_MODE, shading, r0.x, 0.0, px, kept, g0, g1, phong, float(p.l), vec3(p.light), thr, I, T);
    accum[px] = uvec4(floatBitsToUint(I), floatBitsToUint(T));
}
