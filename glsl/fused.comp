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
layout(std140, set = 0, binding = 3) uniform Params {
    ivec4 geo;      // image width, height, depth (slices), dtype (0 u8, 1 u16, 2 i16, 3 f32)
    ivec4 strides;  // column, row, depth strides (voxels), origin
    ivec4 region;   // x, y, width, height
    ivec4 mode;     // N, correction, shading, ert
    vec4 norm;      // lo, 1/(hi-lo), step (1 when hi == lo), tf point count
    vec4 scaling;   // slope, inter, scaled (1/0), skipping (1/0)
    vec4 phong;     // ka, kd, ks, shininess
    vec4 spacing;   // column, row, depth spacing
};

int tf_count() { return int(norm.w); }
float tf_pos(int k) { return tf_points[2 * k].x; }
vec4 tf_col(int k) { return tf_points[2 * k + 1]; }

#include "lib/tf.glsl"
#include "lib/correction.glsl"
#include "lib/shading.glsl"
#include "lib/volume.glsl"

// Normalised, clamped scalar of a value (SPEC 1).
float normalise(float v) {
    if (norm.z != 0.0) {
        return v > norm.x ? 1.0 : 0.0;
    }
    return clamp((v - norm.x) * norm.y, 0.0, 1.0);
}

float value_at(int i) {
    float x = voxel(i, geo.w);
    return scaling.z != 0.0 ? scaling.x * x + scaling.y : x;
}

float s_at(int c, int r, int m) {
    return normalise(value_at(strides.w + c * strides.x + r * strides.y + m * strides.z));
}

// Gradient (column, row, depth) of s at lattice point (c, r, m).
vec3 gradient(int c, int r, int m) {
    float here = s_at(c, r, m);
    bool pc = c > 0, nc = c + 1 < geo.x;
    bool pr = r > 0, nr = r + 1 < geo.y;
    bool pm = m > 0, nm = m + 1 < geo.z;
    return vec3(
        gradient_component(pc, pc ? s_at(c - 1, r, m) : 0.0, here, nc, nc ? s_at(c + 1, r, m) : 0.0, spacing.x),
        gradient_component(pr, pr ? s_at(c, r - 1, m) : 0.0, here, nr, nr ? s_at(c, r + 1, m) : 0.0, spacing.y),
        gradient_component(pm, pm ? s_at(c, r, m - 1) : 0.0, here, nm, nm ? s_at(c, r, m + 1) : 0.0, spacing.z));
}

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
    float v0 = value_at(base);
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    float a[MAX_N];
    vec3 col[MAX_N];
    for (int m = 0; m + 1 < geo.z; m++) {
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
