#version 450
// Runs lib/tf.glsl's O(1) segment lookup on a table of s values, so a
// test can compare it with src/gpu/frame.rs's mirror and a search over
// every point on the same inputs.
layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer TfPoints { vec4 tf_points[]; }; // frame::tf_buffer's layout
layout(std430, set = 0, binding = 1) readonly buffer Meta { vec4 norm; };           // w: the point count; x: values
layout(std430, set = 0, binding = 2) readonly buffer Values { float s_in[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Segments { int seg_out[]; };

#include "lib/tf_buffer.glsl"
#include "lib/tf.glsl"

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= int(norm.x)) {
        return;
    }
    seg_out[i] = tf_segment(s_in[i]);
}
