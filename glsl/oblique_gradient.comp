#version 450
// Oblique slice pipeline, per slice: SPEC 5's gradients of s at every
// lattice point of the plane in ring slot slots.y, along x, y, z (planes
// m - 1 and m + 1 from the ring supply the principal axis).
layout(local_size_x = 8, local_size_y = 8) in;
#define OBLIQUE_PARAMS_BINDING 0
#include "lib/oblique_slices.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Slices { uint vol[]; };
layout(std430, set = 0, binding = 2) writeonly buffer LatticeGrad { vec4 lgrad[]; }; // nu × nv, u fastest
#include "lib/oblique_ring.glsl"
#include "lib/shading.glsl"

float s_of(int slot, int u, int v) {
    return normalise(ring_value(slot, u, v));
}

void main() {
    int u = int(gl_GlobalInvocationID.x), v = int(gl_GlobalInvocationID.y);
    int nu = plane_nu(), nv = plane_nv();
    if (u >= nu || v >= nv) {
        return;
    }
    int prev = slots.x, here = slots.y, next = slots.z;
    float s = s_of(here, u, v);
    bool pu = u > 0, xu = u + 1 < nu, pv = v > 0, xv = v + 1 < nv;
    vec3 g;
    g[axes.y] = gradient_component(pu, pu ? s_of(here, u - 1, v) : 0.0, s, xu, xu ? s_of(here, u + 1, v) : 0.0,
                                   spacing[axes.y]);
    g[axes.z] = gradient_component(pv, pv ? s_of(here, u, v - 1) : 0.0, s, xv, xv ? s_of(here, u, v + 1) : 0.0,
                                   spacing[axes.z]);
    g[axes.x] = gradient_component(prev >= 0, prev >= 0 ? s_of(prev, u, v) : 0.0, s, next >= 0,
                                   next >= 0 ? s_of(next, u, v) : 0.0, spacing[axes.x]);
    lgrad[u + v * nu] = vec4(g, 0.0);
}
