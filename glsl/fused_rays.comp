#version 450
// The fused path for SPEC 10-12's per-ray views (perspective, crop box and
// clip planes, the projection modes; orthographic ones too): the volume
// resident in a storage buffer, one invocation per ray. Each invocation
// plans its ray in float64 from the camera (lib/rays.glsl, mirroring
// `RaySetup::plan`: a few dozen float64 operations once a ray, against a
// march of hundreds of samples; a buffer of plans would add 96 bytes of
// memory a ray and a dispatch, which only the slice pipeline, planning
// each ray for every slice otherwise, pays back), then marches the cells that can hold a kept sample as
// src/cpu/rays.rs does: each crossing resampled (lib/resident_slices.glsl),
// the removed samples transparent before the correction with the ray's
// own L, shading along the ray's own direction, front-to-back compositing
// with early termination; or the kept samples reduced to their largest,
// smallest or mean scalar (lib/rays_blend.glsl). Skipping is lossless: a
// composite cell over transparent taps, a mip (minip) cell whose taps
// cannot raise (lower) the running value, a mip (minip) ray at 1 (0).
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on (composite only)
layout(constant_id = 3) const int SPEC_BLEND = 0;   // 0 composite, 1 mip, 2 minip, 3 average
layout(constant_id = 4) const int SPEC_PARTIAL = 0; // 1: sort-last partials of a projection mode
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
#define OBLIQUE_PARAMS_BINDING 3
#include "lib/oblique_params.glsl"
#define RAYS_PARAMS_BINDING 4
#include "lib/rays.glsl"

#include "lib/tf_buffer.glsl"
// 1: shaded crossings read the gradient volume (glsl/gradient_volume.comp;
// 16-byte placeholders without it)
layout(constant_id = 6) const int SPEC_GRADVOL = 0;
layout(std430, set = 0, binding = 5) readonly buffer GradX { float gx[]; };
layout(std430, set = 0, binding = 6) readonly buffer GradY { float gy[]; };
layout(std430, set = 0, binding = 7) readonly buffer GradZ { float gz[]; };
#define GRADIENT_VOLUME
#include "lib/resident_slices.glsl"
#include "lib/sample_cell.glsl"
#include "lib/rays_blend.glsl"

// Sample j of the cell between two resampled crossings.
float sample_value(int j, float v0, float v1, uint px) {
    float w = div_rn(float(j), float(SPEC_N));
    return fma(w, v1 - v0, v0);
}

// The ray's crossing of the entry plane of its cell k, resampled.
Resampled ray_resample(RayPlan p, int k) {
    dvec3 q = ray_crossing(p, k);
    return resample_at(ray_plane(p, k), dvec2(q[axes.y], q[axes.z]));
}

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x);
    int r = region.y + int(gid.y);
    const int n = SPEC_N;
    const int blend = SPEC_BLEND;
    const bool shading = SPEC_SHADING != 0 && blend == BLEND_COMPOSITE;
    float thr = (mode.w != 0 && blend == BLEND_COMPOSITE) ? 1e-4 : 0.0;
    bool skipping = scaling.w != 0.0;

    RayPlan plan = ray_plan(c, r);
    // Its cells that can keep a sample, within the lattice cells of the
    // part the buffer holds (a slab's, read by local plane; or all).
    ivec2 span = ray_cells_within(plan, ray_kept_cells(plan), part.x, part.y);
    vec3 light = vec3(plan.light);
    float L = float(plan.l);
    vec3 I = vec3(0.0);
    float T = 1.0;
    Reduction red = reduction_start();
    // The exit crossing of the cell before (the entry of this one), and
    // its gradient where the cell before was shaded.
    Resampled next;
    bool have_next = false;
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    for (int k = span.x; k < span.y; k++) {
        if (T < thr) {
            break;
        }
        Resampled s0 = have_next ? next : ray_resample(plan, k);
        bool g0_valid = have_next && have_g0;
        have_next = false;
        have_g0 = false;
        if (!s0.inside) {
            continue;
        }
        Resampled s1 = ray_resample(plan, k + 1);
        next = s1;
        have_next = true;
        // A cell counts only where both crossings lie on their slices.
        if (!s1.inside) {
            continue;
        }
        if (skipping) {
            float a = normalise(min(s0.lo, s1.lo)), b = normalise(max(s0.hi, s1.hi));
            bool skip = blend == BLEND_COMPOSITE ? tf_max_opacity(a, b) == 0.0
                                                 : reduction_skips(blend, red, min(a, b), max(a, b));
            if (skip) {
                continue;
            }
        }
        ivec2 kept = ray_cell_kept(plan, k, n);
        if (blend != BLEND_COMPOSITE) {
            reduce_cell(blend, n, s0.value, s1.value, 0u, kept, red);
            if (skipping && reduction_done(blend, red)) {
                break;
            }
            continue;
        }
        vec3 g1 = vec3(0.0);
        if (shading) {
            if (!g0_valid) {
                g0 = resampled_gradient_at(s0, ray_plane(plan, k));
            }
            g1 = resampled_gradient_at(s1, ray_plane(plan, k + 1));
        }
        sample_cell_kept(n, SPEC_MODE, shading, s0.value, s1.value, 0u, kept, g0, g1, phong, L, light, thr, I, T);
        g0 = g1;
        have_g0 = shading;
    }
    out_px[gid.y * uint(region.z) + gid.x] =
        blend == BLEND_COMPOSITE ? vec4(I, 1.0 - T) : reduction_out(blend, red, SPEC_PARTIAL != 0);
}
