// Opacity correction (SPEC 4), mirroring src/correction.rs (f32 path).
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

float ctf_quadratic_p(float a[MAX_N], int n, float L) {
    float e1 = 0.0, e2 = 0.0;
    for (int j = 0; j < n; j++) {
        e2 = fma(e1, a[j], e2);
        e1 += a[j];
    }
    if (e1 <= 0.0) {
        return 0.0;
    }
    float A = entry_target(a[0], L);
    float d = e1 * e1 - 4.0 * e2 * A;
    if (d < 0.0) {
        return e1 / (2.0 * e2);
    }
    return 2.0 * A / (e1 + sqrt(d));
}

float ctf_p(float a[MAX_N], int n, float L) {
    float a1 = a[0];
    if (a1 <= 0.0) {
        return 0.0;
    }
    float amax = 0.0, e1 = 0.0;
    for (int j = 0; j < n; j++) {
        amax = max(amax, a[j]);
        e1 += a[j];
    }
    float upper = 1.0 / amax;
    if (a1 >= 1.0) {
        return upper;
    }
    if (n == 1 && L == 1.0) {
        return 1.0;
    }
    float target = L * log1p_f(-a1);
    float lo = 0.0, hi = upper;
    float p = ctf_quadratic_p(a, n, L);
    if (!(p > 0.0 && p < upper)) {
        p = min(entry_target(a1, L) / e1, upper);
    }
    for (int it = 0; it < 40; it++) {
        float v = -target, d = 0.0;
        for (int j = 0; j < n; j++) {
            float pa = p * a[j];
            v += log1p_f(-pa);
            d -= a[j] / (1.0 - pa);
        }
        if (v == 0.0) {
            return p;
        }
        if (v > 0.0) {
            lo = p;
        } else {
            hi = p;
        }
        float next = p - v / d;
        if (!(next > lo && next < hi) || isinf(next) || isnan(next)) {
            next = 0.5 * (lo + hi);
        }
        if (abs(next - p) <= 2e-7 * p || hi - lo <= 2e-7 * hi) {
            return next;
        }
        p = next;
    }
    return p;
}

// Corrects a cell of length L in place (N = 1 and L = 1: the identity).
void correct_cell(int mode, inout float a[MAX_N], int n, float L) {
    if (n < 1 || (n == 1 && L == 1.0) || mode == MODE_NONE) {
        return;
    }
    if (mode == MODE_CLASSIC) {
        float e = L / float(n);
        for (int j = 0; j < n; j++) {
            a[j] = classic_alpha(a[j], e);
        }
        return;
    }
    float p = (mode == MODE_CTF) ? ctf_p(a, n, L) : ctf_quadratic_p(a, n, L);
    for (int j = 0; j < n; j++) {
        a[j] = clamp(p * a[j], 0.0, 1.0);
    }
}

#endif
