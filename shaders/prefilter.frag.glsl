#version 330
// one level of the GGX prefiltered specular map (N = V = R), GGX importance sampling with the
// sample's PDF choosing the source mip level (Karis 2013; Colbert & Krivanek 2007)
in vec2 v_ndc;
uniform sampler2D env_map;
uniform float roughness;
uniform float src_texels;  // width * height of the source level 0
uniform int n_samples;
out vec4 frag;

void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    uv.y = 1.0 - uv.y;  // framebuffer row 0 is read back first: keep row 0 = up, as the source
    float theta = uv.y * PI;
    float phi = (uv.x - 0.5) * 2.0 * PI;
    vec3 n = vec3(sin(theta) * cos(phi), cos(theta), sin(theta) * sin(phi));
    vec3 up = abs(n.y) < 0.999 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 tx = normalize(cross(up, n));
    vec3 ty = cross(n, tx);
    float a = roughness * roughness;
    vec3 sum = vec3(0.0);
    float wsum = 0.0;
    for (int i = 0; i < n_samples; ++i) {
        vec3 hs = ggx_sample(i, n_samples, a);
        vec3 h = tx * hs.x + ty * hs.y + n * hs.z;
        vec3 l = normalize(2.0 * dot(n, h) * h - n);
        float nl = dot(n, l);
        if (nl > 0.0) {
            float nh = max(dot(n, h), 0.0);
            float d = a * a / (PI * pow(nh * nh * (a * a - 1.0) + 1.0, 2.0));
            float pdf = d / 4.0 + 1e-4;  // D * NH / (4 VH) with N = V
            float sa_sample = 1.0 / (float(n_samples) * pdf);
            float sa_texel = 4.0 * PI / src_texels;
            float lod = roughness == 0.0 ? 0.0 : max(0.5 * log2(sa_sample / sa_texel) + 1.0, 0.0);
            sum += textureLod(env_map, equirect_uv(l), lod).rgb * nl;
            wsum += nl;
        }
    }
    frag = vec4(sum / max(wsum, 1e-6), 1.0);
}
