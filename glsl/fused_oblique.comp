#version 450
// The fused path for oblique views (SPEC 7): the volume resident in a
// storage buffer, one invocation per ray. Slice by slice in view order the
// ray's crossing is located in float64 (lib/camera.glsl), the slice
// resampled bilinearly (value, and the bilinear lattice gradient where
// shading), and each cell between two resampled slices is marched with
// lib/oblique_cell.glsl. Same maths as src/cpu/oblique.rs.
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

float tf_pos(int k) { return tf_points[2 * k].x; }
vec4 tf_col(int k) { return tf_points[2 * k + 1]; }

#include "lib/volume.glsl"
#include "lib/camera.glsl"
#include "lib/oblique_cell.glsl"

float value_at(int i) {
    return scaled(voxel(i, dims.w));
}

float s_at(int i) {
    return normalise(value_at(i));
}

// Lattice strides of x, y, z.
ivec3 strides3() {
    return ivec3(1, dims.x, dims.x * dims.y);
}

// SPEC 5's gradient of s at lattice point p (x, y, z components).
vec3 lattice_gradient(ivec3 p) {
    ivec3 st = strides3();
    int i = p.x + p.y * st.y + p.z * st.z;
    float here = s_at(i);
    vec3 g;
    for (int a = 0; a < 3; a++) {
        bool hp = p[a] > 0, hn = p[a] + 1 < dims[a];
        g[a] = gradient_component(hp, hp ? s_at(i - st[a]) : 0.0, here, hn, hn ? s_at(i + st[a]) : 0.0, spacing[a]);
    }
    return g;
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
    int b = plane_of(k) * st[axes.x] + iu * su + iv * sv;
    float v00 = value_at(b), v10 = value_at(b + du), v01 = value_at(b + dv), v11 = value_at(b + du + dv);
    s.value = bilinear(v00, v10, v01, v11, s.f.x, s.f.y);
    s.lo = min(min(v00, v10), min(v01, v11));
    s.hi = max(max(v00, v10), max(v01, v11));
    return s;
}

// The gradient at a crossing of view slice k: bilinear in the lattice
// gradients of its four taps.
vec3 resampled_gradient(Resampled s, int k) {
    int nu = dims[axes.y], nv = dims[axes.z];
    int iu1 = min(s.tap.x + 1, nu - 1), iv1 = min(s.tap.y + 1, nv - 1);
    ivec3 p;
    p[axes.x] = plane_of(k);
    p[axes.y] = s.tap.x;
    p[axes.z] = s.tap.y;
    vec3 g00 = lattice_gradient(p);
    p[axes.y] = iu1;
    vec3 g10 = lattice_gradient(p);
    p[axes.z] = iv1;
    vec3 g11 = lattice_gradient(p);
    p[axes.y] = s.tap.x;
    vec3 g01 = lattice_gradient(p);
    return bilinear3(g00, g10, g01, g11, s.f.x, s.f.y);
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
    int slices = axes.w;

    vec3 I = vec3(0.0);
    float T = 1.0;
    if (slices >= 2) {
        Resampled s0 = resample(0, c, r);
        vec3 g0 = vec3(0.0);
        bool have_g0 = false;
        float v[MAX_N];
        for (int k = 0; k + 1 < slices; k++) {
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
            for (int j = 0; j < n; j++) {
                float w = float(j) / float(n);
                v[j] = fma(w, s1.value - s0.value, s0.value);
            }
            oblique_cell(v, g0, g1, thr, I, T);
            s0 = s1;
            g0 = g1;
            have_g0 = shading;
        }
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
