#version 450
// Runs lib/rays.glsl's `ray_plan` on a list of pixels, so a test can
// compare it with `RaySetup::plan` on the same set-up: per pixel the
// plan in full float64 (light and L too) and its kept cells.
layout(local_size_x = 64) in;
#define RAYS_PARAMS_BINDING 0
#include "lib/rays.glsl"
layout(std430, set = 0, binding = 1) readonly buffer Pixels { ivec4 meta; ivec2 pixels[]; }; // meta.x: count
struct PlanOut {
    dvec4 q0;    // q0, keep lo
    dvec4 dq;    // dq, keep hi
    dvec4 light; // light, L
    ivec4 ints;  // m0, step, cells, unused
    ivec4 kept;  // kept cells [x, y), unused, unused
};
layout(std430, set = 0, binding = 2) writeonly buffer Plans { PlanOut plans[]; };

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= meta.x) {
        return;
    }
    RayPlan p = ray_plan(pixels[i].x, pixels[i].y);
    ivec2 kc = ray_kept_cells(p);
    plans[i] = PlanOut(dvec4(p.q0, p.keep.x), dvec4(p.dq, p.keep.y), dvec4(p.light, p.l), ivec4(p.m0, p.step, p.cells, 0),
                       ivec4(kc, 0, 0));
}
