#version 450
// Oblique slice pipeline, per slice: resample view slice k (ring slot
// slots.y) onto the region's rays: the float64 crossing, whether it lies
// on the slice, the bilinear value, the taps' value range, and (where
// shading) the bilinear lattice gradient. Same maths as
// glsl/fused_oblique.comp and src/cpu/oblique/.
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Slices { uint vol[]; };
layout(std430, set = 0, binding = 2) readonly buffer LatticeGrad { vec4 lgrad[]; };
layout(std430, set = 0, binding = 3) readonly buffer Bases { dvec2 bases[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Resampled { vec4 res[]; };
#include "lib/oblique_ring.glsl"
#include "lib/camera.glsl"

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x), r = region.y + int(gid.y);
    int k = cell.x, slot = slots.y;
    uint o = resampled_index(cell.y, gid.y * uint(region.z) + gid.x);
    int nu = plane_nu(), nv = plane_nv();
    dvec2 uv = crossing(bases[k], steps.xy, steps.zw, c, r);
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
