// One cell of a ray by the paper's per-sample path, shared by the axis
// views' glsl/fused.comp and glsl/composite.comp and the oblique views'
// glsl/fused_oblique.comp and glsl/oblique_composite.comp (SPEC 7; mirrors
// src/cpu/oblique/): the TF at each of the N samples, the correction
// with the cell's length L (1 for axis views), Phong shading along the
// light `light` with the gradient interpolated between the faces,
// compositing front to back with early termination before every sample. Sample by sample: no array of the cell's colours;
// the CTF modes keep the N opacities for the factor (up to MAX_ARRAY_N;
// beyond, the solver evaluates each again) and evaluate the TF again for
// the colours (the same values). The includer defines MAX_N,
// the TF accessors, `float normalise(float)` and
// `float sample_value(int j, float v0, float v1, uint px)` (sample j's raw
// value in the cell (v0, v1) of pixel px). `sample_cell_kept` takes the
// samples [kept.x, kept.y) that a crop box or clip planes keep (SPEC 11):
// the others are transparent before the correction.
#ifndef OCRAY_SAMPLE_CELL_GLSL
#define OCRAY_SAMPLE_CELL_GLSL
#include "lib/tf.glsl"
#include "lib/correction.glsl"
#include "lib/shading.glsl"
#include "lib/composite.glsl"

float sample_value(int j, float v0, float v1, uint px);

// A cell's faces and pixel, for the CTF solvers that evaluate each
// opacity again (cells of more than MAX_ARRAY_N samples).
struct SampleFaces {
    float v0;
    float v1;
    uint px;
    ivec2 kept;
};
// Sample j's opacity, 0 where it is cut away.
#define SAMPLE_ALPHA(j) \
    (((j) >= ctx.kept.x && (j) < ctx.kept.y) ? tf_eval(normalise(sample_value((j), ctx.v0, ctx.v1, ctx.px))).a : 0.0)
CTF_SOLVERS(sample_ctf_p, sample_ctf_quadratic_p, SampleFaces, SAMPLE_ALPHA)

void sample_cell_kept(int n, int corr, bool shading, float v0, float v1, uint px, ivec2 kept, vec3 g0, vec3 g1,
                      vec4 phong, float L, vec3 light, float thr, inout vec3 I, inout float T) {
    float p = 1.0;
    if (needs_factor(corr, n, L) && n <= MAX_ARRAY_N) {
        float a[MAX_N];
        for (int j = 0; j < n; j++) {
            a[j] = (j >= kept.x && j < kept.y) ? tf_eval(normalise(sample_value(j, v0, v1, px))).a : 0.0;
        }
        p = cell_factor(corr, a, n, L);
    } else if (needs_factor(corr, n, L)) {
        SampleFaces f = SampleFaces(v0, v1, px, kept);
        p = corr == MODE_CTF ? sample_ctf_p(f, n, L) : sample_ctf_quadratic_p(f, n, L);
    }
    for (int j = 0; j < n; j++) {
        if (T < thr) {
            break;
        }
        vec4 rgba = tf_eval(normalise(sample_value(j, v0, v1, px)));
        float a = (j >= kept.x && j < kept.y) ? rgba.a : 0.0;
        vec3 rgb = shading ? shade(rgba.rgb, lerp_gradient(g0, g1, div_rn(float(j), float(n))), phong, light) : rgba.rgb;
        over(I, T, correct_sample(corr, a, n, L, p), rgb);
    }
}

// Every sample kept (n is a constant where the callers pass one, so the
// test folds away).
void sample_cell(int n, int corr, bool shading, float v0, float v1, uint px, vec3 g0, vec3 g1, vec4 phong,
                 float L, vec3 light, float thr, inout vec3 I, inout float T) {
    sample_cell_kept(n, corr, shading, v0, v1, px, ivec2(0, n), g0, g1, phong, L, light, thr, I, T);
}

#endif
