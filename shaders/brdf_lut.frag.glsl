#version 330
// split-sum BRDF table: x = N.V, y = roughness; (scale, bias) on F0 (Karis 2013)
in vec2 v_ndc;
uniform int n_samples;
out vec4 frag;

float radical_inverse(uint b) {
    b = (b << 16u) | (b >> 16u);
    b = ((b & 0x55555555u) << 1u) | ((b & 0xAAAAAAAAu) >> 1u);
    b = ((b & 0x33333333u) << 2u) | ((b & 0xCCCCCCCCu) >> 2u);
    b = ((b & 0x0F0F0F0Fu) << 4u) | ((b & 0xF0F0F0F0u) >> 4u);
    b = ((b & 0x00FF00FFu) << 8u) | ((b & 0xFF00FF00u) >> 8u);
    return float(b) * 2.3283064365386963e-10;
}

float g1(float nx, float k) { return nx / (nx * (1.0 - k) + k); }

void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    float nv = max(uv.x, 1e-3);
    float r = uv.y;
    float a = r * r;
    float k = a / 2.0;  // IBL remapping of Schlick-GGX
    vec3 v = vec3(sqrt(1.0 - nv * nv), 0.0, nv);
    float A = 0.0;
    float B = 0.0;
    for (int i = 0; i < n_samples; ++i) {
        vec2 xi = vec2(float(i) / float(n_samples), radical_inverse(uint(i)));
        float ph = 2.0 * PI * xi.x;
        float ct = sqrt((1.0 - xi.y) / (1.0 + (a * a - 1.0) * xi.y));
        float st = sqrt(1.0 - ct * ct);
        vec3 h = vec3(st * cos(ph), st * sin(ph), ct);
        vec3 l = normalize(2.0 * dot(v, h) * h - v);
        float nl = max(l.z, 0.0);
        float nh = max(h.z, 0.0);
        float vh = max(dot(v, h), 0.0);
        if (nl > 0.0) {
            float g = g1(nv, k) * g1(nl, k);
            float gv = g * vh / (nh * nv);
            float fc = pow(1.0 - vh, 5.0);
            A += (1.0 - fc) * gv;
            B += fc * gv;
        }
    }
    frag = vec4(A / float(n_samples), B / float(n_samples), 0.0, 1.0);
}
