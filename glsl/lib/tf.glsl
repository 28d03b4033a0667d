// Transfer function (SPEC 2): exact piecewise-linear evaluation over the
// control points, and the maximum opacity over an interval (for skipping).
// The includer defines `float tf_pos(int)`, `vec4 tf_col(int)` and
// `int tf_count()`; mirrors TransferFunction::eval / max_opacity.
#ifndef OCRAY_TF_GLSL
#define OCRAY_TF_GLSL

vec4 tf_eval(float s) {
    // The last point with position <= s (right-continuous at steps).
    int i = -1;
    for (int k = 0; k < tf_count(); k++) {
        if (tf_pos(k) <= s) {
            i = k;
        }
    }
    if (i < 0) {
        return tf_col(0);
    }
    if (i + 1 >= tf_count()) {
        return tf_col(i);
    }
    float t = (s - tf_pos(i)) / (tf_pos(i + 1) - tf_pos(i));
    return tf_col(i) + t * (tf_col(i + 1) - tf_col(i));
}

float tf_max_opacity(float s0, float s1) {
    float lo = min(s0, s1), hi = max(s0, s1);
    float m = max(tf_eval(lo).a, tf_eval(hi).a);
    for (int k = 0; k < tf_count(); k++) {
        if (tf_pos(k) >= lo && tf_pos(k) <= hi) {
            m = max(m, tf_col(k).a);
        }
    }
    return m;
}

#endif
