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
