// Values of the lattice planes in the slice ring (each in its own (u, v)
// order, u fastest, in the stored type). The includer declares
// `uint vol[]` (the ring) and includes lib/oblique_slices.glsl.
#ifndef OCRAY_OBLIQUE_RING_GLSL
#define OCRAY_OBLIQUE_RING_GLSL
#include "lib/volume.glsl"

// Scaled value of lattice point (u, v) of the plane in ring slot `slot`.
float ring_value(int slot, int u, int v) {
    int dtype = dims.w;
    int per_word = dtype == DTYPE_U8 ? 4 : (dtype == DTYPE_F32 ? 1 : 2);
    return scaled(voxel(slot * layout_.x * per_word + u + v * plane_nu(), dtype));
}

#endif
