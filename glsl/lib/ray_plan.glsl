// A ray's plan on the GPU (src/render/rays.rs `RayPlan`) and what the
// marches ask of it: the crossing of cell k, its entry plane, which
// samples the cuts keep, the cells that can hold one. Mirrors `crossing`,
// `plane`, `keeps` and `kept_cells` operation for operation, in float64.
// lib/rays.glsl makes plans from the camera.
#ifndef OCRAY_RAY_PLAN_GLSL
#define OCRAY_RAY_PLAN_GLSL

double ray_inf() {
    return packDouble2x32(uvec2(0u, 0x7ff00000u));
}

// One ray as the backends march it (src/render/rays.rs `RayPlan`): cell k
// lies between planes m0 + k·step and m0 + (k + 1)·step, its entry
// crossing at q0 + k·dq (index units).
struct RayPlan {
    int m0;
    int step;
    int cells;
    dvec3 q0;
    dvec3 dq;
    double l;
    dvec3 light;
    dvec2 keep; // samples with keep.x <= k + j/N <= keep.y are kept
};

// `RayPlan::crossing`: the entry crossing of cell k (index units).
dvec3 ray_crossing(RayPlan p, int k) {
    return fma(dvec3(double(k)), p.dq, p.q0);
}

// `RayPlan::plane`: the lattice plane of cell k's entry face.
int ray_plane(RayPlan p, int k) {
    return p.m0 + k * p.step;
}

// `RayPlan::keeps`: sample j of cell k (n samples a cell) is kept.
bool ray_keeps(RayPlan p, int k, int j, int n) {
    precise double c = double(k) + double(j) / double(n);
    return c >= p.keep.x && c <= p.keep.y;
}

// `RayPlan::kept_cells`: the cells [x, y) that can hold a kept sample (the
// casts saturate as Rust's do: the bounds may be infinite).
ivec2 ray_kept_cells(RayPlan p) {
    double lo = p.keep.x, hi = p.keep.y;
    if (lo > hi) {
        return ivec2(0);
    }
    double cells = double(p.cells);
    int k0 = lo > 0.0LF ? int(min(floor(lo), cells)) : 0;
    int k1 = hi < cells ? int(min(max(floor(hi) + 1.0LF, 0.0LF), cells)) : p.cells;
    return ivec2(k0, max(k1, k0));
}

// The cells of `span` whose lower plane min(m, m + step) lies in the
// lattice cells [c0, c1) (a sort-last slab's, or all): a ray's cells
// between two planes are consecutive. src/cpu/rays.rs `march_cells`.
ivec2 ray_cells_within(RayPlan p, ivec2 span, int c0, int c1) {
    ivec2 r = p.step > 0 ? ivec2(c0 - p.m0, c1 - p.m0) : ivec2(p.m0 - c1, p.m0 - c0);
    r = clamp(r, ivec2(0), ivec2(p.cells));
    int a = max(span.x, r.x), b = min(span.y, r.y);
    return ivec2(a, max(a, b));
}

// The samples [x, y) of cell k that the cuts keep (convex: one run), by
// `ray_keeps` sample by sample; a cell inside the kept interval keeps all
// (k + j/N < k + 1 for every j < N in float64).
ivec2 ray_cell_kept(RayPlan p, int k, int n) {
    if (p.keep.x <= double(k) && p.keep.y >= double(k + 1)) {
        return ivec2(0, n);
    }
    int j0 = n, j1 = 0;
    for (int j = 0; j < n; j++) {
        if (ray_keeps(p, k, j, n)) {
            j0 = min(j0, j);
            j1 = j + 1;
        }
    }
    return j0 < j1 ? ivec2(j0, j1) : ivec2(0);
}

#endif
