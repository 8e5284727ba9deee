#version 330
// texture transfer: each triangle drawn at its NEW uv (the atlas texel it lands on), carrying
// the OLD uvs and tangent frame the source maps are read with (texprep.transfer.raster)
in vec2 in_new_uv;
in vec2 in_uv0;
in vec2 in_uv1;
in vec3 in_normal;
in vec4 in_old_tangent;
in vec4 in_new_tangent;
out vec2 v_uv0;
out vec2 v_uv1;
out vec3 v_normal;
out vec4 v_old_tangent;
out vec4 v_new_tangent;
void main() {
    v_uv0 = in_uv0;
    v_uv1 = in_uv1;
    v_normal = in_normal;
    v_old_tangent = in_old_tangent;
    v_new_tangent = in_new_tangent;
    gl_Position = vec4(in_new_uv * 2.0 - 1.0, 0.0, 1.0);
}
