#version 330
// deferred pbr, pass 2: light the resolved G-buffer (gbuffer.frag) once per pixel; an edge
// pixel's attributes are coverage-weighted sums (divided out here) and its colour is blended
// over the background. Variants (texprep.render.gl.program defines): EMISSION (the emissive
// target was drawn), BACKGROUND (the environment behind the model, else black), REFLECTIONS
// (the specular lobe reflects the model itself where rays marched in the G-buffer meet it: one
// mirror ray, or with LOBE, for the samples of a supersampled frame, GGX-sampled rays)
in vec2 v_ndc;
uniform mat4 inv_vp;
uniform vec3 cam_pos;
uniform sampler2D g_albedo;
uniform sampler2D g_normal;
uniform sampler2D g_material;
uniform sampler2D g_emissive;
uniform sampler2D env_map;
uniform float exposure;
uniform int tonemap;
uniform float specular_f;  // scales F: 0 turns the surface into a pure Lambertian (furnace)
uniform vec3 sh[9];
uniform sampler2D specular_map;
uniform float spec_max_lod;
uniform sampler2D brdf_lut;
uniform vec3 light_dir;    // direction the light travels
uniform vec3 light_color;  // colour * intensity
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

// refl: what rays traced through the specular lobe (REFLECTIONS) met: rgb = the model's radiance,
// weighted and summed over the rays, a = the weight share that met the model (the rest sees the
// environment unblocked); `traced`: the share of the lobe the rays stand for (0: none traced, the
// AO's specular occlusion for all of it)
vec3 pbr(vec3 albedo, vec3 n, vec3 v, float rough, float metal, float ao, vec3 emissive, vec4 refl, float traced) {
    vec3 f0 = mix(vec3(0.04), albedo, metal);
    float nv = max(dot(n, v), 1e-4);
    // indirect: diffuse from SH, specular from the prefiltered chain and the split-sum table
    vec3 r = reflect(-v, n);
    vec3 pre = textureLod(specular_map, equirect_uv(r), rough * spec_max_lod).rgb;
    vec3 ab = texture(brdf_lut, vec2(nv, rough)).rgb;
    // single scattering: metals F0 A + B (Schlick), dielectrics the table's exact Fresnel of IOR 1.5
    // (Schlick's curve is up to 25 % low between 45 and 75 degrees), mixed as the metalness mixes
    vec3 fss = mix(vec3(ab.z), albedo * ab.x + ab.y, metal) * specular_f;
    vec3 spec = pre * fss;
    // multiple scattering: the energy 1 - (A + B) that single-scattering GGX loses (rough metals
    // go dark), returned with the lobe's mean Fresnel, spread like diffuse light (Fdez-Aguera 2019);
    // the cosine-weighted mean of the exact Fresnel of IOR 1.5 is 0.0918
    float ems = 1.0 - ab.x - ab.y;
    vec3 favg = mix(vec3(0.0918), albedo + (1.0 - albedo) / 21.0, metal);
    vec3 fms = fss * favg / (1.0 - ems * favg) * ems;
    // the diffuse base under the dielectric coat gets what the coat does not reflect at this angle,
    // 1 - E(N.V) with its multiple scattering (Cycles' Principled BSDF layering)
    float e_coat = ab.z * (1.0 + 0.0918 * ems / (1.0 - ems * 0.0918)) * specular_f;
    vec3 diffuse = (1.0 - e_coat) * (1.0 - metal) * albedo * irradiance(n) / PI;
    // AO darkens indirect light only; specular by the occlusion a lobe of this roughness sees
    // at this angle (Lagarde & de Rousiers 2014): exactly 1 where ao = 1
    float so = clamp(pow(nv + ao, exp2(-16.0 * rough - 1.0)) - 1.0 + ao, 0.0, 1.0);
    spec = mix(spec * so, fss * (refl.rgb + (1.0 - refl.a) * pre), traced);
    vec3 color = (diffuse + fms * irradiance(n) / PI) * ao + spec + emissive;
    // direct: Cook-Torrance GGX from the sun
    vec3 l = -normalize(light_dir);
    float nl = dot(n, l);
    if (nl > 0.0) {
        vec3 h = normalize(v + l);
        float nh = max(dot(n, h), 0.0);
        float vh = max(dot(v, h), 0.0);
        vec3 f = (f0 + (1.0 - f0) * pow(1.0 - vh, 5.0)) * specular_f;
        vec3 s = ggx_d(nh, max(rough * rough, 1e-3)) * smith_g(nv, nl, rough) * f / (4.0 * nv * nl);
        vec3 d = (1.0 - f) * (1.0 - metal) * albedo / PI;
        color += (d + s) * light_color * nl;
    }
    return color;
}

#ifdef REFLECTIONS
uniform mat4 vp;            // world -> clip, to find where a point of the reflected ray is drawn
const int REFLECT_STEPS = 32;
const int LOBE_RAYS = 4;    // LOBE: GGX-sampled rays per sample (a 4 x 4-supersampled pixel averages 64)
const float MIRROR_ROUGH = 0.7;  // without LOBE, rougher lobes keep the AO's specular occlusion

// the G-buffer's surface at pixel q (attributes divided by coverage); false where nothing is drawn
bool surface_at(ivec2 q, out vec3 albedo, out vec3 n, out vec3 m, out vec3 e) {
    vec4 a = texelFetch(g_albedo, q, 0);
    if (a.a < 0.5) return false;
    albedo = a.rgb / a.a;
    n = texelFetch(g_normal, q, 0).xyz;
    m = texelFetch(g_material, q, 0).rgb / a.a;
    e = vec3(0.0);
#ifdef EMISSION
    e = texelFetch(g_emissive, q, 0).rgb / a.a;
#endif
    return true;
}

// how far the point q lies behind the surface drawn where q projects (eye distance, g_normal.a);
// -1 off screen or where nothing is drawn. px: that pixel
float behind_surface(vec3 q, vec2 size, out ivec2 px) {
    vec4 c = vp * vec4(q, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    px = ivec2(uv * size);
    if (c.w <= 0.0 || any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(1.0)))) return -2.0;
    float cov = texelFetch(g_albedo, px, 0).a;
    return cov < 0.5 ? -1.0 : distance(q, cam_pos) - texelFetch(g_normal, px, 0).a / cov;
}

// the model seen along r from p: march p + t r (steps growing 12 % each) in the G-buffer's depth;
// the first point behind a drawn surface by less than two steps is a hit, refined by bisection,
// and that surface is lit as seen along -r (environment light only: one bounce). rgb: its
// radiance, a: its weight (1, faded to 0 at the screen's edge), a = 0 where the ray leaves unblocked
vec4 march(vec3 p, vec3 r) {
    vec2 size = vec2(textureSize(g_normal, 0));
    float t0 = 0.0, t = 0.02, step = 0.02;
    ivec2 px;
    for (int i = 0; i < REFLECT_STEPS; i++) {
        vec3 q = p + r * t;
        if (dot(q, q) > 1.0 && dot(q, r) > 0.0) break;  // left the model's unit sphere: nothing to meet
        float b = behind_surface(q, size, px);
        if (b < -1.5) break;
        if (b > 0.0 && b < max(2.0 * step, 0.03)) {
            float lo = t0, hi = t;
            for (int k = 0; k < 5; k++) {
                float mid = 0.5 * (lo + hi);
                if (behind_surface(p + r * mid, size, px) > 0.0) hi = mid; else lo = mid;
            }
            behind_surface(p + r * hi, size, px);
            vec3 al, nh, m, e;
            if (!surface_at(px, al, nh, m, e)) break;
            nh = normalize(nh);
            if (dot(nh, r) > 0.0) nh = -nh;
            vec2 edge = min(vec2(px), size - vec2(px)) / size;
            return vec4(pbr(al, nh, -r, m.r, m.g, m.b, e, vec4(0.0), 0.0), smoothstep(0.0, 0.05, min(edge.x, edge.y)));
        }
        t0 = t;
        step *= 1.12;
        t += step;
    }
    return vec4(0.0);
}

#ifdef LOBE
// the specular lobe at p (normal n, eye direction v) sampled by LOBE_RAYS GGX half vectors
// (Hammersley points rotated per sample by interleaved gradient noise, so the samples of a
// supersampled pixel take other rays), each weighted by G vh / (nh nv), the estimator of the
// split-sum table: rgb = the weighted radiance of the model the rays met, a = their weight share
vec4 reflected(vec3 p, vec3 n, vec3 v, float rough, out float traced) {
    traced = 1.0;
    float a = max(rough * rough, 1e-4), a2 = a * a;
    float nv = max(dot(n, v), 1e-4);
    vec3 up = abs(n.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
    vec3 tx = normalize(cross(up, n)), ty = cross(n, tx);
    vec2 q = gl_FragCoord.xy;  // Jimenez 2014's interleaved gradient noise, two decorrelated draws
    vec2 rot = fract(vec2(52.9829189 * fract(dot(q, vec2(0.06711056, 0.00583715))),
                          52.9829189 * fract(dot(q + 17.0, vec2(0.00583715, 0.06711056)))));
    vec3 sum = vec3(0.0);
    float hit = 0.0, wsum = 0.0;
    for (int i = 0; i < LOBE_RAYS; i++) {
        vec2 xi = fract(vec2((float(i) + 0.5) / float(LOBE_RAYS), radical_inverse(uint(i))) + rot);
        float ph = 2.0 * PI * xi.x;
        float ct = sqrt((1.0 - xi.y) / (1.0 + (a2 - 1.0) * xi.y));
        float st = sqrt(1.0 - ct * ct);
        vec3 h = tx * (st * cos(ph)) + ty * (st * sin(ph)) + n * ct;
        vec3 l = reflect(-v, h);
        float nl = dot(n, l), vh = dot(v, h);
        if (nl <= 0.0 || vh <= 0.0) continue;
        float lv = 0.5 * (sqrt(1.0 + a2 * (1.0 / (nv * nv) - 1.0)) - 1.0);
        float ll = 0.5 * (sqrt(1.0 + a2 * (1.0 / (nl * nl) - 1.0)) - 1.0);
        float w = vh / ((1.0 + lv + ll) * ct * nv);
        vec4 m = march(p, l);
        sum += w * m.a * m.rgb;
        hit += w * m.a;
        wsum += w;
    }
    return wsum > 0.0 ? vec4(sum, hit) / wsum : vec4(0.0);
}
#else
// one mirror ray (a frame of one sample a pixel: a few noisy lobe rays would show as noise); it
// stands for the narrow lobes only, faded out towards MIRROR_ROUGH
vec4 reflected(vec3 p, vec3 n, vec3 v, float rough, out float traced) {
    traced = 1.0 - smoothstep(0.6 * MIRROR_ROUGH, MIRROR_ROUGH, rough);
    return traced > 0.0 ? march(p, reflect(-v, n)) : vec4(0.0);
}
#endif
#endif

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 a = texelFetch(g_albedo, px, 0);
    vec4 far = inv_vp * vec4(v_ndc, 1.0, 1.0);
    vec4 near = inv_vp * vec4(v_ndc, -1.0, 1.0);
    vec3 d = normalize(far.xyz / far.w - near.xyz / near.w);
    float cov = a.a;
    vec3 bg = vec3(0.0);
#ifdef BACKGROUND
    if (cov < 1.0) bg = display(textureLod(env_map, equirect_uv(d), 0.0).rgb, exposure, tonemap);
#endif
    if (cov <= 0.0) {
        frag = vec4(bg, 1.0);
        return;
    }
    vec3 albedo = a.rgb / cov;
    vec3 m = texelFetch(g_material, px, 0).rgb / cov;  // roughness, metalness, AO
    vec3 emissive = vec3(0.0);
#ifdef EMISSION
    emissive = texelFetch(g_emissive, px, 0).rgb / cov;
#endif
    vec4 nd = texelFetch(g_normal, px, 0);  // normal, eye distance (coverage-weighted sums)
    vec3 n = length(nd.xyz) > 1e-6 ? normalize(nd.xyz) : -d;  // opposite normals may cancel
    vec4 refl = vec4(0.0);
    float traced = 0.0;
#ifdef REFLECTIONS
    refl = reflected(cam_pos + d * (nd.a / cov) + n * 0.002, n, -d, m.r, traced);
#endif
    vec3 c = display(pbr(albedo, n, -d, m.r, m.g, m.b, emissive, refl, traced), exposure, tonemap);
    frag = vec4(mix(bg, c, min(cov, 1.0)), 1.0);  // as an MSAA resolve of the display colours
}
