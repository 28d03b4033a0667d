#version 450
// The fused path for oblique views (SPEC 7): the volume resident in a
// storage buffer, one invocation per ray. Slice by slice in view order the
// ray's crossing is located in float64 (lib/camera.glsl), the slice
// resampled bilinearly (value, and the bilinear lattice gradient where
// shading), and each cell between two resampled slices is marched with
// lib/sample_cell.glsl. Same maths as src/cpu/oblique/. A slab
// (sort-last) marches only its view-order cells of the whole lattice's
// set-up (`part`), reading a buffer of its own planes: the crossings and
// the faces are the lattice's, the data by local plane.
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
#define OBLIQUE_PARAMS_BINDING 3
#include "lib/oblique_params.glsl"
// Per view-order slice k: (u, v) of pixel (0, 0)'s crossing.
layout(std430, set = 0, binding = 4) readonly buffer Bases { dvec2 bases[]; };

#include "lib/tf_buffer.glsl"

#include "lib/volume.glsl"
#include "lib/camera.glsl"
#include "lib/sample_cell.glsl"

// Sample j of the cell between two resampled crossings.
float sample_value(int j, float v0, float v1, uint px) {
    float w = div_rn(float(j), float(SPEC_N));
    return fma(w, v1 - v0, v0);
}

float value_at(int i) {
    return scaled(voxel(i, dims.w));
}

float s_at(int i) {
    return normalise(value_at(i));
}

// The volume buffer's strides of x, y, z (a slab's along a are its own).
ivec3 strides3() {
    ivec3 d = dims.xyz;
    d[axes.x] = part.w;
    return ivec3(1, d.x, d.x * d.y);
}

// The slice axes u, v and the principal axis a: strides, lengths and
// spacings (the same for every ray: scalar, no per-lane indexing).
struct Axes {
    ivec3 stride;
    ivec3 len;
    vec3 h;
};

Axes slice_axes() {
    ivec3 st = strides3();
    Axes x;
    x.stride = ivec3(st[axes.y], st[axes.z], st[axes.x]);
    x.len = ivec3(dims[axes.y], dims[axes.z], dims[axes.x]);
    x.h = vec3(spacing[axes.y], spacing[axes.z], spacing[axes.x]);
    return x;
}

// One SPEC 5 component at linear index i, position q on an axis of n
// points with stride st and spacing h.
float gradient_along(int i, float here, int q, int n, int st, float h) {
    bool hp = q > 0, hn = q + 1 < n;
    return gradient_component(hp, hp ? s_at(i - st) : 0.0, here, hn, hn ? s_at(i + st) : 0.0, h);
}

// SPEC 5's gradient of s at lattice point (u, v, m), in (u, v, a)
// components (one-sided at the lattice's faces, not a slab's).
vec3 lattice_gradient(Axes ax, int u, int v, int m) {
    int i = u * ax.stride.x + v * ax.stride.y + local_plane(m) * ax.stride.z;
    float here = s_at(i);
    return vec3(gradient_along(i, here, u, ax.len.x, ax.stride.x, ax.h.x),
                gradient_along(i, here, v, ax.len.y, ax.stride.y, ax.h.y),
                gradient_along(i, here, m, ax.len.z, ax.stride.z, ax.h.z));
}

// (u, v, a) components to (x, y, z).
vec3 to_xyz(vec3 g) {
    if (axes.x == 2) {
        return g;
    }
    return axes.x == 1 ? vec3(g.x, g.z, g.y) : vec3(g.z, g.x, g.y);
}

// A ray's resampled slice.
struct Resampled {
    bool inside;
    float value; // bilinear, scaled, not normalised
    float lo;    // smallest and largest of the four taps (skipping)
    float hi;
    ivec2 tap;   // lower lattice index along u and v
    vec2 f;      // weights
};

Resampled resample(int k, int c, int r) {
    Resampled s;
    s.inside = false;
    s.value = 0.0;
    s.lo = 0.0;
    s.hi = 0.0;
    s.tap = ivec2(0);
    s.f = vec2(0.0);
    dvec2 uv = crossing(bases[k], steps.xy, steps.zw, c, r);
    int nu = dims[axes.y], nv = dims[axes.z];
    if (!(inside(uv.x, nu) && inside(uv.y, nv))) {
        return s;
    }
    s.inside = true;
    int iu = tap_index(uv.x, nu), iv = tap_index(uv.y, nv);
    s.tap = ivec2(iu, iv);
    s.f = vec2(tap_weight(uv.x, nu, iu), tap_weight(uv.y, nv, iv));
    ivec3 st = strides3();
    int su = st[axes.y], sv = st[axes.z];
    int du = nu > 1 ? su : 0, dv = nv > 1 ? sv : 0;
    int b = local_plane(plane_of(k)) * st[axes.x] + iu * su + iv * sv;
    float v00 = value_at(b), v10 = value_at(b + du), v01 = value_at(b + dv), v11 = value_at(b + du + dv);
    s.value = bilinear(v00, v10, v01, v11, s.f.x, s.f.y);
    s.lo = min(min(v00, v10), min(v01, v11));
    s.hi = max(max(v00, v10), max(v01, v11));
    return s;
}

// The gradient at a crossing of view slice k: bilinear in the lattice
// gradients of its four taps (per component, so the order of the
// components does not matter). (Sharing one 20-value stencil between the
// taps measured slower on lavapipe than four 7-value ones.)
vec3 resampled_gradient(Resampled s, int k) {
    Axes ax = slice_axes();
    int m = plane_of(k);
    int u0 = s.tap.x, v0 = s.tap.y;
    int u1 = min(u0 + 1, ax.len.x - 1), v1 = min(v0 + 1, ax.len.y - 1);
    vec3 g00 = lattice_gradient(ax, u0, v0, m);
    vec3 g10 = lattice_gradient(ax, u1, v0, m);
    vec3 g01 = lattice_gradient(ax, u0, v1, m);
    vec3 g11 = lattice_gradient(ax, u1, v1, m);
    return to_xyz(bilinear3(g00, g10, g01, g11, s.f.x, s.f.y));
}

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x);
    int r = region.y + int(gid.y);
    const int n = SPEC_N;
    const bool shading = SPEC_SHADING != 0;
    float thr = mode.w != 0 ? 1e-4 : 0.0;
    bool skipping = scaling.w != 0.0;

    vec3 I = vec3(0.0);
    float T = 1.0;
    if (part.x < part.y) {
        Resampled s0 = resample(part.x, c, r);
        vec3 g0 = vec3(0.0);
        bool have_g0 = false;
        for (int k = part.x; k < part.y; k++) {
            if (T < thr) {
                break;
            }
            Resampled s1 = resample(k + 1, c, r);
            // A cell counts only where both crossings lie on their slices.
            bool live = s0.inside && s1.inside;
            if (!live || (skipping && tf_max_opacity(normalise(min(s0.lo, s1.lo)), normalise(max(s0.hi, s1.hi))) == 0.0)) {
                s0 = s1;
                have_g0 = false;
                continue;
            }
            vec3 g1 = vec3(0.0);
            if (shading) {
                if (!have_g0) {
                    g0 = resampled_gradient(s0, k);
                }
                g1 = resampled_gradient(s1, k + 1);
            }
            sample_cell(n, SPEC_MODE, shading, s0.value, s1.value, 0u, g0, g1, phong, spacing.w, light.xyz, thr, I, T);
            s0 = s1;
            g0 = g1;
            have_g0 = shading;
        }
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
