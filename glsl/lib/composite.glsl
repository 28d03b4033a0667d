// Front-to-back compositing of one sample and the linear interpolation of
// the face gradients, shared by every axis-view march (pure functions).
#ifndef OCRAY_COMPOSITE_GLSL
#define OCRAY_COMPOSITE_GLSL

// (I, T) over one sample of opacity a and colour rgb: one rounding per
// channel and for T (see src/cpu/kernels.rs).
void over(inout vec3 I, inout float T, float a, vec3 rgb) {
    float wt = T * a;
    I = vec3(fma(wt, rgb.r, I.r), fma(wt, rgb.g, I.g), fma(wt, rgb.b, I.b));
    T = fma(-T, a, T);
}

// g0 + w·(g1 - g0) per component, one rounding each.
vec3 lerp_gradient(vec3 g0, vec3 g1, float w) {
    return vec3(fma(w, g1.x - g0.x, g0.x), fma(w, g1.y - g0.y, g0.y), fma(w, g1.z - g0.z, g0.z));
}

#endif
