#version 330
// split-sum BRDF table: x = N.V, y = roughness; (scale, bias) on F0 (Karis 2013)
in vec2 v_ndc;
uniform int n_samples;
out vec4 frag;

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
        vec3 h = ggx_sample(i, n_samples, a);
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
