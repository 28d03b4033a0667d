// Shading (SPEC 5): central differences and two-sided Blinn-Phong with a
// headlight along the unit vector l; mirrors src/shading.rs and
// src/cpu/kernels.rs.
#ifndef OCRAY_SHADING_GLSL
#define OCRAY_SHADING_GLSL

const float FLAT_GRADIENT = 1e-6;

// One gradient component from the neighbours (has_prev / has_next say
// whether they exist).
float gradient_component(bool has_prev, float prev, float here, bool has_next, float next, float h) {
    if (has_prev && has_next) {
        return (next - prev) / (2.0 * h);
    }
    if (has_next) {
        return (next - here) / h;
    }
    if (has_prev) {
        return (here - prev) / h;
    }
    return 0.0;
}

float pow_shininess(float x, float e) {
    if (e == 20.0) {
        float x2 = x * x;
        float x4 = x2 * x2;
        float x16 = x4 * x4 * x4 * x4;
        return x16 * x4;
    }
    return pow(x, e);
}

// d^e where it is at least 2^-100, else 0 (mirrors specular_cut and
// specular_power in src/shading.rs): the term dropped is far below a
// colour's last bit, and smaller powers pass through subnormals.
float specular_power(float d, float e) {
    // An if, not a select: a select evaluates exp2 for every sample.
    float cut = 0.03125;
    if (e != 20.0) {
        cut = exp2(-100.0 / e);
    }
    float p = pow_shininess(max(d, cut), e);
    return d < cut ? 0.0 : p;
}

// The axis views' light in their (column, row, depth) gradient
// components: |fma(gx, 0, fma(gy, 0, gz))| is |gz| exactly.
const vec3 DEPTH_LIGHT = vec3(0.0, 0.0, 1.0);

// g: gradient, l: unit light and view direction, in the same components;
// phong = (ka, kd, ks, shininess).
vec3 shade(vec3 rgb, vec3 g, vec4 phong, vec3 l) {
    float len = sqrt(g.x * g.x + g.y * g.y + g.z * g.z);
    if (len < FLAT_GRADIENT) {
        return rgb * (phong.x + phong.y);
    }
    float d = min(abs(fma(g.x, l.x, fma(g.y, l.y, g.z * l.z))) / len, 1.0);
    float diff = fma(phong.y, d, phong.x);
    float spec = phong.z * specular_power(d, phong.w);
    return vec3(fma(rgb.r, diff, spec), fma(rgb.g, diff, spec), fma(rgb.b, diff, spec));
}

#endif
