// Transfer function (SPEC 2): exact piecewise-linear evaluation over the
// control points, and the maximum opacity over an interval (for skipping).
// The includer defines `float tf_pos(int)`, `vec4 tf_col(int)`,
// `int tf_count()` and the segment grid, `int tf_grid_size()` and
// `int tf_grid(int)` (lib/tf_buffer.glsl); mirrors
// TransferFunction::eval / max_opacity.
//
// The segment of s (the last point with position <= s) in O(1): the grid
// cuts [0, 1] into G cells (G a power of two, so s·G is exact); cell g
// holds the last point whose own cell is below g (-1: none), a point
// known to lie below every s of cell g, and the search steps on from
// there past the points of cell g only. The same index as a search over
// every point, at steps and on points too (src/gpu/frame.rs builds the
// grid and mirrors the search, tests/vulkan.rs compares them).
#ifndef OCRAY_TF_GLSL
#define OCRAY_TF_GLSL

// The grid cell of s: monotone in s, the same in Rust (`tf_cell`).
int tf_cell(float s, int G) {
    return clamp(int(clamp(s * float(G), 0.0, float(G - 1))), 0, G - 1);
}

// The last point with position <= s (-1: none; right-continuous at steps).
int tf_segment(float s) {
    int i = tf_grid(tf_cell(s, tf_grid_size()));
    int count = tf_count();
    while (i + 1 < count && tf_pos(i + 1) <= s) {
        i++;
    }
    return i;
}

// The TF at s, given i = the last point with position <= s (-1: none).
vec4 tf_eval_in(int i, float s) {
    if (i < 0) {
        return tf_col(0);
    }
    if (i + 1 >= tf_count()) {
        return tf_col(i);
    }
    float t = (s - tf_pos(i)) / (tf_pos(i + 1) - tf_pos(i));
    return tf_col(i) + t * (tf_col(i + 1) - tf_col(i));
}

vec4 tf_eval(float s) {
    return tf_eval_in(tf_segment(s), s);
}

// The segments of both ends and every point inside; the same value as a
// pass over every point (a max, in any order).
float tf_max_opacity(float s0, float s1) {
    float lo = min(s0, s1), hi = max(s0, s1);
    int ilo = tf_segment(lo), ihi = tf_segment(hi);
    float m = 0.0;
    // Points up to lo's grid entry lie below lo, points after ihi above hi.
    for (int k = tf_grid(tf_cell(lo, tf_grid_size())) + 1; k <= ihi; k++) {
        if (tf_pos(k) >= lo) {
            m = max(m, tf_col(k).a);
        }
    }
    return max(m, max(tf_eval_in(ilo, lo).a, tf_eval_in(ihi, hi).a));
}

#endif
