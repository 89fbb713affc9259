#version 330 core
// Coverage of the projected occluder: 1 where a plane pixel is in shadow.

layout(location = 0) out float shadow;

void main() {
    shadow = 1.0;
}
