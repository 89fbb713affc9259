#version 330 core
// Color-camera projection of the composite: the virtual objects, and a far full-screen
// triangle whose fragments cast rays onto the real plane (the shadow receiver).
//
// Pixel centres are integers (u = fx x / z + cx); framebuffer row j is image row v = j, so
// the read-back image needs no flip. Depth runs from near (-1) to far (+1) along +z.

in vec3 position;  // color camera frame, metres
in vec3 normal;    // unit, camera frame (unused by the receiver)
in vec3 albedo;    // linear RGB (unused by the receiver)

uniform vec4 camera;      // fx, fy, cx, cy (pixels)
uniform vec2 image_size;  // width, height (pixels)
uniform vec2 depth_range; // near, far (metres)

out vec3 v_position;
out vec3 v_normal;
out vec3 v_albedo;

void main() {
    float z = position.z;
    vec2 pixel = camera.xy * position.xy + (camera.zw + 0.5) * z;  // (u + 0.5, v + 0.5) * z
    float n = depth_range.x;
    float f = depth_range.y;
    gl_Position = vec4(2.0 * pixel / image_size - z, (z * (f + n) - 2.0 * f * n) / (f - n), z);
    v_position = position;
    v_normal = normal;
    v_albedo = albedo;
}
