#version 330
// Uniform spacing: the opacity correction folded into the LUT, one look-up per
// fragment; differs from composite.frag by second-order terms in the LUT spacing
// (at most 2e-5 per channel on Blunt fin, docs/performance.md).
uniform sampler2D u_lut_ds;   // (n, 1) RGBA32F: premultiplied colour and alpha for ds
uniform int u_lut_size;
in float v_t;
out vec4 f_color;
void main() {
    float u = clamp(v_t, 0.0, 1.0) * float(u_lut_size - 1);
    int i = min(int(floor(u)), u_lut_size - 2);
    f_color = mix(texelFetch(u_lut_ds, ivec2(i, 0), 0), texelFetch(u_lut_ds, ivec2(i + 1, 0), 0),
                  u - float(i));
}
