// SPEC 5's central differences of s within the slice pipeline's ring, for
// glsl/gradient.comp (a whole slice, per cell) and glsl/composite_tables.comp
// (a shaded cell's faces, batched). The includer includes
// lib/slice_params.glsl and lib/shading.glsl.
#ifndef OCRAY_SLICE_GRADIENT_GLSL
#define OCRAY_SLICE_GRADIENT_GLSL

// s at pixel (c, r) of the slice in ring slot `slot`.
float slice_s(int slot, int c, int r) {
    return normalise(slice_value(slot, c, r));
}

// The gradient at pixel (c, r) of the slice in ring slot `slot`, whose s
// is `here`, given whether the slices before and after it exist and their
// s there.
vec3 slice_gradient(int slot, int c, int r, bool has_prev, float before, float here, bool has_next, float after) {
    bool pc = c > 0, nc = c + 1 < geo.x, pr = r > 0, nr = r + 1 < geo.y;
    return vec3(
        gradient_component(pc, pc ? slice_s(slot, c - 1, r) : 0.0, here, nc, nc ? slice_s(slot, c + 1, r) : 0.0, spacing.x),
        gradient_component(pr, pr ? slice_s(slot, c, r - 1) : 0.0, here, nr, nr ? slice_s(slot, c, r + 1) : 0.0, spacing.y),
        gradient_component(has_prev, before, here, has_next, after, spacing.z));
}

#endif
