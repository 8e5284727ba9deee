#version 330
// the asset is already centred and scaled on the CPU: world space = model space
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_tangent;
in vec2 in_uv1;  // TEXCOORD_1: read only by gbuffer.frag's OCCLUSION1_MAP variant (a baked AO)
uniform mat4 mvp;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_tangent;
out vec2 v_uv1;
void main() {
    v_world = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    v_tangent = in_tangent;
    v_uv1 = in_uv1;
    gl_Position = mvp * vec4(in_pos, 1.0);
}
