// Opacity correction (SPEC 4), mirroring src/correction/ (the f32 path: solve.rs, fast.rs).
// Cells are passed as the first n entries of a float[MAX_N] array, entry
// sample first; L is the cell's length in unit steps (1 for axis views,
// SPEC 7's L for oblique ones).
#ifndef OCRAY_CORRECTION_GLSL
#define OCRAY_CORRECTION_GLSL
#include "lib/math.glsl"

#ifndef MAX_N
#define MAX_N 64
#endif

const int MODE_NONE = 0;
const int MODE_CLASSIC = 1;
const int MODE_CTF_QUADRATIC = 2;
const int MODE_CTF = 3;

float classic_alpha(float a, float exponent) {
    if (a <= 0.0) {
        return 0.0;
    }
    if (a >= 1.0) {
        return 1.0;
    }
    return clamp(-expm1_f(log1p_f(-a) * exponent), 0.0, 1.0);
}

// A = 1 - (1 - a1)^L (exactly a1 when L = 1).
float entry_target(float a1, float L) {
    if (L == 1.0) {
        return a1;
    }
    return -expm1_f(L * log1p_f(-a1));
}

// The CTF factor solvers, one body for every way a shader holds a cell's
// opacities: CTF_SOLVERS(P, QP, CTX, ALPHA) defines
// `float QP(CTX ctx, int n, float L)` (the quadratic estimate) and
// `float P(CTX ctx, int n, float L)` (safeguarded Newton on the exact
// equation), opacity j being the expression ALPHA(j) of ctx, n and j.
// ctf_quadratic_p / ctf_p below take an array; lib/exact_cell.glsl and
// lib/sample_cell.glsl define forms that fetch each opacity again, so a
// cell of many samples holds no array of N (see MAX_ARRAY_N).
#define CTF_SOLVERS(P, QP, CTX, ALPHA) \
float QP(CTX ctx, int n, float L) { \
    float e1 = 0.0, e2 = 0.0; \
    for (int j = 0; j < n; j++) { \
        float aj = ALPHA(j); \
        e2 = fma(e1, aj, e2); \
        e1 += aj; \
    } \
    if (e1 <= 0.0) { \
        return 0.0; \
    } \
    float A = entry_target(ALPHA(0), L); \
    float d = e1 * e1 - 4.0 * e2 * A; \
    if (d < 0.0) { \
        return e1 / (2.0 * e2); \
    } \
    return 2.0 * A / (e1 + sqrt(d)); \
} \
float P(CTX ctx, int n, float L) { \
    float a1 = ALPHA(0); \
    if (a1 <= 0.0) { \
        return 0.0; \
    } \
    float amax = 0.0, e1 = 0.0; \
    for (int j = 0; j < n; j++) { \
        float aj = ALPHA(j); \
        amax = max(amax, aj); \
        e1 += aj; \
    } \
    float upper = 1.0 / amax; \
    if (a1 >= 1.0) { \
        return upper; \
    } \
    if (n == 1 && L == 1.0) { \
        return 1.0; \
    } \
    float target = L * log1p_f(-a1); \
    float lo = 0.0, hi = upper; \
    float p = QP(ctx, n, L); \
    if (!(p > 0.0 && p < upper)) { \
        p = min(entry_target(a1, L) / e1, upper); \
    } \
    for (int it = 0; it < 40; it++) { \
        float v = -target, d = 0.0; \
        for (int j = 0; j < n; j++) { \
            float aj = ALPHA(j); \
            float pa = p * aj; \
            v += log1p_f(-pa); \
            d -= aj / (1.0 - pa); \
        } \
        if (v == 0.0) { \
            return p; \
        } \
        if (v > 0.0) { \
            lo = p; \
        } else { \
            hi = p; \
        } \
        float next = p - v / d; \
        if (!(next > lo && next < hi) || isinf(next) || isnan(next)) { \
            next = 0.5 * (lo + hi); \
        } \
        if (abs(next - p) <= 2e-7 * p || hi - lo <= 2e-7 * hi) { \
            return next; \
        } \
        p = next; \
    } \
    return p; \
}

// Cells of up to this many samples keep their opacities in an array (in
// registers); larger ones fetch each again (no array spilled to memory).
const int MAX_ARRAY_N = 16;

#define CTF_ARRAY_ALPHA(j) ctx[j]
CTF_SOLVERS(ctf_p, ctf_quadratic_p, float[MAX_N], CTF_ARRAY_ALPHA)

// Whether a cell's correction needs its factor p from all its samples
// (the CTF modes; N = 1 and L = 1 is the identity).
bool needs_factor(int mode, int n, float L) {
    return (mode == MODE_CTF || mode == MODE_CTF_QUADRATIC) && n >= 1 && !(n == 1 && L == 1.0);
}

// The CTF factor p of a cell (needs_factor true).
float cell_factor(int mode, float a[MAX_N], int n, float L) {
    return (mode == MODE_CTF) ? ctf_p(a, n, L) : ctf_quadratic_p(a, n, L);
}

// One sample's corrected opacity, `p` the cell's factor where
// needs_factor (else unused): what correct_cell does to each sample, so a
// shader can correct and composite sample by sample with no array of the
// cell's colours.
float correct_sample(int mode, float a, int n, float L, float p) {
    if (n < 1 || (n == 1 && L == 1.0) || mode == MODE_NONE) {
        return a;
    }
    if (mode == MODE_CLASSIC) {
        return classic_alpha(a, div_rn(L, float(n)));
    }
    return clamp(p * a, 0.0, 1.0);
}

// Corrects a cell of length L in place (N = 1 and L = 1: the identity).
void correct_cell(int mode, inout float a[MAX_N], int n, float L) {
    float p = needs_factor(mode, n, L) ? cell_factor(mode, a, n, L) : 1.0;
    for (int j = 0; j < n; j++) {
        a[j] = correct_sample(mode, a[j], n, L, p);
    }
}

#endif
