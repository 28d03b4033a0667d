// One cell of an axis-view ray of an integer volume by the CPU's exact
// tables (src/tables/ builds them, src/gpu/tables.rs keeps them),
// shared by glsl/fused_tables.comp and glsl/composite_tables.comp. v0, v1
// are the cell's stored face values less the range's lowest, smin: sample
// j is classified by the q-table at the numerator (N - j)·v0 + j·v1
// (classic correction baked in), an empty cell is one lookup of the
// transparent runs, the CTF factor of a cell one lookup of the pair table,
// an unshaded cell of an 8-bit range one lookup of the pre-composited
// cells. The includer defines MAX_N and declares `vec4 qtab[]`,
// `int runs[]`, `float pairs[]`, `vec4 cells[]`.
#ifndef OCRAY_EXACT_CELL_GLSL
#define OCRAY_EXACT_CELL_GLSL
#include "lib/correction.glsl"
#include "lib/shading.glsl"
#include "lib/composite.glsl"

// A cell's faces, for the CTF solvers that fetch each opacity again from
// the q-table (cells of more than MAX_ARRAY_N samples).
struct ExactFaces {
    int v0;
    int v1;
};
#define EXACT_ALPHA(j) qtab[(n - (j)) * ctx.v0 + (j) * ctx.v1].a
CTF_SOLVERS(exact_ctf_p, exact_ctf_quadratic_p, ExactFaces, EXACT_ALPHA)

// Whether the TF is transparent over the cell's value range.
bool exact_empty(int v0, int v1, int smin) {
    return max(v0, v1) + smin <= runs[min(v0, v1)];
}

// Composites the whole pre-composited cell unless early termination falls
// inside it (then false: sample by sample), as src/cpu/tile/cells.rs does.
bool exact_whole_cell(int v0, int v1, int span, float thr, inout vec3 I, inout float T) {
    vec4 cell = cells[v0 * span + v1];
    float after = fma(-T, cell.a, T);
    if (after < thr) {
        return false;
    }
    I = vec3(fma(T, cell.r, I.r), fma(T, cell.g, I.g), fma(T, cell.b, I.b));
    T = after;
    return true;
}

// The cell sample by sample (g0, g1: the face gradients where shading);
// `use_pairs`: the CTF factor from the pair table.
void exact_samples(int n, int corr, bool shading, bool use_pairs, int v0, int v1, int span, vec3 g0, vec3 g1,
                   vec4 phong, float thr, inout vec3 I, inout float T) {
    // Classic is baked into the q-table.
    int mode = corr == MODE_CLASSIC ? MODE_NONE : corr;
    float p = 1.0;
    if (use_pairs) {
        p = pairs[v0 * span + v1];
    } else if (needs_factor(mode, n, 1.0) && n <= MAX_ARRAY_N) {
        float a[MAX_N];
        for (int j = 0; j < n; j++) {
            a[j] = qtab[(n - j) * v0 + j * v1].a;
        }
        p = cell_factor(mode, a, n, 1.0);
    } else if (needs_factor(mode, n, 1.0)) {
        ExactFaces f = ExactFaces(v0, v1);
        p = mode == MODE_CTF ? exact_ctf_p(f, n, 1.0) : exact_ctf_quadratic_p(f, n, 1.0);
    }
    for (int j = 0; j < n; j++) {
        if (T < thr) {
            break;
        }
        vec4 rgba = qtab[(n - j) * v0 + j * v1];
        vec3 rgb = shading ? shade(rgba.rgb, lerp_gradient(g0, g1, div_rn(float(j), float(n))), phong, DEPTH_LIGHT) : rgba.rgb;
        over(I, T, correct_sample(mode, rgba.a, n, 1.0, p), rgb);
    }
}

#endif
