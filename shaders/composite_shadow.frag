#version 330 core
// Depth only: the shadow atlas keeps the nearest virtual surface per texel.

void main() {
}
