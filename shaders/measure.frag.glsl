#version 450
// screen-space derivatives for the distortion measurement (texprep.render.screen_metrics):
// target 0 = d(uv)/dx, d(uv)/dy; 1 = d(world)/dx, coverage; 2 = d(world)/dy, face index
in vec3 v_world;
in vec2 v_uv;
layout(location = 0) out vec4 o_uv;
layout(location = 1) out vec4 o_dx;
layout(location = 2) out vec4 o_dy;
void main() {
    o_uv = vec4(dFdxFine(v_uv), dFdyFine(v_uv));
    o_dx = vec4(dFdxFine(v_world), 1.0);
    o_dy = vec4(dFdyFine(v_world), float(gl_PrimitiveID));
}
