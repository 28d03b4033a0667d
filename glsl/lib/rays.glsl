// SPEC 10-12's per-ray views on the GPU: the frame's ray set-up and the
// plan of one ray from it, mirroring src/render/rays.rs
// (`RaySetup::direction`, `RaySetup::plan`, `IndexCuts::interval`)
// operation for operation, in float64 (lib/ray_plan.glsl: what a plan
// gives). Every temporary whose Rust counterpart is a separate multiply
// and add is `precise` (no fma contraction; Rust never fuses), and `fma`
// is written where Rust has `mul_add`. (Vulkan promises float64 division
// and sqrt only float32's precision; the devices we know round them
// correctly, and tests/vulkan.rs checks the plans against Rust's to
// 1e-12.) A ray is planned from the frame's camera alone, so each
// pipeline computes the same plans wherever it needs them (the fused march
// per invocation, the slice pipeline once a frame into a buffer). The
// includer defines RAYS_PARAMS_BINDING. Needs shaderFloat64.
#ifndef OCRAY_RAYS_GLSL
#define OCRAY_RAYS_GLSL

// The frame's ray set-up (std140; written by `frame::ray_params` in
// src/gpu/frame.rs). Doubles first: a dvec4 is 32-byte aligned.
layout(std140, set = 0, binding = RAYS_PARAMS_BINDING) uniform RayParams {
    dvec4 ray_dir;       // central direction d (x, y, z), perspective tau
    dvec4 ray_col;       // image column vector c, opacity unit distance u
    dvec4 ray_down;      // image down vector, unused
    dvec4 ray_eye;       // the eye E (perspective), unused
    dvec4 ray_spacing;   // physical spacing (x, y, z), the central direction's L (a background ray's)
    dvec4 ray_grid;      // orthographic: origin on c and on down, pixel spacings (dc, dr)
    dvec4 ray_crop[3];   // per axis: crop box lo, hi, unused, unused
    dvec4 ray_planes[6]; // per clip plane: n∘s (x, y, z), p·n
    ivec4 ray_dims;      // lattice X, Y, Z, principal axis a
    ivec4 ray_image;     // image width, height, perspective (1/0), viewer along +a (1/0)
    ivec4 ray_cuts;      // crop box (1/0), clip planes (0..6), unused, unused
};

#include "lib/ray_plan.glsl"

// Rays more nearly parallel to the slices than this are the background.
const double RAY_PARALLEL = 1e-9LF;

// glam's `normalize`: v · (1 / sqrt(v·v)), the dot product summed left to
// right.
dvec3 ray_normalize(dvec3 v) {
    precise double len2 = v.x * v.x + v.y * v.y + v.z * v.z;
    precise double rcp = 1.0LF / sqrt(len2);
    precise dvec3 out_v = v * rcp;
    return out_v;
}

// `RaySetup::direction`.
dvec3 ray_direction(int i, int j) {
    if (ray_image.z == 0) {
        return ray_dir.xyz;
    }
    double w = double(ray_image.x), h = double(ray_image.y);
    precise double x = (double(i) + 0.5LF - w / 2.0LF) * ray_dir.w;
    precise double y = (double(j) + 0.5LF - h / 2.0LF) * ray_dir.w;
    precise dvec3 v = ray_dir.xyz + x * ray_col.xyz + y * ray_down.xyz;
    return ray_normalize(v);
}

// `Oblique::ray_point`: a point of an orthographic ray (physical).
dvec3 ray_point(int i, int j) {
    precise double cc = ray_grid.x + double(i) * ray_grid.z;
    precise double rr = ray_grid.y + double(j) * ray_grid.w;
    precise dvec3 p = cc * ray_col.xyz + rr * ray_down.xyz;
    return p;
}

// Plane m lies in front of the eye (t >= 0) along a ray whose r_a is ra.
bool ray_in_front(int m, double ra) {
    int a = ray_dims.w;
    precise double num = double(m) * ray_spacing[a] - ray_eye[a];
    return ra > 0.0LF ? num >= 0.0LF : num <= 0.0LF;
}

// One half-space g0 + c·slope >= 0 of `IndexCuts::interval`.
void ray_cut(double g0, double slope, inout double lo, inout double hi) {
    if (slope > 0.0LF) {
        lo = max(lo, -g0 / slope);
    } else if (slope < 0.0LF) {
        hi = min(hi, -g0 / slope);
    } else if (g0 < 0.0LF) {
        lo = ray_inf();
    }
}

// `IndexCuts::interval`: the c whose points q0 + c·dq survive the cuts.
dvec2 ray_cut_interval(dvec3 q0, dvec3 dq) {
    double lo = -ray_inf(), hi = ray_inf();
    if (ray_cuts.x != 0) {
        for (int a = 0; a < 3; a++) {
            precise double below = q0[a] - ray_crop[a].x;
            precise double above = ray_crop[a].y - q0[a];
            ray_cut(below, dq[a], lo, hi);
            ray_cut(above, -dq[a], lo, hi);
        }
    }
    for (int k = 0; k < ray_cuts.y; k++) {
        dvec3 n = ray_planes[k].xyz;
        precise double g0 = n.x * q0.x + n.y * q0.y + n.z * q0.z - ray_planes[k].w;
        precise double slope = n.x * dq.x + n.y * dq.y + n.z * dq.z;
        ray_cut(g0, slope, lo, hi);
    }
    return dvec2(lo, hi);
}

// `RaySetup::plan` of pixel (i, j).
RayPlan ray_plan(int i, int j) {
    int a = ray_dims.w;
    int n_a = ray_dims[a];
    dvec3 s = ray_spacing.xyz;
    dvec3 r = ray_direction(i, j);
    RayPlan p;
    p.m0 = 0;
    p.step = 1;
    p.cells = 0;
    p.q0 = dvec3(0.0LF);
    p.dq = dvec3(0.0LF);
    p.l = ray_spacing.w;
    p.light = r;
    p.keep = dvec2(-ray_inf(), ray_inf());
    dvec3 origin;
    if (ray_image.z == 0) {
        origin = ray_point(i, j);
        bool positive = ray_image.w != 0;
        p.m0 = positive ? 0 : n_a - 1;
        p.step = positive ? 1 : -1;
        p.cells = max(n_a - 1, 0);
    } else {
        double ra = r[a];
        if (abs(ra) < RAY_PARALLEL) {
            return p;
        }
        origin = ray_eye.xyz;
        int last = n_a - 1;
        double guess = clamp(ray_eye[a] / s[a], -1.0LF, double(last) + 1.0LF);
        if (ra > 0.0LF) {
            int m = int(ceil(guess));
            while (m > 0 && ray_in_front(m - 1, ra)) {
                m--;
            }
            while (m <= last && !ray_in_front(m, ra)) {
                m++;
            }
            m = max(m, 0);
            p.m0 = min(m, max(last, 0));
            p.step = 1;
            p.cells = max(last - m, 0);
        } else {
            int m = int(floor(guess));
            while (m < last && ray_in_front(m + 1, ra)) {
                m++;
            }
            while (m >= 0 && !ray_in_front(m, ra)) {
                m--;
            }
            m = min(m, last);
            p.m0 = max(m, 0);
            p.step = -1;
            p.cells = max(m, 0);
        }
    }
    precise double t0 = (double(p.m0) * s[a] - origin[a]) / r[a];
    precise dvec3 q0 = (origin + t0 * r) / s;
    // One plane on: t grows by s_a / |r_a|.
    precise double dt = s[a] / abs(r[a]);
    precise dvec3 dq = dt * r / s;
    p.q0 = q0;
    p.dq = dq;
    p.l = dt / ray_col.w;
    if (ray_cuts.x != 0 || ray_cuts.y != 0) {
        p.keep = ray_cut_interval(q0, dq);
    }
    return p;
}

#endif
