// shared by every fragment shader: equirectangular lookup, ACES, sRGB (prepended on load)
const float PI = 3.14159265358979;

vec2 equirect_uv(vec3 d) {
    // u = atan2(z, x) / 2pi + 1/2, v = acos(y) / pi (row 0 = straight up), as texprep.render.env
    return vec2(atan(d.z, d.x) / (2.0 * PI) + 0.5, acos(clamp(d.y, -1.0, 1.0)) / PI);
}

vec3 aces(vec3 x) {
    // Narkowicz 2015 fit of the ACES filmic curve
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

vec3 srgb(vec3 c) {
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

vec3 display(vec3 hdr, float exposure, int tonemap) {
    vec3 c = hdr * exposure;
    return srgb(tonemap == 1 ? aces(c) : clamp(c, 0.0, 1.0));
}

// Hammersley point i of n (Van der Corput radical inverse in base 2)
float radical_inverse(uint b) {
    b = (b << 16u) | (b >> 16u);
    b = ((b & 0x55555555u) << 1u) | ((b & 0xAAAAAAAAu) >> 1u);
    b = ((b & 0x33333333u) << 2u) | ((b & 0xCCCCCCCCu) >> 2u);
    b = ((b & 0x0F0F0F0Fu) << 4u) | ((b & 0xF0F0F0F0u) >> 4u);
    b = ((b & 0x00FF00FFu) << 8u) | ((b & 0xFF00FF00u) >> 8u);
    return float(b) * 2.3283064365386963e-10;
}

// GGX-distributed half vector of sample i of n in the frame whose z is the normal (alpha = a)
vec3 ggx_sample(int i, int n, float a) {
    vec2 xi = vec2(float(i) / float(n), radical_inverse(uint(i)));
    float ph = 2.0 * PI * xi.x;
    float ct = sqrt((1.0 - xi.y) / (1.0 + (a * a - 1.0) * xi.y));
    float st = sqrt(1.0 - ct * ct);
    return vec3(st * cos(ph), st * sin(ph), ct);
}

// tangent-space normal map texel (0..1) applied to n through the TANGENT attribute
vec3 normal_mapped(vec3 n, vec4 tangent, vec3 texel, float scale) {
    vec3 t = normalize(tangent.xyz - n * dot(n, tangent.xyz));
    vec3 b = cross(n, t) * tangent.w;  // glTF: bitangent = cross(normal, tangent.xyz) * w
    vec3 m = texel * 2.0 - 1.0;
    m.xy *= scale;
    return normalize(t * m.x + b * m.y + n * m.z);
}
