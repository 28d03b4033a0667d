// The slice pipeline's buffer of ray plans (glsl/rays_plan.comp writes it
// once a frame; the per-slice and per-cell dispatches read it): per ray of
// the region, std430, 96 bytes. The float64 parts stay float64 (the
// crossings and the kept interval); the light and L are stored as the
// float32 values the march uses.
#ifndef OCRAY_RAY_PLANS_GLSL
#define OCRAY_RAY_PLANS_GLSL

struct PackedPlan {
    dvec4 q0;    // q0 (x, y, z), keep lo
    dvec4 dq;    // dq (x, y, z), keep hi
    vec4 light;  // light (x, y, z), L
    ivec4 ints;  // m0, step, cells, unused
};

PackedPlan pack_plan(RayPlan p) {
    return PackedPlan(dvec4(p.q0, p.keep.x), dvec4(p.dq, p.keep.y), vec4(vec3(p.light), float(p.l)),
                      ivec4(p.m0, p.step, p.cells, 0));
}

RayPlan unpack_plan(PackedPlan q) {
    RayPlan p;
    p.m0 = q.ints.x;
    p.step = q.ints.y;
    p.cells = q.ints.z;
    p.q0 = q.q0.xyz;
    p.dq = q.dq.xyz;
    p.l = double(q.light.w);
    p.light = dvec3(q.light.xyz);
    p.keep = dvec2(q.q0.w, q.dq.w);
    return p;
}

#endif
