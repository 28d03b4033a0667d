// The oblique slice pipeline's shared state: the frame's parameters, the
// push constants, and the layout of the buffers one dispatch hands the
// next. The includer defines OBLIQUE_PARAMS_BINDING.
#ifndef OCRAY_OBLIQUE_SLICES_GLSL
#define OCRAY_OBLIQUE_SLICES_GLSL
#include "lib/oblique_params.glsl"

layout(push_constant) uniform Push {
    ivec4 slots; // ring slots of lattice planes m - 1, m (view slice k), m + 1; -1: none
    ivec4 cell;  // view slice or cell k, resampled slot out (resample) or of slice k, resampled slot of slice k + 1
};

// Lengths of a slice along u and v.
int plane_nu() { return dims[axes.y]; }
int plane_nv() { return dims[axes.z]; }

// Resampled slices: per slot and ray two vec4s, (value, inside 1/0, lo,
// hi of the four taps) and (gradient x, y, z, 0).
uint resampled_index(int slot, uint px) {
    return (uint(slot) * uint(region.z * region.w) + px) * 2u;
}

#endif
