#version 450
// The fused path with the CPU's exact tables (integer volumes, axis views;
// src/cpu/classify.rs builds them, this reads them): sample j of the cell
// (v0, v1) is classified by the q-table at the numerator
// q = (N - j)·(v0 - smin) + j·(v1 - smin) (classic correction baked in),
// an empty cell is found by one lookup of the transparent runs, the CTF
// factor of a cell comes from the pair table, and unshaded cells of 8-bit
// ranges composite in one lookup of the pre-composited cell table. The
// same images as fused.comp within float32 rounding, and the same as the
// CPU's table path.

layout(constant_id = 0) const int SPEC_N = 1;
layout(constant_id = 1) const int SPEC_MODE = 0;    // correction mode
layout(constant_id = 2) const int SPEC_SHADING = 0; // 1: shading on
layout(constant_id = 3) const int SPEC_PAIRS = 0;   // 1: CTF factor from the pair table
layout(constant_id = 4) const int SPEC_CELLS = 0;   // 1: pre-composited cells (unshaded)
layout(constant_id = 5) const int SPEC_RUNS = 0;    // 1: transparent runs (skipping)
#define MAX_N SPEC_N
layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, set = 0, binding = 0) readonly buffer Volume { uint vol[]; };
layout(std430, set = 0, binding = 1) readonly buffer TfPoints { vec4 tf_points[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { vec4 out_px[]; };
layout(std430, set = 0, binding = 4) readonly buffer QTable { vec4 qtab[]; };
layout(std430, set = 0, binding = 5) readonly buffer Runs { int runs[]; };
layout(std430, set = 0, binding = 6) readonly buffer Pairs { float pairs[]; };
layout(std430, set = 0, binding = 7) readonly buffer Cells { vec4 cells[]; };
// smin (the range's lowest stored value), span (values in the range).
layout(push_constant) uniform Tables { ivec4 tab; };

#include "lib/axis_march.glsl"

int stored_at(int i) {
    return int(voxel(i, geo.w));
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
    int smin = tab.x, span = tab.y;
    int base = strides.w + c * strides.x + r * strides.y;

    vec3 I = vec3(0.0);
    float T = 1.0;
    int v0 = stored_at(base + span_cells.x * strides.z) - smin;
    vec3 g0 = vec3(0.0);
    bool have_g0 = false;
    float a[MAX_N];
    vec3 col[MAX_N];
    for (int m = span_cells.x; m < span_cells.y; m++) {
        int v1 = stored_at(base + (m + 1) * strides.z) - smin;
        if (T < thr) {
            break;
        }
        if (SPEC_RUNS != 0 && max(v0, v1) + smin <= runs[min(v0, v1)]) {
            v0 = v1;
            have_g0 = false;
            continue;
        }
        if (SPEC_CELLS != 0) {
            // The whole cell at once unless early termination falls inside
            // it (then sample by sample, below), as src/cpu/tile.rs does.
            vec4 cell = cells[v0 * span + v1];
            float after = fma(-T, cell.a, T);
            if (!(after < thr)) {
                I = vec3(fma(T, cell.r, I.r), fma(T, cell.g, I.g), fma(T, cell.b, I.b));
                T = after;
                v0 = v1;
                continue;
            }
        }
        vec3 g1 = vec3(0.0);
        if (shading) {
            if (!have_g0) {
                g0 = gradient(c, r, m);
            }
            g1 = gradient(c, r, m + 1);
        }
        for (int j = 0; j < n; j++) {
            vec4 rgba = qtab[(n - j) * v0 + j * v1];
            a[j] = rgba.a;
            col[j] = rgba.rgb;
            if (shading) {
                float w = float(j) / float(n);
                vec3 g = vec3(fma(w, g1.x - g0.x, g0.x), fma(w, g1.y - g0.y, g0.y), fma(w, g1.z - g0.z, g0.z));
                col[j] = shade(rgba.rgb, g, phong, DEPTH_LIGHT);
            }
        }
        if (SPEC_PAIRS != 0) {
            float p = pairs[v0 * span + v1];
            for (int j = 0; j < n; j++) {
                a[j] = clamp(p * a[j], 0.0, 1.0);
            }
        } else if (corr != MODE_CLASSIC) {
            // Classic is baked into the q-table.
            correct_cell(corr, a, n, 1.0);
        }
        for (int j = 0; j < n; j++) {
            if (T < thr) {
                break;
            }
            float wt = T * a[j];
            I = vec3(fma(wt, col[j].r, I.r), fma(wt, col[j].g, I.g), fma(wt, col[j].b, I.b));
            T = fma(-T, a[j], T);
        }
        v0 = v1;
        g0 = g1;
        have_g0 = shading;
    }
    out_px[gid.y * uint(region.z) + gid.x] = vec4(I, 1.0 - T);
}
