#version 330 core
// Differential rendering (Debevec 1998, the form of Jiddi et al. Fig. 5).
//
// Built twice. With RECEIVER defined (the renderer adds the #define after #version), the
// pixel's ray meets the real plane at p; the real color, in linear light, is scaled per channel by E(p, with virtual occlusion) / E(p, without), where
// E = ambient + sum_i power_i g_i(p) O_i(p): the real shadows stay, virtual ones are added.
// Without it: a virtual surface, albedo * E * exposure, shadows between objects included.
// O_i comes from light i's shadow-map tile (hardware 2x2 PCF). Output is sRGB; alpha 1 marks
// virtual surfaces.

const int MAX_LIGHTS = 4;

in vec3 v_position;
in vec3 v_normal;
in vec3 v_albedo;

uniform sampler2D frame;              // the real color frame, sRGB 8-bit, row v = row v
uniform sampler2DShadow shadow_atlas; // tiles of 0.5 x 0.5 in atlas coordinates
uniform vec4 plane;                   // n.x + d = 0, unit n toward the camera
uniform int light_count;
uniform vec3 light_position[MAX_LIGHTS];  // camera frame, metres
uniform vec3 light_power[MAX_LIGHTS];     // share x color x (r^2 / cos) at the plane centre
uniform mat4 light_clip[MAX_LIGHTS];      // camera frame -> light clip space
uniform vec3 ambient;                     // ambient share x ambient color
uniform float exposure;                   // linear value of white under the full light
uniform float depth_bias;                 // in shadow-map depth units

layout(location = 0) out vec4 color;

vec3 to_linear(vec3 s) {
    return mix(s / 12.92, pow((s + 0.055) / 1.055, vec3(2.4)), step(0.04045, s));
}

vec3 to_srgb(vec3 l) {
    l = clamp(l, 0.0, 1.0);
    return mix(12.92 * l, 1.055 * pow(l, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, l));
}

float visibility(int i, vec3 p) {
    vec4 clip = light_clip[i] * vec4(p, 1.0);
    vec3 ndc = clip.xyz / clip.w;
    // Outside the light's cone, or nearer the light than the objects: nothing in the way.
    // Beyond the far plane (receivers behind the objects) depth compares as 1.
    if (clip.w <= 0.0 || any(greaterThan(abs(ndc.xy), vec2(1.0))) || ndc.z < -1.0) {
        return 1.0;
    }
    vec2 tile = vec2(float(i % 2), float(i / 2));
    vec2 uv = (0.5 * ndc.xy + 0.5 + tile) * 0.5;
    return texture(shadow_atlas, vec3(uv, min(0.5 * ndc.z + 0.5, 1.0) - depth_bias));
}

// Irradiance at p with normal n: (with virtual occlusion, without).
void irradiance(vec3 p, vec3 n, out vec3 shadowed, out vec3 full) {
    shadowed = ambient;
    full = ambient;
    for (int i = 0; i < light_count; ++i) {
        vec3 to_light = light_position[i] - p;
        float r2 = dot(to_light, to_light);
        vec3 e = light_power[i] * max(dot(n, to_light), 0.0) * inversesqrt(r2) / r2;
        full += e;
        shadowed += e * visibility(i, p);
    }
}

void main() {
    vec3 shadowed;
    vec3 full;
#ifdef RECEIVER
    vec3 real = texelFetch(frame, ivec2(gl_FragCoord.xy), 0).rgb;
    float along = dot(plane.xyz, v_position);
    color = vec4(real, 0.0);
    if (along < 0.0) {  // the ray meets the plane in front of the camera
        vec3 p = v_position * (-plane.w / along);
        irradiance(p, plane.xyz, shadowed, full);
        if (any(lessThan(shadowed, full))) {  // only virtual shadows pay the round trip
            color.rgb = to_srgb(to_linear(real) * shadowed / max(full, vec3(1e-6)));
        }
    }
#else
    irradiance(v_position, normalize(v_normal), shadowed, full);
    color = vec4(to_srgb(v_albedo * shadowed * exposure), 1.0);
#endif
}
