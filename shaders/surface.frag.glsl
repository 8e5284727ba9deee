#version 330
// every surface view but pbr (gbuffer.frag + shade.frag): 1 checker, 2 normals, 3 tangents, 4 per-face colour,
// 5 texel density (texels per pixel from UV derivatives), 6 one flat colour (seam lines)
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
uniform int mode;
uniform vec3 cam_pos;
// the normal map (the normals view)
uniform sampler2D normal_map;
uniform bool has_normal;
uniform float normal_scale;
// checker and per-face views
uniform float checker_cells;
uniform sampler2D face_colors;  // one texel per face, row-major in a width-W texture
uniform int face_width;
uniform float texture_res;  // texels across one UV unit (the pack's height)
uniform vec3 flat_color;
out vec4 frag;

vec3 shading_normal(vec3 n) {
    if (!has_normal || v_tangent.w == 0.0) return n;
    return normal_mapped(n, v_tangent, texture(normal_map, v_uv).xyz, normal_scale);
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(cam_pos - v_world);
    if (!gl_FrontFacing) n = -n;  // open meshes: light the inside as a surface too
    float lit = 0.35 + 0.65 * max(dot(n, v), 0.0);  // headlight, so the shape reads
    if (mode == 1) {
        // cells of 1 / checker_cells tile: UVs are in tiles with the texel aspect applied
        vec2 c = floor(v_uv * checker_cells);
        float odd = mod(c.x + c.y, 2.0);
        vec3 col = mix(vec3(0.92), vec3(0.18, 0.2, 0.25), odd);
        frag = vec4(srgb(col * lit), 1.0);
    } else if (mode == 2) {
        frag = vec4(shading_normal(n) * 0.5 + 0.5, 1.0);
    } else if (mode == 3) {
        vec3 t = v_tangent.w == 0.0 ? vec3(0.0) : normalize(v_tangent.xyz);
        frag = vec4(t * 0.5 + 0.5, 1.0);
    } else if (mode == 5) {
        // texels per pixel = sqrt|det [d(uv)/dx d(uv)/dy]| * resolution; colour by log2 in [-3, 3]
        vec2 ux = dFdx(v_uv), uy = dFdy(v_uv);
        float tpp = sqrt(abs(ux.x * uy.y - ux.y * uy.x)) * texture_res;
        float t = clamp((log2(max(tpp, 1e-6)) + 3.0) / 6.0, 0.0, 1.0);
        vec3 col = t < 0.5 ? mix(vec3(0.1, 0.3, 0.9), vec3(0.95), t * 2.0) : mix(vec3(0.95), vec3(0.9, 0.2, 0.1), t * 2.0 - 1.0);
        frag = vec4(srgb(col * lit), 1.0);
    } else if (mode == 6) {
        frag = vec4(flat_color, 1.0);
    } else {
        ivec2 at = ivec2(gl_PrimitiveID % face_width, gl_PrimitiveID / face_width);
        frag = vec4(texelFetch(face_colors, at, 0).rgb * lit, 1.0);
    }
}
