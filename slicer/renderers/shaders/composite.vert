#version 330
// Slice vertices (view x, y; normalised scalar t; slab thickness ds) to NDC.
// PERSPECTIVE: the perspective matrix of the view, on (x, y, eye depth of the plane).
#ifdef PERSPECTIVE
uniform mat4 u_projection; // view space (x, y, eye depth, 1) -> clip space
in float in_eye;
#else
uniform vec2 u_scale;      // 1 / half extent: view xy -> NDC
uniform vec2 u_offset;     // view-space point at the image centre
#endif
in vec2 in_xy;
in float in_t;
in float in_ds;
out float v_t;
flat out float v_ds;
void main() {
    v_t = in_t;
    v_ds = in_ds;
#ifdef PERSPECTIVE
    gl_Position = u_projection * vec4(in_xy, in_eye, 1.0);
#else
    gl_Position = vec4((in_xy - u_offset) * u_scale, 0.0, 1.0);
#endif
}
