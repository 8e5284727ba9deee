#version 330
// AO bake, pass 1: the mesh's depth seen along one direction (orthographic; texprep.transfer.ao)
in vec3 in_pos;
uniform mat4 mvp;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
}
