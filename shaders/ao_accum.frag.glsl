#version 330
// AO bake, pass 2, one direction d: is the texel's point lit along d? The depth map (pass 1) is a
// shadow map of the mesh seen from d; hardware PCF compares. Accumulated additively over all
// directions: r = sum cos * visible, g = sum cos (the hemisphere's cosine-weighted integral)
in vec3 v_pos;
in vec3 v_normal;
uniform sampler2DShadow depth_map;
uniform mat4 light_mvp;     // world -> the depth map's [0, 1]^3
uniform vec3 dir;           // towards the light (unit)
uniform float offset;       // normal offset, model units (a few depth-map texels)
uniform float bias;         // depth bias in [0, 1] depth units
uniform float max_depth;    // occluders farther than this (in [0, 1] depth units) do not count
uniform sampler2D front_depth;  // the same depth map read as numbers (distance to the occluder)
out vec4 frag;
void main() {
    vec3 n = normalize(v_normal);
    float c = dot(n, dir);
    if (c <= 0.0) { frag = vec4(0.0); return; }
    vec4 q = light_mvp * vec4(v_pos + n * offset, 1.0);
    vec3 s = q.xyz / q.w * 0.5 + 0.5;
    float lit = texture(depth_map, vec3(s.xy, s.z - bias));
    if (max_depth > 0.0 && s.z - texture(front_depth, s.xy).r > max_depth) lit = 1.0;
    frag = vec4(c * lit, c, 0.0, 1.0);
}
