#version 330
// background: the environment seen through the camera (inverse view-projection per pixel)
in vec2 v_ndc;
uniform mat4 inv_vp;
uniform sampler2D env_map;
uniform float exposure;
uniform int tonemap;
out vec4 frag;
void main() {
    vec4 far = inv_vp * vec4(v_ndc, 1.0, 1.0);
    vec4 near = inv_vp * vec4(v_ndc, -1.0, 1.0);
    vec3 d = normalize(far.xyz / far.w - near.xyz / near.w);
    vec3 c = textureLod(env_map, equirect_uv(d), 0.0).rgb;
    frag = vec4(display(c, exposure, tonemap), 1.0);
}
