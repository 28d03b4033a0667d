// The TF accessors lib/tf.glsl needs, over the TF buffer `frame::tf_buffer`
// writes (src/gpu/frame.rs): `count` points as (s, 0, 0, 0), (r, g, b, a)
// pairs, then the segment grid: (G, 0, 0, 0) and G first-candidate point
// indices, four a vec4 (as floats, exact). The includer declares
// `vec4 tf_points[]` and `norm` (its w: the point count).
#ifndef OCRAY_TF_BUFFER_GLSL
#define OCRAY_TF_BUFFER_GLSL

int tf_count() { return int(norm.w); }
float tf_pos(int k) { return tf_points[2 * k].x; }
vec4 tf_col(int k) { return tf_points[2 * k + 1]; }
int tf_grid_size() { return int(tf_points[2 * tf_count()].x); }
int tf_grid(int g) { return int(tf_points[2 * tf_count() + 1 + (g >> 2)][g & 3]); }

#endif
