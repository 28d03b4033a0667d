// A lattice plane of the resident volume resampled at a ray's float64
// crossing, shared by the fused oblique (glsl/fused_oblique.comp) and
// per-ray (glsl/fused_rays.comp) marches: the inside test, the taps, the
// bilinear value and the taps' range, and the bilinear lattice gradient
// (SPEC 5, 7). Same maths as src/cpu/oblique/ and src/cpu/rays.rs. The
// includer declares `uint vol[]` and includes lib/oblique_params.glsl; one
// that defines GRADIENT_VOLUME declares `float gx[], gy[], gz[]` and
// SPEC_GRADVOL (1: the whole lattice's gradients are in them).
#ifndef OCRAY_RESIDENT_SLICES_GLSL
#define OCRAY_RESIDENT_SLICES_GLSL
#include "lib/volume.glsl"
#include "lib/camera.glsl"
#include "lib/shading.glsl"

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

// The resampling of lattice plane m at the crossing uv (its u, v index
// coordinates, float64).
Resampled resample_at(int m, dvec2 uv) {
    Resampled s;
    s.inside = false;
    s.value = 0.0;
    s.lo = 0.0;
    s.hi = 0.0;
    s.tap = ivec2(0);
    s.f = vec2(0.0);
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
    int b = local_plane(m) * st[axes.x] + iu * su + iv * sv;
    float v00 = value_at(b), v10 = value_at(b + du), v01 = value_at(b + dv), v11 = value_at(b + du + dv);
    s.value = bilinear(v00, v10, v01, v11, s.f.x, s.f.y);
    s.lo = min(min(v00, v10), min(v01, v11));
    s.hi = max(max(v00, v10), max(v01, v11));
    return s;
}

// The gradient at a crossing of lattice plane m: bilinear in the lattice
// gradients of its four taps (per component, so the order of the
// components does not matter). (Sharing one 20-value stencil between the
// taps measured slower on lavapipe than four 7-value ones.)
vec3 resampled_gradient_at(Resampled s, int m) {
    Axes ax = slice_axes();
    int u0 = s.tap.x, v0 = s.tap.y;
    int u1 = min(u0 + 1, ax.len.x - 1), v1 = min(v0 + 1, ax.len.y - 1);
#ifdef GRADIENT_VOLUME
    // The whole lattice resident: its gradients read from the gradient
    // volume, already in (x, y, z) components (the same differences, and
    // the bilinear weights act per component).
    if (SPEC_GRADVOL != 0) {
        int b = local_plane(m) * ax.stride.z;
        ivec4 i = b + ivec4(u0, u1, u0, u1) * ax.stride.x + ivec4(v0, v0, v1, v1) * ax.stride.y;
        return bilinear3(vec3(gx[i.x], gy[i.x], gz[i.x]), vec3(gx[i.y], gy[i.y], gz[i.y]),
                         vec3(gx[i.z], gy[i.z], gz[i.z]), vec3(gx[i.w], gy[i.w], gz[i.w]), s.f.x, s.f.y);
    }
#endif
    vec3 g00 = lattice_gradient(ax, u0, v0, m);
    vec3 g10 = lattice_gradient(ax, u1, v0, m);
    vec3 g01 = lattice_gradient(ax, u0, v1, m);
    vec3 g11 = lattice_gradient(ax, u1, v1, m);
    return to_xyz(bilinear3(g00, g10, g01, g11, s.f.x, s.f.y));
}

#endif
