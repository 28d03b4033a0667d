// The slice pipeline's shared state: the frame's parameters (std140, the
// same block as glsl/fused.comp) and the per-dispatch push constants.
#ifndef OCRAY_SLICE_PARAMS_GLSL
#define OCRAY_SLICE_PARAMS_GLSL
#include "lib/math.glsl"

layout(std140, set = 0, binding = 0) uniform Params {
    ivec4 geo;      // image width, height, depth (slices), dtype (0 u8, 1 u16, 2 i16, 3 f32)
    ivec4 strides;  // slice words per ring slot, unused, unused, unused
    ivec4 region;   // x, y, width, height
    ivec4 mode;     // N, correction, shading, ert
    vec4 norm;      // lo, 1/(hi-lo), step (1 when hi == lo), tf point count
    vec4 scaling;   // slope, inter, scaled (1/0), skipping (1/0)
    vec4 phong;     // ka, kd, ks, shininess
    vec4 spacing;   // column, row, depth spacing
};

layout(push_constant) uniform Push {
    ivec4 slots;   // ring slots of slices (k - 1, k, k + 1, k + 2) relative to the dispatch; -1: none
    ivec4 cell;    // slice or cell index, gradient slot out / in (0/1), gradient slot of k + 1
#ifdef SLICE_TABLES
    ivec4 tab;     // the exact tables' range: lowest stored value, values in the range
#endif
};

// Slices hold whole image planes (image width × height) in view order:
// pixel (c, r) of a slice is word-packed voxel c + r·width.
layout(std430, set = 0, binding = 1) readonly buffer Slices { uint vol[]; };

#include "lib/volume.glsl"

float normalise(float v) {
    if (norm.z != 0.0) {
        return v > norm.x ? 1.0 : 0.0;
    }
    return clamp((v - norm.x) * norm.y, 0.0, 1.0);
}

// Index of pixel (c, r) of the slice in ring slot `slot`, in voxels.
int slice_index(int slot, int c, int r) {
    int dtype = geo.w;
    int per_word = dtype == DTYPE_U8 ? 4 : (dtype == DTYPE_F32 ? 1 : 2);
    return slot * strides.x * per_word + c + r * geo.x;
}

// Scaled value of pixel (c, r) of the slice in ring slot `slot`.
float slice_value(int slot, int c, int r) {
    float x = voxel(slice_index(slot, c, r), geo.w);
    return apply_scaling(scaling, x);
}

// Stored (unscaled) value of pixel (c, r) of an integer volume's slice.
int slice_stored(int slot, int c, int r) {
    return int(voxel(slice_index(slot, c, r), geo.w));
}

#endif
