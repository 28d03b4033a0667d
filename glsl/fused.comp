#version 450
// The fused fast path: the volume resident in a storage buffer, one
// invocation per ray marching every cell with the N samples in registers.
// Same maths as the CPU renderer (glsl/lib mirrors src/).

// N is a specialization constant: with the cell's sample arrays sized and
// its loops bounded by a constant, the compiler keeps them in registers.
layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
#include "lib/axis_march.glsl"

void main() {
    uvec2 gid = gl_GlobalInvocationID.xy;
    if (gid.x >= uint(region.z) || gid.y >= uint(region.w)) {
        return;
    }
    int c = region.x + int(gid.x);
    int r = region.y + int(gid.y);
    const int n = SPEC_N;
    const int corr = SPEC_MODE;
    const bool shading = SPEC_SHADING != 0;
    float thr = mode.w != 0 ? 1e-4 : 0.0;
    bool skipping = scaling.w != 0.0;
    int base = strides.w + c * strides.x + r * strides.y;

    vec3 I = vec3(0.0);
    float T = 1.0;
    float v0 = value_at(base + span_cells.x * strides.z);
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    float a[MAX_N];
    vec3 col[MAX_N];
    for (int m = span_cells.x; m < span_cells.y; m++) {
        float v1 = value_at(base + (m + 1) * strides.z);
        if (T < thr) {
            break;
        }
        if (skipping && tf_max_opacity(normalise(min(v0, v1)), normalise(max(v0, v1))) == 0.0) {
            v0 = v1;
            have_g0 = false;
            continue;
        }
        vec3 g1 = vec3(0.0);
        if (shading) {
            if (!have_g0) {
                g0 = gradient(c, r, m);
            }
            g1 = gradient(c, r, m + 1);
        }
        for (int j = 0; j < n; j++) {
            float w = float(j) / float(n);
            vec4 rgba = tf_eval(normalise(fma(w, v1 - v0, v0)));
            a[j] = rgba.a;
            col[j] = rgba.rgb;
            if (shading) {
                vec3 g = vec3(fma(w, g1.x - g0.x, g0.x), fma(w, g1.y - g0.y, g0.y), fma(w, g1.z - g0.z, g0.z));
                col[j] = shade(rgba.rgb, g, phong, DEPTH_LIGHT);
            }
        }
        correct_cell(corr, a, n, 1.0);
        for (int j = 0; j < n; j++) {
            if (T < thr) {
                break;
            }
            float wt = T * a[j];
            I = vec3(fma(wt, col[j].r, I.r), fma(wt, col[j].g, I.g), fma(wt, col[j].b, I.b));
            T = fma(-T, a[j], T); // one rounding: see src/cpu/tile.rs
        }
        v0 = v1;
        g0 = g1;
        have_g0 = shading;
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
