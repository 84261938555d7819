#version 330
// Slice vertices (view x, y; normalised scalar t; slab thickness ds) to NDC.
uniform vec2 u_scale;      // 1 / half extent: view xy -> NDC
uniform vec2 u_offset;     // view-space point at the image centre
in vec2 in_xy;
in float in_t;
in float in_ds;
out float v_t;
flat out float v_ds;
void main() {
    v_t = in_t;
    v_ds = in_ds;
    gl_Position = vec4((in_xy - u_offset) * u_scale, 0.0, 1.0);
}
