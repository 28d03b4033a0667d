#version 450
// The fused path for oblique views (SPEC 7): the volume resident in a
// storage buffer, one invocation per ray. Slice by slice in view order the
// ray's crossing is located in float64 (lib/camera.glsl), the slice
// resampled bilinearly (value, and the bilinear lattice gradient where
// shading; lib/resident_slices.glsl), and each cell between two resampled slices is marched with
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

// 1: shaded crossings read the gradient volume (glsl/gradient_volume.comp;
// 16-byte placeholders without it)
layout(constant_id = 6) const int SPEC_GRADVOL = 0;
layout(std430, set = 0, binding = 5) readonly buffer GradX { float gx[]; };
layout(std430, set = 0, binding = 6) readonly buffer GradY { float gy[]; };
layout(std430, set = 0, binding = 7) readonly buffer GradZ { float gz[]; };
#define GRADIENT_VOLUME
#include "lib/resident_slices.glsl"
#include "lib/sample_cell.glsl"

// Sample j of the cell between two resampled crossings.
float sample_value(int j, float v0, float v1, uint px) {
    float w = div_rn(float(j), float(SPEC_N));
    return fma(w, v1 - v0, v0);
}

// View slice k at pixel (c, r)'s crossing.
Resampled resample(int k, int c, int r) {
    return resample_at(plane_of(k), crossing(bases[k], steps.xy, steps.zw, c, r));
}

vec3 resampled_gradient(Resampled s, int k) {
    return resampled_gradient_at(s, plane_of(k));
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
