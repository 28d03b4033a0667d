// SPEC 12's projection modes on the GPU, mirroring src/cpu/rays.rs: the
// running reduction of a ray's kept samples (the largest, the smallest
// normalised value, or their sum in float64 and count, front to back in
// the CPU's order), the lossless cell skip, and the pixel TF(s*) as
// (a·r, a·g, a·b, a). The includer defines `float normalise(float)`, the
// TF accessors, and `float sample_value(int j, float v0, float v1, uint px)`
// (lib/sample_cell.glsl's).
#ifndef OCRAY_RAYS_BLEND_GLSL
#define OCRAY_RAYS_BLEND_GLSL
#include "lib/tf.glsl"

const int BLEND_COMPOSITE = 0;
const int BLEND_MIP = 1;
const int BLEND_MINIP = 2;
const int BLEND_AVERAGE = 3;

// A margin on normalised scalars that covers float32 interpolation
// overshooting its taps by an ulp or two (SKIP_MARGIN in src/cpu/rays.rs).
const float BLEND_SKIP_MARGIN = 1e-6;

// A ray's reduction so far.
struct Reduction {
    float best;  // the largest (mip) or smallest (minip) s; valid where count > 0
    uint count;  // kept samples so far
    double sum;  // their sum (average)
};

Reduction reduction_start() {
    return Reduction(0.0, 0u, 0.0LF);
}

// True when a cell whose samples lie in [s_lo, s_hi] cannot change the
// reduction (mip: not above the maximum, minip: not below the minimum).
bool reduction_skips(int blend, Reduction red, float s_lo, float s_hi) {
    if (red.count == 0u) {
        return false;
    }
    if (blend == BLEND_MIP) {
        return s_hi + BLEND_SKIP_MARGIN < red.best;
    }
    if (blend == BLEND_MINIP) {
        return s_lo - BLEND_SKIP_MARGIN > red.best;
    }
    return false;
}

// True once nothing further can change a mip (1) or minip (0).
bool reduction_done(int blend, Reduction red) {
    if (red.count == 0u) {
        return false;
    }
    return (blend == BLEND_MIP && red.best >= 1.0) || (blend == BLEND_MINIP && red.best <= 0.0);
}

// Adds the kept samples [kept.x, kept.y) of the cell (v0, v1) of pixel px.
void reduce_cell(int blend, int n, float v0, float v1, uint px, ivec2 kept, inout Reduction red) {
    for (int j = kept.x; j < kept.y; j++) {
        float s = normalise(sample_value(j, v0, v1, px));
        red.sum += double(s);
        red.best = red.count == 0u ? s : (blend == BLEND_MINIP ? min(red.best, s) : max(red.best, s));
        red.count++;
    }
}

// The pixel: TF(s*) with its colour weighted by its own opacity; no
// sample: (0, 0, 0, 0).
vec4 reduction_pixel(int blend, Reduction red) {
    if (red.count == 0u) {
        return vec4(0.0);
    }
    float v = blend == BLEND_AVERAGE ? float(red.sum / double(red.count)) : red.best;
    vec4 c = tf_eval(clamp(v, 0.0, 1.0));
    return vec4(c.a * c.r, c.a * c.g, c.a * c.b, c.a);
}

// Sort-last partials (RenderParams::partial): the raw reduction,
// (s* or 0 where nothing was kept, count, 0, 0) for mip and minip and
// (sum, count, 0, 0) for average, combined across slabs on the CPU.
vec4 reduction_partial(int blend, Reduction red) {
    float v = blend == BLEND_AVERAGE ? float(red.sum) : (red.count == 0u ? 0.0 : red.best);
    return vec4(v, float(red.count), 0.0, 0.0);
}

// The output of a ray: its pixel, or its partial where `partial`.
vec4 reduction_out(int blend, Reduction red, bool partial) {
    return partial ? reduction_partial(blend, red) : reduction_pixel(blend, red);
}

// The reduction in an accumulation slot (bits, so nothing on the way
// rounds or flushes): (best, count, sum low word, sum high word).
Reduction reduction_load(uvec4 slot) {
    return Reduction(uintBitsToFloat(slot.x), slot.y, packDouble2x32(slot.zw));
}

uvec4 reduction_store(Reduction red) {
    return uvec4(floatBitsToUint(red.best), red.count, unpackDouble2x32(red.sum));
}

#endif
