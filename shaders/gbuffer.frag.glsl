#version 330
// deferred pbr, pass 1: the material at every sample (the costly lighting runs once per pixel
// in shade.frag after the MSAA resolve); every target is cleared to 0, so alpha 1 = coverage
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
uniform vec3 cam_pos;
uniform sampler2D albedo_map;
uniform sampler2D normal_map;
uniform sampler2D arm_map;
uniform sampler2D emissive_map;
uniform bool has_emissive;
uniform vec3 emissive_f;
uniform bool has_albedo;
uniform bool has_normal;
uniform bool has_arm;
uniform vec4 base_color;
uniform float metallic_f;
uniform float roughness_f;
uniform float occlusion_f;
uniform float normal_scale;
layout(location = 0) out vec4 g_albedo;    // linear albedo, coverage
layout(location = 1) out vec4 g_normal;    // shading normal, roughness
layout(location = 2) out vec4 g_emissive;  // emitted radiance, metalness
layout(location = 3) out float g_ao;       // ambient occlusion (indirect light only)

vec3 shading_normal(vec3 n) {
    if (!has_normal || v_tangent.w == 0.0) return n;
    return normal_mapped(n, v_tangent, texture(normal_map, v_uv).xyz, normal_scale);
}

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // open meshes: light the inside as a surface too
    vec4 albedo = base_color * (has_albedo ? texture(albedo_map, v_uv) : vec4(1.0));
    vec3 arm = has_arm ? texture(arm_map, v_uv).rgb : vec3(1.0);
    g_albedo = vec4(albedo.rgb, 1.0);
    g_normal = vec4(shading_normal(n), clamp(arm.g * roughness_f, 0.0, 1.0));
    g_emissive = vec4(emissive_f * (has_emissive ? texture(emissive_map, v_uv).rgb : vec3(1.0)),
                      clamp(arm.b * metallic_f, 0.0, 1.0));
    g_ao = mix(1.0, arm.r, occlusion_f);
}
