#version 430
// GPU slicing: the section of one tet with one plane, classified with the CPU
// kernel's exact integer plane ranks (slicer.slicing.plan), zero-area triangles dropped.
// PERSPECTIVE: emitted with the plane's eye depth as clip w (the perspective matrix).
layout(points) in;
layout(triangle_strip, max_vertices = 6) out;
layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };  // xyz - centre, scalar
layout(std430, binding = 2) readonly buffer Ranks { uint ranks[]; };    // 2 rank + on_plane
layout(std430, binding = 3) readonly buffer Planes { vec2 planes[]; };  // depth rel. centre, ds
flat in uint g_tet[];
flat in int g_plane[];
uniform vec3 u_right, u_up, u_dir, u_focal;   // focal point relative to the centre
uniform vec2 u_scale;                          // PERSPECTIVE: distance / half extent
#ifdef PERSPECTIVE
layout(std430, binding = 4) readonly buffer Eye { float eye[]; };      // eye depth of each plane
uniform float u_near2;                         // twice the matrix's near plane
#endif
uniform vec2 u_tmap;                           // t = s * u_tmap.x + u_tmap.y
uniform int u_case[96];                        // CASE_TRIANGLES, -1 where none
out float v_t;
flat out float v_ds;
const ivec2 EDGES[6] = ivec2[6](ivec2(0, 1), ivec2(0, 2), ivec2(0, 3),
                                ivec2(1, 2), ivec2(1, 3), ivec2(2, 3));
void main() {
    int k = g_plane[0];
    uvec4 tv = tets[g_tet[0]];
    uint vid[4] = uint[4](tv.x, tv.y, tv.z, tv.w);
    vec3 q[4]; float t[4]; int rk[4]; bool onp[4];
    int code = 0;
    for (int i = 0; i < 4; ++i) {
        vec4 p = points[vid[i]];
        vec3 d = p.xyz - u_focal;
        q[i] = vec3(dot(d, u_right), dot(d, u_up), dot(p.xyz, u_dir));
        t[i] = p.w * u_tmap.x + u_tmap.y;
        uint r = ranks[vid[i]];
        rk[i] = int(r >> 1u);
        onp[i] = (r & 1u) == 1u;
        if (rk[i] > k) code |= 1 << i;        // above: depth >= plane, exactly as on the CPU
    }
    vec2 pl = planes[k];
    for (int tri = 0; tri < 2; ++tri) {
        int base = code * 6 + tri * 3;
        if (u_case[base] < 0) break;
        vec3 c[3];
        int id[3];
        for (int j = 0; j < 3; ++j) {
            ivec2 e = EDGES[u_case[base + j]];
            int a = e.x, b = e.y;
            int top = rk[a] > k ? a : b;
            if (onp[top] && rk[top] - 1 == k) {       // lands on the vertex: welded
                c[j] = vec3(q[top].xy, t[top]);
                id[j] = top;
            } else {
                float w = clamp((pl.x - q[a].z) / (q[b].z - q[a].z), 0.0, 1.0);
                c[j] = vec3(mix(q[a].xy, q[b].xy, w), mix(t[a], t[b], w));
                id[j] = 4 + u_case[base + j];
            }
        }
        if (id[0] == id[1] || id[1] == id[2] || id[0] == id[2]) continue;  // zero area
        for (int j = 0; j < 3; ++j) {
#ifdef PERSPECTIVE
            gl_Position = vec4(c[j].xy * u_scale, eye[k] - u_near2, eye[k]);
#else
            gl_Position = vec4(c[j].xy * u_scale, 0.0, 1.0);
#endif
            v_t = c[j].z;
            v_ds = pl.y;
            EmitVertex();
        }
        EndPrimitive();
    }
}
