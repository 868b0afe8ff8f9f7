#version 300 es
// paintbake runtime shader, vertex stage (GLSL ES 3.00 / WebGL2).
//
// Moves the mesh into world space, because the lighting in paintbake.frag is the world-space
// model of SPEC "Semantics" (Lighting) and the CPU reference renderer
// (crates/paintbake/src/shading.rs) works in world space too. The WGSL twin is
// paintbake.wgsl (vs_main); the uniforms are documented in README.md beside this file.

// highp everywhere: positions in metres and the light distances derived from them need
// full float precision, and WebGL2 guarantees highp in both stages.
precision highp float;
precision highp int;

uniform mat4 u_model;        // object -> world (the node's global transform)
uniform mat4 u_view;         // world -> camera
uniform mat4 u_projection;   // camera -> clip
uniform mat3 u_normalMatrix; // transpose(inverse(mat3(u_model))): keeps normals
                             // perpendicular under non-uniform scale

// The glTF attributes. Fixed locations so that a host can bind them without querying.
layout(location = 0) in vec3 a_position;  // POSITION
layout(location = 1) in vec3 a_normal;    // NORMAL
layout(location = 2) in vec4 a_tangent;   // TANGENT (xyz, w = handedness); only read when
                                          // u_hasNormalMap = 1, so meshes without
                                          // tangents may leave it a constant attribute
layout(location = 3) in vec2 a_texcoord0; // TEXCOORD_0 = the atlas UVs

out vec3 v_worldPosition;
out vec3 v_worldNormal;  // not normalised here: the fragment stage renormalises after
                         // interpolation anyway
out vec4 v_worldTangent; // xyz in world space, w = handedness (unchanged)
out vec2 v_uv;

void main() {
    vec4 world = u_model * vec4(a_position, 1.0);
    v_worldPosition = world.xyz;
    v_worldNormal = u_normalMatrix * a_normal;
    // Tangents lie in the surface, so they transform like positions (the model matrix),
    // not like normals.
    v_worldTangent = vec4(mat3(u_model) * a_tangent.xyz, a_tangent.w);
    v_uv = a_texcoord0;
    gl_Position = u_projection * u_view * world;
}
