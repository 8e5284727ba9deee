#version 330
// deferred pbr, pass 1: the material at every sample (the costly lighting runs once per pixel
// in shade.frag after the MSAA resolve); every target is cleared to 0, so g_albedo.a = coverage.
// Lean targets (docs/render.md): colours in sRGB8 (the GPU encodes these linear values and
// resolves in linear light); the normal as a half-float vector, so the resolve averages vectors
// (an octahedral pair would bend edge pixels where two surfaces meet)
// variants (texprep.render.gl.program defines): ALBEDO_MAP, NORMAL_MAP, ARM_MAP, EMISSIVE_MAP
// read the maps the part has (OCCLUSION1_MAP: a baked AO on TEXCOORD_1, glTF occlusionTexture.texCoord = 1,
// which then is the occlusion instead of the ARM's R); EMISSION: the frame has the emissive target (some part emits)
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
uniform sampler2D albedo_map;
uniform sampler2D normal_map;
uniform sampler2D arm_map;
uniform sampler2D emissive_map;
#ifdef OCCLUSION1_MAP
in vec2 v_uv1;
uniform sampler2D occlusion1_map;
#endif
uniform vec3 emissive_f;
uniform vec4 base_color;
uniform float metallic_f;
uniform float roughness_f;
uniform float occlusion_f;
uniform float normal_scale;
uniform vec3 cam_pos;  // g_normal.a: the distance to the eye (shade.frag's REFLECTIONS marches it)
layout(location = 0) out vec4 g_albedo;    // sRGB8_A8: linear albedo, coverage
layout(location = 1) out vec4 g_normal;    // RGBA16F: world shading normal, distance to the eye
layout(location = 2) out vec4 g_material;  // RGBA8: roughness, metalness, AO (indirect only)
#ifdef EMISSION
layout(location = 3) out vec4 g_emissive;  // sRGB8_A8: emitted radiance
#endif

// a mapped normal n whose mirror reflection of the eye direction i points into the surface (ng:
// the triangle's normal, facing the eye) raised towards ng just enough that the reflection leaves
// at a grazing angle t (Cycles' ensure_valid_specular_reflection: the reflection cannot pass
// through the surface, which would show light the surface itself blocks)
vec3 valid_reflection(vec3 ng, vec3 i, vec3 n) {
    float iz = dot(i, ng);
    float t = min(0.9 * iz, 0.01);
    if (dot(ng, 2.0 * dot(n, i) * n - i) >= t) return n;
    vec3 x = n - dot(n, ng) * ng;
    x = dot(x, x) > 1e-12 ? normalize(x) : n;
    float ix = dot(i, x);
    float a = ix * ix + iz * iz, b = 2.0 * (a + iz * t), c = (t + iz) * (t + iz);
    float s = sqrt(max(b * b - 4.0 * a * c, 0.0));
    float nz2 = 0.25 * (ix < 0.0 ? b + s : b - s) / a;
    return sqrt(max(1.0 - nz2, 0.0)) * x + sqrt(max(nz2, 0.0)) * ng;
}

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // open meshes: light the inside as a surface too
#ifdef NORMAL_MAP
    if (v_tangent.w != 0.0) {
        n = normal_mapped(n, v_tangent, texture(normal_map, v_uv).xyz, normal_scale);
        vec3 i = normalize(cam_pos - v_world);
        vec3 ng = cross(dFdx(v_world), dFdy(v_world));
        if (dot(ng, ng) > 1e-20) {
            ng = normalize(ng);
            if (dot(ng, i) < 0.0) ng = -ng;
            n = valid_reflection(ng, i, n);
        }
    }
#endif
    vec4 albedo = base_color;
#ifdef ALBEDO_MAP
    albedo *= texture(albedo_map, v_uv);
#endif
    vec3 arm = vec3(1.0);
#ifdef ARM_MAP
    arm = texture(arm_map, v_uv).rgb;
#endif
    g_albedo = vec4(albedo.rgb, 1.0);
    g_normal = vec4(n, distance(v_world, cam_pos));
#ifdef OCCLUSION1_MAP
    arm.r = texture(occlusion1_map, v_uv1).r;
#endif
    g_material = vec4(clamp(arm.g * roughness_f, 0.0, 1.0), clamp(arm.b * metallic_f, 0.0, 1.0),
                      mix(1.0, arm.r, occlusion_f), 1.0);
#ifdef EMISSION
    vec3 e = emissive_f;
#ifdef EMISSIVE_MAP
    e *= texture(emissive_map, v_uv).rgb;
#endif
    g_emissive = vec4(e, 1.0);
#endif
}
