#version 450
// The gradient volume of the fused path's shaded axis views: SPEC 5's
// central differences of s at every lattice point, in lattice (x, y, z)
// components, one buffer per component (lib/axis_march.glsl's
// `gradient_along` over the lattice in its own order; the march maps the
// components to the view's, exactly: see `view_gradient`). Computed once
// per volume and normalisation, then every shaded cell reads its exit
// face's gradient in three loads instead of five voxel fetches and the
// differences.
layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer GradX { float gx[]; };
layout(std430, set = 0, binding = 4) writeonly buffer GradY { float gy[]; };
layout(std430, set = 0, binding = 5) writeonly buffer GradZ { float gz[]; };
#include "lib/axis_march.glsl"

void main() {
    // Params in the lattice's order (src/gpu/gradients.rs): columns x,
    // rows y, depth z, origin 0. One invocation a column of z, carrying s
    // at z - 1, z and z + 1 from one point to the next (five fetches a
    // point, not seven, and few work groups: a CPU device pays for each).
    int c = int(gl_GlobalInvocationID.x), r = int(gl_GlobalInvocationID.y);
    if (c >= geo.x || r >= geo.y) {
        return;
    }
    float before = 0.0, here = s_at(c, r, 0);
    for (int m = 0; m < geo.z; m++) {
        float after = s_depth(c, r, m + 1);
        vec3 g = gradient_along(c, r, m, before, here, after);
        int i = c * strides.x + r * strides.y + m * strides.z;
        gx[i] = g.x;
        gy[i] = g.y;
        gz[i] = g.z;
        before = here;
        here = after;
    }
}
