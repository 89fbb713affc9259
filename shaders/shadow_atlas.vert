#version 330 core
// Shadow of an occluder mesh on a plane, one candidate light per instance, into an atlas.
//
// A mesh vertex P at height h = n.P + d above the plane projects through the light L (height
// hl) onto the plane at X = (hl P - h L) / (hl - h): a projective map, so the homogeneous
// camera pixel of X is linear in P. Clip distance 0 keeps the part of each triangle below
// the light (hl - h > 0; the rest casts no shadow), gl_Position.w = X.z (hl - h) > 0 keeps
// plane points in front of the camera, and distances 1-4 keep the instance inside its tile.
// Pixel centres are integers in the tile's camera image, so coverage is exact per pixel.

in vec3 position;   // mesh vertex, camera frame, metres
in vec4 light;      // per instance: xyz camera frame (metres), w = height above the plane
in vec2 tile;       // per instance: atlas pixel offset of the tile's (0, 0) corner

uniform vec4 plane;      // n.x + d = 0, unit n toward the lights
uniform vec4 camera;     // fx, fy, cx, cy of the tile camera (pixels)
uniform vec2 tile_size;  // tile width, height (pixels)
uniform vec2 atlas_size; // framebuffer width, height (pixels)

out float gl_ClipDistance[5];

void main() {
    float h = dot(plane.xyz, position) + plane.w;
    vec3 x = light.w * position - h * light.xyz;
    float c = x.z;
    vec2 ab = camera.xy * x.xy + camera.zw * c;  // pixel (u, v) = ab / c
    gl_ClipDistance[0] = light.w - h;
    gl_ClipDistance[1] = ab.x + 0.5 * c;
    gl_ClipDistance[2] = (tile_size.x - 0.5) * c - ab.x;
    gl_ClipDistance[3] = ab.y + 0.5 * c;
    gl_ClipDistance[4] = (tile_size.y - 0.5) * c - ab.y;
    vec2 atlas = ab + (tile + 0.5) * c;  // framebuffer pixel centres sit at +0.5
    gl_Position = vec4(2.0 * atlas / atlas_size - c, 0.0, c);
}
