#version 330 core
// Depth of the virtual objects seen from one point light, into that light's atlas tile.

in vec3 position;        // mesh vertex, color camera frame, metres

uniform mat4 light_clip; // camera frame -> the light's perspective clip space

void main() {
    gl_Position = light_clip * vec4(position, 1.0);
}
