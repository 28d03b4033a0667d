// Accurate log1p and expm1 in float32 from exact arithmetic only: GLSL has
// neither, and GPUs' log/exp may be approximate near 1, where opacity
// correction needs them most. Every temporary is `precise`: the tricks
// below rely on IEEE rounding, which compilers may otherwise "simplify"
// ((1 + x) - 1 is not x).
#ifndef OCRAY_MATH_GLSL
#define OCRAY_MATH_GLSL

// a / b rounded as IEEE division rounds it, which the CPU's f32 maths
// does: Vulkan lets a shader's division be 2.5 ulp off, enough to move a
// sample value j/N of the way between two lattice values across a step of
// the TF or of `hi == lo`. One correction from the exact residual (an fma)
// rounds right but where a / b lies within a tiny fraction of an ulp of a
// rounding boundary, which ratios of small integers never do.
float div_rn(float a, float b) {
    precise float q = a / b;
    precise float r = fma(-q, b, a);
    precise float out_q = fma(r, 1.0 / b, q);
    return out_q;
}

// A stored value with the NIfTI slope and intercept applied where
// `scaling.z` is set (a Params block's row: slope, inter, on, ...):
// precise, a multiply and an add, never fused (SPEC 1's f32 value, as the
// CPU and the tables round it).
float apply_scaling(vec4 scaling, float x) {
    precise float v = scaling.x * x + scaling.y;
    return scaling.z != 0.0 ? v : x;
}

// fdlibm's split of ln 2: e * LN2_HI is exact for |e| < 2^8.
const float LN2_HI = 6.9313812256e-01;
const float LN2_LO = 9.0580006145e-06;

// log(1 + x) for x > -1.
precise float log1p_f(float x) {
    precise float u = 1.0 + x;
    if (u == 1.0) {
        return x;
    }
    if (u <= 0.0) {
        return -1.0 / 0.0; // -inf for x = -1
    }
    int e;
    precise float m = frexp(u, e); // u = m * 2^e, m in [0.5, 1)
    if (m < 0.70710678) {
        m *= 2.0;
        e -= 1;
    }
    precise float f = m - 1.0; // exact
    // The rounding of u = 1 + x, put back to first order.
    precise float c = (e == 0) ? (x - (u - 1.0)) / u : 0.0;
    precise float z = f / (2.0 + f);
    precise float z2 = z * z;
    precise float poly = 1.0 + z2 * (1.0 / 3.0 + z2 * (1.0 / 5.0 + z2 * (1.0 / 7.0 + z2 * (1.0 / 9.0 + z2 * (1.0 / 11.0 + z2 / 13.0)))));
    precise float fe = float(e);
    return fe * LN2_HI + (2.0 * z * poly + (fe * LN2_LO + c));
}

// exp(x) - 1: Kahan's method near 0 (the error of exp cancels), where
// u = exp(x) lies in [0.5, 2] and u - 1 is exact; farther out u - 1 is
// accurate as it is, and Kahan's quotient would not be (the rounding of
// u - 1 then shows through log1p(u - 1): 1e-5 at x = -7, the classic
// correction of an opaque sample at L > 1).
precise float expm1_f(float x) {
    if (x == 0.0) {
        return x;
    }
    if (abs(x) > 0.5) {
        return exp(x) - 1.0;
    }
    precise float u = exp(x);
    if (u == 1.0) {
        return x;
    }
    precise float um1 = u - 1.0;
    if (um1 == -1.0) {
        return -1.0;
    }
    if (isinf(u)) {
        return u;
    }
    return um1 * x / log1p_f(um1);
}

#endif
