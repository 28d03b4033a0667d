#version 450
// Runs glsl/lib/correction.glsl on a table of cells, so a test can compare
// it with src/correction/ on the same inputs.
#define MAX_N 64
layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) buffer Cells { float cells[]; }; // count * n opacities, corrected in place
layout(std430, set = 0, binding = 1) readonly buffer Meta { ivec4 meta; };   // count, n, mode, L (float bits)

#include "lib/correction.glsl"

void main() {
    int i = int(gl_GlobalInvocationID.x);
    int count = meta.x, n = meta.y;
    if (i >= count) {
        return;
    }
    float a[MAX_N];
    for (int j = 0; j < n; j++) {
        a[j] = cells[i * n + j];
    }
    correct_cell(meta.z, a, n, intBitsToFloat(meta.w));
    for (int j = 0; j < n; j++) {
        cells[i * n + j] = a[j];
    }
}
