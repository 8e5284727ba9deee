#version 330
// every surface view: mode 0 pbr, 1 checker, 2 normals, 3 tangents, 4 per-face colour,
// 5 texel density (texels per pixel from UV derivatives), 6 one flat colour (seam lines)
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
uniform int mode;
uniform vec3 cam_pos;
uniform float exposure;
uniform int tonemap;
// material (metallic-roughness; ARM = AO, roughness, metalness)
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
uniform float specular_f;  // scales F: 0 turns the surface into a pure Lambertian (furnace)
uniform float occlusion_f;
uniform float normal_scale;
// lighting: SH irradiance, prefiltered specular mip chain, split-sum table, one sun
uniform vec3 sh[9];
uniform sampler2D specular_map;
uniform float spec_max_lod;
uniform sampler2D brdf_lut;
uniform vec3 light_dir;    // direction the light travels
uniform vec3 light_color;  // colour * intensity
// checker and per-face views
uniform float checker_cells;
uniform sampler2D face_colors;  // one texel per face, row-major in a width-W texture
uniform int face_width;
uniform float texture_res;  // texels across one UV unit (the pack's height)
uniform vec3 flat_color;
out vec4 frag;

vec3 irradiance(vec3 n) {
    // Ramamoorthi & Hanrahan 2001: E(n) = sum A_l L_lm Y_lm(n)
    const float c1 = 0.429043, c2 = 0.511664, c3 = 0.743125, c4 = 0.886227, c5 = 0.247708;
    return c1 * sh[8] * (n.x * n.x - n.y * n.y) + c3 * sh[6] * n.z * n.z + c4 * sh[0] - c5 * sh[6]
         + 2.0 * c1 * (sh[4] * n.x * n.y + sh[7] * n.x * n.z + sh[5] * n.y * n.z)
         + 2.0 * c2 * (sh[3] * n.x + sh[1] * n.y + sh[2] * n.z);
}

float ggx_d(float nh, float a) {
    float a2 = a * a;
    float d = nh * nh * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

float smith_g(float nv, float nl, float r) {
    float k = (r + 1.0) * (r + 1.0) / 8.0;  // direct-light remapping of Schlick-GGX
    return nv / (nv * (1.0 - k) + k) * nl / (nl * (1.0 - k) + k);
}

vec3 shading_normal(vec3 n) {
    if (!has_normal || v_tangent.w == 0.0) return n;
    vec3 t = normalize(v_tangent.xyz - n * dot(n, v_tangent.xyz));
    vec3 b = cross(n, t) * v_tangent.w;  // glTF: bitangent = cross(normal, tangent.xyz) * w
    vec3 m = texture(normal_map, v_uv).xyz * 2.0 - 1.0;
    m.xy *= normal_scale;
    return normalize(t * m.x + b * m.y + n * m.z);
}

vec3 pbr(vec3 n, vec3 v) {
    vec4 albedo = base_color * (has_albedo ? texture(albedo_map, v_uv) : vec4(1.0));
    vec3 arm = has_arm ? texture(arm_map, v_uv).rgb : vec3(1.0, 1.0, 1.0);
    float ao = mix(1.0, arm.r, occlusion_f);
    float rough = clamp(arm.g * roughness_f, 0.0, 1.0);
    float metal = clamp(arm.b * metallic_f, 0.0, 1.0);
    vec3 f0 = mix(vec3(0.04), albedo.rgb, metal);
    float nv = max(dot(n, v), 1e-4);
    // indirect: diffuse from SH, specular from the prefiltered chain and the split-sum table
    vec3 fr = f0 + (max(vec3(1.0 - rough), f0) - f0) * pow(1.0 - nv, 5.0);
    fr *= specular_f;
    vec3 kd = (1.0 - fr) * (1.0 - metal);
    vec3 diffuse = kd * albedo.rgb * irradiance(n) / PI;
    vec3 r = reflect(-v, n);
    vec3 pre = textureLod(specular_map, equirect_uv(r), rough * spec_max_lod).rgb;
    vec2 ab = texture(brdf_lut, vec2(nv, rough)).rg;
    vec3 spec = pre * (f0 * ab.x + ab.y) * specular_f;
    vec3 color = (diffuse + spec) * ao;  // AO darkens indirect light only
    color += emissive_f * (has_emissive ? texture(emissive_map, v_uv).rgb : vec3(1.0));
    // direct: Cook-Torrance GGX from the sun
    vec3 l = -normalize(light_dir);
    float nl = dot(n, l);
    if (nl > 0.0) {
        vec3 h = normalize(v + l);
        float nh = max(dot(n, h), 0.0);
        float vh = max(dot(v, h), 0.0);
        vec3 f = (f0 + (1.0 - f0) * pow(1.0 - vh, 5.0)) * specular_f;
        vec3 s = ggx_d(nh, max(rough * rough, 1e-3)) * smith_g(nv, nl, rough) * f / (4.0 * nv * nl);
        vec3 d = (1.0 - f) * (1.0 - metal) * albedo.rgb / PI;
        color += (d + s) * light_color * nl;
    }
    return color;
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(cam_pos - v_world);
    if (!gl_FrontFacing) n = -n;  // open meshes: light the inside as a surface too
    if (mode == 0) {
        frag = vec4(display(pbr(shading_normal(n), v), exposure, tonemap), 1.0);
        return;
    }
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
