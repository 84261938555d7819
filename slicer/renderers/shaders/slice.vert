#version 430
// GPU slicing: one point per cut tet-plane pair; the plane rides in the base instance.
#extension GL_ARB_shader_draw_parameters : require
in uint in_tet;
flat out uint g_tet;
flat out int g_plane;
void main() {
    g_tet = in_tet;
    g_plane = gl_BaseInstanceARB;   // each command's plane rides in its base instance
    gl_Position = vec4(0.0);
}
