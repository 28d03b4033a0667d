// One cell of an oblique ray (SPEC 7), shared by the fused and the slice
// pipeline: classify the N sample values, correct with the view's cell
// length L, shade along the view direction with the gradient interpolated
// between the faces, composite front to back with early termination
// before every sample. Mirrors src/cpu/oblique.rs. The includer defines
// SPEC_N, SPEC_MODE, SPEC_SHADING, MAX_N and the TF accessors, and
// includes lib/oblique_params.glsl.
#ifndef OCRAY_OBLIQUE_CELL_GLSL
#define OCRAY_OBLIQUE_CELL_GLSL
#include "lib/tf.glsl"
#include "lib/correction.glsl"
#include "lib/shading.glsl"

void oblique_cell(float v[MAX_N], vec3 g0, vec3 g1, float thr, inout vec3 I, inout float T) {
    const int n = SPEC_N;
    const bool shading = SPEC_SHADING != 0;
    float a[MAX_N];
    vec3 col[MAX_N];
    for (int j = 0; j < n; j++) {
        vec4 rgba = tf_eval(normalise(v[j]));
        a[j] = rgba.a;
        col[j] = rgba.rgb;
        if (shading) {
            float w = float(j) / float(n);
            vec3 g = vec3(fma(w, g1.x - g0.x, g0.x), fma(w, g1.y - g0.y, g0.y), fma(w, g1.z - g0.z, g0.z));
            col[j] = shade(rgba.rgb, g, phong, light.xyz);
        }
    }
    correct_cell(SPEC_MODE, a, n, spacing.w);
    for (int j = 0; j < n; j++) {
        if (T < thr) {
            break;
        }
        float wt = T * a[j];
        I = vec3(fma(wt, col[j].r, I.r), fma(wt, col[j].g, I.g), fma(wt, col[j].b, I.b));
        T = fma(-T, a[j], T); // one rounding, as src/cpu/kernels.rs
    }
}

#endif
