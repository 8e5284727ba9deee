#version 330
// a texel-space mask (texprep.transfer.measure: the seam band) seen by a camera: red = mask
in vec2 v_uv;
uniform sampler2D mask;
out vec4 frag;
void main() {
    frag = vec4(texture(mask, v_uv).r, 1.0, 0.0, 1.0);  // green = covered by the object
}
