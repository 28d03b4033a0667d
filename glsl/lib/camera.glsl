// SPEC 7's oblique camera on the GPU: the crossing of a ray with a slice,
// the inside test, the taps and the bilinear interpolation, mirroring
// src/render/camera.rs (`crossing`, `inside`, `tap`, `bilinear`) operation
// for operation. Crossings are float64 (a float32 one is off by ~1e-5
// index units on a 256-voxel slice); only the weights go to float32.
// Needs shaderFloat64 (doubles are core GLSL 4.50).
#ifndef OCRAY_CAMERA_GLSL
#define OCRAY_CAMERA_GLSL

// Crossings this far (index units) outside a slice count as inside.
const double SLICE_EPS = 1e-5LF;

// (u, v) = base + i·step_col + j·step_row, the shared formula.
dvec2 crossing(dvec2 base, dvec2 step_col, dvec2 step_row, int i, int j) {
    double di = double(i), dj = double(j);
    return dvec2(fma(di, step_col.x, fma(dj, step_row.x, base.x)), fma(di, step_col.y, fma(dj, step_row.y, base.y)));
}

// True when x lies on an axis of n points, up to SLICE_EPS.
bool inside(double x, int n) {
    return x >= -SLICE_EPS && x <= double(n - 1) + SLICE_EPS;
}

// The lower lattice index of a clamped coordinate on an axis of n >= 1
// points (at most n - 2 where n >= 2) and its float32 weight.
int tap_index(double x, int n) {
    double c = clamp(x, 0.0LF, double(n - 1));
    return min(int(floor(c)), max(n - 2, 0));
}

float tap_weight(double x, int n, int i0) {
    double c = clamp(x, 0.0LF, double(n - 1));
    return float(c - double(i0));
}

// Bilinear interpolation (v10 one step along u, v01 one along v), the
// shared float32 order.
float bilinear(float v00, float v10, float v01, float v11, float fu, float fv) {
    float a = fma(fu, v10 - v00, v00);
    float b = fma(fu, v11 - v01, v01);
    return fma(fv, b - a, a);
}

vec3 bilinear3(vec3 g00, vec3 g10, vec3 g01, vec3 g11, float fu, float fv) {
    return vec3(bilinear(g00.x, g10.x, g01.x, g11.x, fu, fv), bilinear(g00.y, g10.y, g01.y, g11.y, fu, fv),
                bilinear(g00.z, g10.z, g01.z, g11.z, fu, fv));
}

#endif
