#version 330
// Post-classification: LUT look-up of the interpolated t (two texelFetch, full
// float weights), slab opacity 1 - exp(-a ds / u) (or VTK's image model), premultiplied.
// PERSPECTIVE: the ray crosses the slab over ds / cos(theta), theta its angle to the
// view direction at this pixel's centre.
uniform sampler2D u_lut;   // (n, 1) RGBA32F: sRGB rgb, opacity per unit distance
uniform int u_lut_size;
uniform float u_inv_unit;  // 1 / unit_distance
uniform int u_model;       // 0: 1 - exp(-a ds / unit); 1: 1 - (1 - a)^(ds / unit)
#ifdef PERSPECTIVE
uniform vec4 u_ray;        // window position -> tan of the ray's angles: xy * u_ray.xy + u_ray.zw
#endif
// BLEND: write the pixel state of a non-composite mode (slicer.render.blending):
// (clamp(t), 1) or (1 - clamp(t), 1) under GL_MAX; (a t ds, ds) under additive blending.
// SHADE: the triangle's lighting (f, g, k): colour c f + g, opacity a k.
#ifdef BLEND
uniform int u_blend;       // 1: maximum, 2: minimum, 3: average / additive
#endif
#ifdef SHADE
uniform sampler2D u_light;  // (w, h) RGB32F: the lighting (f, g, k) of every drawn triangle,
uniform int u_light_width;  // in draw order, row-major: triangle i at (i % w, i / w)
#endif
in float v_t;
flat in float v_ds;
out vec4 f_color;
void main() {
    float u = clamp(v_t, 0.0, 1.0) * float(u_lut_size - 1);
    int i = min(int(floor(u)), u_lut_size - 2);
    float f = u - float(i);
    vec4 c = mix(texelFetch(u_lut, ivec2(i, 0), 0), texelFetch(u_lut, ivec2(i + 1, 0), 0), f);
    float ds = v_ds;
#ifdef PERSPECTIVE
    vec2 r = gl_FragCoord.xy * u_ray.xy + u_ray.zw;
    ds *= sqrt(1.0 + dot(r, r));
#endif
#ifdef BLEND
    float tc = clamp(v_t, 0.0, 1.0);
    f_color = u_blend == 1 ? vec4(tc, 1.0, 0.0, 0.0) : u_blend == 2 ?
              vec4(1.0 - tc, 1.0, 0.0, 0.0) : vec4(c.a * tc * ds, ds, 0.0, 0.0);
    return;
#endif
#ifdef SHADE
    vec3 light = texelFetch(u_light, ivec2(gl_PrimitiveID % u_light_width,
                                           gl_PrimitiveID / u_light_width), 0).xyz;
    c = vec4(c.rgb * light.x + light.y, c.a * light.z);
#endif
    float x = c.a * ds * u_inv_unit;
    float alpha;
    if (u_model == 0) {
        alpha = x < 1e-3 ? x * (1.0 - x * (0.5 - x / 6.0)) : 1.0 - exp(-x);
    } else {
        alpha = 1.0 - pow(1.0 - min(c.a, 1.0), ds * u_inv_unit);
    }
    f_color = vec4(c.rgb * alpha, alpha);
}
