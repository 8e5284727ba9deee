#version 330
// AO bake, pass 1: depth only (the colour target is not read)
out vec4 frag;
void main() {
    frag = vec4(1.0);
}
