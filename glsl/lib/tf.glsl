// Transfer function (SPEC 2): exact piecewise-linear evaluation over the
// control points, and the maximum opacity over an interval (for skipping).
// The includer defines `float tf_pos(int)`, `vec4 tf_col(int)` and
// `int tf_count()`; mirrors TransferFunction::eval / max_opacity.
#ifndef OCRAY_TF_GLSL
#define OCRAY_TF_GLSL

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
    // The last point with position <= s (right-continuous at steps).
    int i = -1;
    for (int k = 0; k < tf_count(); k++) {
        if (tf_pos(k) <= s) {
            i = k;
        }
    }
    return tf_eval_in(i, s);
}

// One pass over the points: the segments of both ends and every point
// inside; the same values as evaluating the ends separately.
float tf_max_opacity(float s0, float s1) {
    float lo = min(s0, s1), hi = max(s0, s1);
    int ilo = -1, ihi = -1;
    float m = 0.0;
    for (int k = 0; k < tf_count(); k++) {
        float p = tf_pos(k);
        if (p <= lo) {
            ilo = k;
        }
        if (p <= hi) {
            ihi = k;
        }
        if (p >= lo && p <= hi) {
            m = max(m, tf_col(k).a);
        }
    }
    return max(m, max(tf_eval_in(ilo, lo).a, tf_eval_in(ihi, hi).a));
}

#endif
