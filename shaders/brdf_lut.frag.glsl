#version 330
// split-sum BRDF table: x = N.V, y = roughness; (scale, bias) on F0 (Karis 2013) and the
// dielectric's directional albedo with the exact Fresnel of IOR 1.5
in vec2 v_ndc;
uniform int n_samples;
out vec4 frag;

// unpolarised Fresnel reflectance of a dielectric of relative index eta at cos c (Walter 2007)
float fresnel_dielectric(float c, float eta) {
    float g2 = eta * eta - 1.0 + c * c;
    if (g2 < 0.0) return 1.0;
    float g = sqrt(g2);
    float x = (g - c) / (g + c), y = (c * (g + c) - 1.0) / (c * (g - c) + 1.0);
    return 0.5 * x * x * (1.0 + y * y);
}

// Smith's GGX Lambda (Heitz 2014): G2 = 1 / (1 + Lambda(v) + Lambda(l)), the height-correlated
// masking-shadowing Cycles uses (not the separable Schlick-GGX product)
float lambda(float c, float a2) { return 0.5 * (sqrt(1.0 + a2 * (1.0 / (c * c) - 1.0)) - 1.0); }

void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    float nv = max(uv.x, 1e-3);
    float r = uv.y;
    float a = r * r;
    vec3 v = vec3(sqrt(1.0 - nv * nv), 0.0, nv);
    float A = 0.0;
    float B = 0.0;
    float C = 0.0;  // the same integral with the exact Fresnel of IOR 1.5 (Cycles' dielectric specular)
    for (int i = 0; i < n_samples; ++i) {
        vec3 h = ggx_sample(i, n_samples, a);
        vec3 l = normalize(2.0 * dot(v, h) * h - v);
        float nl = max(l.z, 0.0);
        float nh = max(h.z, 0.0);
        float vh = max(dot(v, h), 0.0);
        if (nl > 0.0) {
            float g = 1.0 / (1.0 + lambda(nv, a * a) + lambda(nl, a * a));
            float gv = g * vh / (nh * nv);
            float fc = pow(1.0 - vh, 5.0);
            A += (1.0 - fc) * gv;
            B += fc * gv;
            C += fresnel_dielectric(vh, 1.5) * gv;
        }
    }
    frag = vec4(A / float(n_samples), B / float(n_samples), C / float(n_samples), 1.0);
}
