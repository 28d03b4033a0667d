// Voxel fetch from a storage buffer of 32-bit words, in the stored type
// (the volume is never converted to float on the GPU). The includer
// declares `uint vol[]`.
#ifndef OCRAY_VOLUME_GLSL
#define OCRAY_VOLUME_GLSL

const int DTYPE_U8 = 0;
const int DTYPE_U16 = 1;
const int DTYPE_I16 = 2;
const int DTYPE_F32 = 3;

float voxel(int i, int dtype) {
    if (dtype == DTYPE_U8) {
        return float((vol[i >> 2] >> (8 * (i & 3))) & 0xffu);
    }
    if (dtype == DTYPE_U16) {
        return float((vol[i >> 1] >> (16 * (i & 1))) & 0xffffu);
    }
    if (dtype == DTYPE_I16) {
        uint h = (vol[i >> 1] >> (16 * (i & 1))) & 0xffffu;
        return float(int(h << 16) >> 16);
    }
    return uintBitsToFloat(vol[i]);
}

#endif
