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
#include "lib/composite.glsl"

void oblique_cell(float v[MAX_N], vec3 g0, vec3 g1, float thr, inout vec3 I, inout float T) {
    const int n = SPEC_N;
    const bool shading = SPEC_SHADING != 0;
    float L = spacing.w;
    // Sample by sample (no array of the cell's colours); the CTF modes
    // keep the N opacities for the factor.
    float p = 1.0;
    if (needs_factor(SPEC_MODE, n, L)) {
        float a[MAX_N];
        for (int j = 0; j < n; j++) {
            a[j] = tf_eval(normalise(v[j])).a;
        }
        p = cell_factor(SPEC_MODE, a, n, L);
    }
    for (int j = 0; j < n; j++) {
        if (T < thr) {
            break;
        }
        vec4 rgba = tf_eval(normalise(v[j]));
        vec3 rgb = shading ? shade(rgba.rgb, lerp_gradient(g0, g1, float(j) / float(n)), phong, light.xyz) : rgba.rgb;
        over(I, T, correct_sample(SPEC_MODE, rgba.a, n, L, p), rgb); // one rounding, as src/cpu/kernels.rs
    }
}

#endif
