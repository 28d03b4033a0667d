#version 450
// Per-ray slice pipeline, per slice: resample lattice plane m (ring slot
// slots.y; view slice cell.x of the sweep whose rays cross the planes in
// the direction cell.w, +1 or -1) onto the rays of the region through
// each ray's own crossing: a perspective ray's crossings are affine in its
// cell index but not in the pixel, so each ray maps plane m to its cell
// index (m - m0)·step by its plan (glsl/rays_plan.comp) and takes
// q0 + k·dq. A ray of the other sweep, and one for which plane m bounds
// no cell that can hold a kept sample (behind the eye, beyond its cuts),
// gets "not on the slice". Otherwise as glsl/oblique_resample.comp.
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Slices { uint vol[]; };
layout(std430, set = 0, binding = 2) readonly buffer LatticeGrad { vec4 lgrad[]; };
#include "lib/ray_plan.glsl"
#include "lib/ray_plans.glsl"
layout(std430, set = 0, binding = 3) readonly buffer Plans { PackedPlan plans[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Resampled { vec4 res[]; };
#include "lib/oblique_ring.glsl"
#include "lib/camera.glsl"

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    uint px = gid.y * uint(region.z) + gid.x;
    int slot = slots.y, sweep = cell.w;
    int m = sweep > 0 ? cell.x : axes.w - 1 - cell.x;
    uint o = resampled_index(cell.y, px);
    RayPlan p = unpack_plan(plans[px]);
    int k = (m - p.m0) * p.step;
    ivec2 span = ray_kept_cells(p);
    if (p.cells == 0 || p.step != sweep || k < span.x || k > span.y) {
        res[o] = vec4(0.0);
        res[o + 1u] = vec4(0.0);
        return;
    }
    dvec3 q = ray_crossing(p, k);
    dvec2 uv = dvec2(q[axes.y], q[axes.z]);
    int nu = plane_nu(), nv = plane_nv();
    if (!(inside(uv.x, nu) && inside(uv.y, nv))) {
        res[o] = vec4(0.0);
        res[o + 1u] = vec4(0.0);
        return;
    }
    int iu = tap_index(uv.x, nu), iv = tap_index(uv.y, nv);
    float fu = tap_weight(uv.x, nu, iu), fv = tap_weight(uv.y, nv, iv);
    int iu1 = min(iu + 1, nu - 1), iv1 = min(iv + 1, nv - 1);
    float v00 = ring_value(slot, iu, iv), v10 = ring_value(slot, iu1, iv);
    float v01 = ring_value(slot, iu, iv1), v11 = ring_value(slot, iu1, iv1);
    float lo = min(min(v00, v10), min(v01, v11));
    float hi = max(max(v00, v10), max(v01, v11));
    res[o] = vec4(bilinear(v00, v10, v01, v11, fu, fv), 1.0, lo, hi);
    vec3 g = vec3(0.0);
    if (mode.z != 0) {
        g = bilinear3(lgrad[iu + iv * nu].xyz, lgrad[iu1 + iv * nu].xyz, lgrad[iu + iv1 * nu].xyz,
                      lgrad[iu1 + iv1 * nu].xyz, fu, fv);
    }
    res[o + 1u] = vec4(g, 0.0);
}
