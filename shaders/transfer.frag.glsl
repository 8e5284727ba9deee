#version 450
// texture transfer, one texel of the new atlas: every map of the old material read at the old
// uv (its own set, KHR_texture_transform, wrap mode; trilinear + anisotropic through the uv's
// screen derivatives, i.e. the new texel's footprint in the old texture), factors multiplied in.
// The normal is decoded with the OLD frame into object space and encoded in the NEW frame,
// the inverse of common.glsl's normal_mapped (docs/transfer.md, "Normal re-expression").
in vec2 v_uv0;
in vec2 v_uv1;
in vec3 v_normal;
in vec4 v_old_tangent;
in vec4 v_new_tangent;
uniform sampler2D maps[5];      // base, mr, normal, occlusion, emissive
uniform int has_map[5];
uniform int texcoord[5];
uniform mat3 transform[5];      // KHR_texture_transform in glTF uv space
uniform ivec2 wrap[5];          // 0 clamp, 1 repeat, 2 mirrored repeat
uniform vec4 base_color;
uniform float metallic_f;
uniform float roughness_f;
uniform vec3 emissive_f;
uniform float normal_scale;
uniform float occlusion_strength;
layout(location = 0) out vec4 o_base;      // linear rgb, alpha
layout(location = 1) out vec4 o_orm;       // occlusion, roughness, metalness, 1
layout(location = 2) out vec4 o_normal;    // new tangent-space normal (-1..1), coverage
layout(location = 3) out vec4 o_emissive;  // linear emitted colour, 1

float wrap1(float x, int mode) {
    // REPEAT and CLAMP are the texture's own (GL_REPEAT / GL_CLAMP_TO_EDGE): a fract() here would
    // jump inside a pixel quad, and llvmpipe's anisotropic path widens its footprint over the jump.
    // MIRRORED_REPEAT is a triangle wave (continuous) on a clamped texture: the fold reads the edge texel
    if (mode == 2) { float t = mod(x, 2.0); return t > 1.0 ? 2.0 - t : t; }
    return x;
}

vec4 read_map(int i) {
    vec2 uv = (transform[i] * vec3(texcoord[i] == 1 ? v_uv1 : v_uv0, 1.0)).xy;
    // the derivatives of the unwrapped uv: a wrap inside the footprint does not pick mip 0's tail
    vec2 dx = dFdx(uv), dy = dFdy(uv);
    return textureGrad(maps[i], vec2(wrap1(uv.x, wrap[i].x), wrap1(uv.y, wrap[i].y)), dx, dy);
}

void main() {
    vec4 base = base_color;
    if (has_map[0] == 1) base *= read_map(0);
    vec3 mr = vec3(1.0);
    if (has_map[1] == 1) mr = read_map(1).rgb;
    float occ = 1.0;
    if (has_map[3] == 1) occ = 1.0 + occlusion_strength * (read_map(3).r - 1.0);
    vec3 e = emissive_f;
    if (has_map[4] == 1) e *= read_map(4).rgb;
    vec3 n = normalize(v_normal);
    vec3 world = n;
    if (has_map[2] == 1 && v_old_tangent.w != 0.0) {
        vec3 m = read_map(2).xyz * 2.0 - 1.0;
        m.xy *= normal_scale;
        vec3 t = normalize(v_old_tangent.xyz - n * dot(n, v_old_tangent.xyz));
        vec3 b = cross(n, t) * v_old_tangent.w;
        world = normalize(t * m.x + b * m.y + n * m.z);
    }
    vec3 enc = vec3(0.0, 0.0, 1.0);
    if (v_new_tangent.w != 0.0) {
        vec3 t2 = normalize(v_new_tangent.xyz - n * dot(n, v_new_tangent.xyz));
        vec3 b2 = cross(n, t2) * v_new_tangent.w;
        enc = vec3(dot(world, t2), dot(world, b2), max(dot(world, n), 1e-3));
        enc = normalize(enc);
    }
    o_base = base;
    o_orm = vec4(occ, clamp(mr.g * roughness_f, 0.0, 1.0), clamp(mr.b * metallic_f, 0.0, 1.0), 1.0);
    o_normal = vec4(enc, 1.0);
    o_emissive = vec4(e, 1.0);
}
