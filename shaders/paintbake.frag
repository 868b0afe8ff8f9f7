#version 300 es
// paintbake runtime shader, fragment stage (GLSL ES 3.00 / WebGL2).
//
// Lights the surface, then picks and lerps the two shade-level atlases that bracket the lit
// value (paper section 4.1.1, eq. 1-2; SPEC "Semantics"). This is the same math, in the same
// order and with the same names, as the CPU reference renderer
// (crates/paintbake/src/shading.rs: Light::incidence, shade_value, bracket, blend_levels) and
// the WGSL twin paintbake.wgsl (fs_main). Change all three together. The uniforms, their
// types and defaults are documented in README.md beside this file.

precision highp float;
precision highp int;
// Texture results take the sampler's precision, and the fragment default is lowp: too coarse
// for linear colours decoded from sRGB (the darks need more than 8 bits).
precision highp sampler2D;

const int MAX_LEVELS = 8;
const int MAX_LIGHTS = 8;
const int LIGHT_POINT = 0;
const int LIGHT_DIRECTIONAL = 1;
const int LIGHT_SPOT = 2;
const int BLEND_PER_CHANNEL = 0;
const int BLEND_LUMINANCE = 1;
const int MAX_VIEWS = 2;         // view-dependent paintings the shader blends
const int MAX_VIEW_LEVELS = 2;   // shade levels per view painting
const int MAX_VIEW_SHADES = 4;   // MAX_VIEWS * MAX_VIEW_LEVELS

// --- Shade levels (the PAINTBAKE_painted_shading "shadeLevels", sorted by shade) ---
uniform int u_levelCount;                 // 1..8
uniform float u_levelShade[MAX_LEVELS];   // ascending; entries >= u_levelCount unused
// One sampler per level, not a sampler2DArray: each level is its own glTF texture. Uploaded
// as SRGB8_ALPHA8 so that sampling returns linear colour.
uniform sampler2D u_level0;
uniform sampler2D u_level1;
uniform sampler2D u_level2;
uniform sampler2D u_level3;
uniform sampler2D u_level4;
uniform sampler2D u_level5;
uniform sampler2D u_level6;
uniform sampler2D u_level7;
uniform int u_blendMode;                  // 0 per_channel, 1 luminance

// --- Lights (parallel arrays: the same names as the WGSL struct members) ---
uniform vec3 u_ambient;                   // I_a
uniform int u_lightCount;                 // 0..8
uniform int u_lightType[MAX_LIGHTS];      // 0 point, 1 directional, 2 spot
uniform vec3 u_lightPosition[MAX_LIGHTS]; // world; point and spot
uniform vec3 u_lightDirection[MAX_LIGHTS];// unit, the way the light travels; directional, spot
uniform vec3 u_lightDiffuse[MAX_LIGHTS];  // I_d, already times intensity
uniform vec3 u_lightSpecular[MAX_LIGHTS]; // I_s, already times intensity
uniform vec3 u_lightAttenuation[MAX_LIGHTS]; // c0, c1, c2
uniform vec2 u_lightCone[MAX_LIGHTS];     // spot: cos(inner), cos(outer)

// --- Surface ---
uniform vec3 u_eye;                       // world-space eye position
uniform float u_shininessFactor;          // default specular exponent e
uniform int u_hasShininessMap;            // 1: e = u_shininessMap.r * 255
uniform sampler2D u_shininessMap;         // linear data (RGBA8, not sRGB)
uniform int u_hasNormalMap;               // 1: perturb n by u_normalMap
uniform sampler2D u_normalMap;            // tangent-space normals, linear data (RGBA8)

// --- View-dependent paintings (the extension's "viewPaintings"; paper 4.1.2, eq. 3-4) ---
// Two paintings of up to two shade levels each: with the base levels, the normal and the
// shininess map that is 16 samplers, WebGL2's guaranteed minimum per fragment shader.
uniform int u_viewCount;                       // 0..2
uniform vec3 u_viewEye[MAX_VIEWS];             // p_e, the painting camera's eye
uniform vec3 u_viewAt[MAX_VIEWS];              // p_a, its at point
uniform float u_viewCutoff[MAX_VIEWS];         // d_m, 0 < d_m < 1
uniform float u_viewFalloff[MAX_VIEWS];        // f > 1
uniform int u_viewLevelCount[MAX_VIEWS];       // 1..2
uniform float u_viewLevelShade[MAX_VIEW_SHADES]; // painting k, level j at k * 2 + j; ascending
uniform sampler2D u_view0Mask;                 // visibility x mask x alpha, linear (R)
uniform sampler2D u_view0Level0;               // colour, sRGB-decoded like u_level0
uniform sampler2D u_view0Level1;
uniform sampler2D u_view1Mask;
uniform sampler2D u_view1Level0;
uniform sampler2D u_view1Level1;

// --- Output ---
uniform int u_outputSrgb;                 // 1: encode sRGB here (WebGL2's default framebuffer
                                          // is not sRGB); 0: write linear
uniform int u_debugShade;                 // 1: show the shade value as grey instead

in vec3 v_worldPosition;
in vec3 v_worldNormal;
in vec4 v_worldTangent;
in vec2 v_uv;

layout(location = 0) out vec4 o_color;

// x^e with pow(0, 0) = 1 and pow(0, e > 0) = 0, as IEEE 754 pow (Rust's powf, which the CPU
// twin uses) defines them; GLSL leaves pow undefined at x = 0, and e = 0 can come from a
// shininess texel of 0.
float powSafe(float x, float e) {
    if (x > 0.0) {
        return pow(x, e);
    }
    return e == 0.0 ? 1.0 : 0.0;
}

// The unit vector l towards light i and its attenuation at p, the spot cone included
// (shading.rs: Light::incidence).
void incidence(int i, vec3 p, out vec3 l, out float att) {
    if (u_lightType[i] == LIGHT_DIRECTIONAL) {
        l = -u_lightDirection[i];
        att = 1.0;
        return;
    }
    vec3 toLight = u_lightPosition[i] - p;
    float d = length(toLight);
    // A light exactly at p has no direction; fall back to its travel direction like the CPU
    // twin rather than dividing by zero.
    l = d > 0.0 ? toLight / d : -u_lightDirection[i];
    vec3 c = u_lightAttenuation[i];
    att = 1.0 / (c.x + c.y * d + c.z * d * d);
    if (u_lightType[i] == LIGHT_SPOT) {
        // KHR_lights_punctual's recommended falloff: a squared linear ramp in the cosine
        // between the outer and the inner cone.
        float cosInner = u_lightCone[i].x;
        float cosOuter = u_lightCone[i].y;
        float cd = dot(u_lightDirection[i], -l);
        float ramp = clamp((cd - cosOuter) / max(cosInner - cosOuter, 1e-4), 0.0, 1.0);
        att *= ramp * ramp;
    }
}

// The shade value s (rgb) at p with unit normal n, seen from u_eye, with exponent e
// (shading.rs: shade_value): s = I_a + sum att * (I_d max(n.l, 0) + I_s max(r.v, 0)^e).
vec3 shadeValue(vec3 p, vec3 n, float e) {
    vec3 toEye = u_eye - p;
    float eyeDistance = length(toEye);
    vec3 v = eyeDistance > 0.0 ? toEye / eyeDistance : vec3(0.0); // normalize_or_zero
    vec3 s = u_ambient;
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        if (i >= u_lightCount) {
            break;
        }
        vec3 l;
        float att;
        incidence(i, p, l, att);
        float nDotL = dot(n, l);
        float diffuse = max(nDotL, 0.0);
        // No highlight on the side facing away from the light.
        float specular = 0.0;
        if (nDotL > 0.0) {
            vec3 r = 2.0 * nDotL * n - l; // reflect(-l, n)
            specular = powSafe(max(dot(r, v), 0.0), e);
        }
        s += att * (u_lightDiffuse[i] * diffuse + u_lightSpecular[i] * specular);
    }
    return s;
}

// The levels lo, hi that bracket shade x and the weight w of hi (paper eq. 1-2), clamped to
// the end levels outside their range (shading.rs: bracket). Levels are strictly ascending,
// so the division below never sees a zero: the loop only stops where shade[i] < x <=
// shade[i+1].
void bracket(float x, out int lo, out int hi, out float w) {
    int last = u_levelCount - 1;
    lo = 0;
    hi = 0;
    w = 0.0;
    if (last <= 0 || x <= u_levelShade[0]) {
        return;
    }
    if (x >= u_levelShade[last]) {
        lo = last;
        hi = last;
        return;
    }
    for (int i = 0; i < MAX_LEVELS - 1; ++i) {
        if (i >= last) {
            break;
        }
        if (x <= u_levelShade[i + 1]) {
            lo = i;
            hi = i + 1;
            w = (x - u_levelShade[i]) / (u_levelShade[i + 1] - u_levelShade[i]);
            return;
        }
    }
    // Only a NaN shade gets here; it keeps level 0.
}

// The colour of view painting k at shade s from its level samples c0, c1 (bracketed and
// clamped like the base levels; with two levels at most, the bracket is one clamped lerp).
vec3 viewColor(int k, vec3 c0, vec3 c1, vec3 s) {
    if (u_viewLevelCount[k] < 2) {
        return c0;
    }
    float d0 = u_viewLevelShade[k * MAX_VIEW_LEVELS];
    float d1 = u_viewLevelShade[k * MAX_VIEW_LEVELS + 1];
    if (u_blendMode == BLEND_LUMINANCE) {
        float w = clamp(((s.r + s.g + s.b) / 3.0 - d0) / (d1 - d0), 0.0, 1.0);
        return mix(c0, c1, w);
    }
    vec3 w = clamp((s - d0) / (d1 - d0), 0.0, 1.0);
    return mix(c0, c1, w);
}

// The fade w_v of view painting k seen from u_eye (paper eq. 3-4, "d > 0" read as d > d_m;
// shading.rs: view_weight).
float viewWeight(int k) {
    vec3 painted = u_viewEye[k] - u_viewAt[k];
    vec3 current = u_eye - u_viewAt[k];
    float lp = length(painted);
    float lc = length(current);
    float d = (lp > 0.0 && lc > 0.0) ? dot(painted / lp, current / lc) : 0.0;
    float dm = u_viewCutoff[k];
    return d > dm ? pow((d - dm) / (1.0 - dm), u_viewFalloff[k]) : 0.0;
}

// The exact sRGB encoding curve (IEC 61966-2-1), clamped to [0,1] first like
// imaging::linear_to_srgb (pow of a negative is undefined).
vec3 linearToSrgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    vec3 low = c * 12.92;
    vec3 high = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(high, low, vec3(lessThanEqual(c, vec3(0.0031308))));
}

void main() {
    // Every texture is sampled here, in uniform control flow (the branches below depend on
    // uniforms only), so that the implicit derivatives behind mip selection are defined.
    // Unused level slots are skipped rather than sampled.
    vec3 t[MAX_LEVELS];
    for (int k = 0; k < MAX_LEVELS; ++k) {
        t[k] = vec3(0.0);
    }
    t[0] = texture(u_level0, v_uv).rgb;
    if (u_levelCount > 1) { t[1] = texture(u_level1, v_uv).rgb; }
    if (u_levelCount > 2) { t[2] = texture(u_level2, v_uv).rgb; }
    if (u_levelCount > 3) { t[3] = texture(u_level3, v_uv).rgb; }
    if (u_levelCount > 4) { t[4] = texture(u_level4, v_uv).rgb; }
    if (u_levelCount > 5) { t[5] = texture(u_level5, v_uv).rgb; }
    if (u_levelCount > 6) { t[6] = texture(u_level6, v_uv).rgb; }
    if (u_levelCount > 7) { t[7] = texture(u_level7, v_uv).rgb; }
    // View paintings: mask in .x, and up to two colour levels each.
    vec4 viewMask = vec4(0.0);
    vec3 v[MAX_VIEW_SHADES];
    for (int k = 0; k < MAX_VIEW_SHADES; ++k) {
        v[k] = vec3(0.0);
    }
    if (u_viewCount > 0) {
        viewMask.x = texture(u_view0Mask, v_uv).r;
        v[0] = texture(u_view0Level0, v_uv).rgb;
        if (u_viewLevelCount[0] > 1) { v[1] = texture(u_view0Level1, v_uv).rgb; }
    }
    if (u_viewCount > 1) {
        viewMask.y = texture(u_view1Mask, v_uv).r;
        v[2] = texture(u_view1Level0, v_uv).rgb;
        if (u_viewLevelCount[1] > 1) { v[3] = texture(u_view1Level1, v_uv).rgb; }
    }

    // Normal: the interpolated vertex normal, renormalised, optionally perturbed by the
    // tangent-space normal map (paper 4.1.1: the bump map alters n before shading).
    vec3 n = normalize(v_worldNormal);
    if (u_hasNormalMap == 1) {
        vec3 tangent = normalize(v_worldTangent.xyz);
        vec3 bitangent = v_worldTangent.w * cross(n, tangent);
        vec3 texel = texture(u_normalMap, v_uv).rgb;
        n = normalize(mat3(tangent, bitangent, n) * (2.0 * texel - 1.0));
    }

    // Specular exponent: the 8-bit exponent of the shininess atlas, or the default.
    float e = u_shininessFactor;
    if (u_hasShininessMap == 1) {
        e = texture(u_shininessMap, v_uv).r * 255.0;
    }

    vec3 s = shadeValue(v_worldPosition, n, e);

    vec3 color = vec3(0.0);
    if (u_debugShade == 1) {
        // The paper's "intensity values" view: the mean shade as grey.
        color = vec3(clamp((s.r + s.g + s.b) / 3.0, 0.0, 1.0));
    } else if (u_blendMode == BLEND_LUMINANCE) {
        // One bracket on the mean of s for all channels.
        int lo;
        int hi;
        float w;
        bracket((s.r + s.g + s.b) / 3.0, lo, hi, w);
        color = mix(t[lo], t[hi], w);
    } else {
        // per_channel: channel c brackets on s[c] and takes channel c of its two levels.
        for (int c = 0; c < 3; ++c) {
            int lo;
            int hi;
            float w;
            bracket(s[c], lo, hi, w);
            color[c] = mix(t[lo][c], t[hi][c], w);
        }
    }

    // View-dependent paintings override the base coat (paper 4.1.2; shading.rs:
    // combine_views): w_k = w_v x mask; normalised when they sum to one or more, the base
    // coat filling in when they sum to less. Not in the debug-shade view.
    if (u_debugShade == 0 && u_viewCount > 0) {
        float weightSum = 0.0;
        vec3 viewSum = vec3(0.0);
        for (int k = 0; k < MAX_VIEWS; ++k) {
            if (k >= u_viewCount) {
                break;
            }
            float w = viewWeight(k) * viewMask[k];
            viewSum += w * viewColor(k, v[k * MAX_VIEW_LEVELS], v[k * MAX_VIEW_LEVELS + 1], s);
            weightSum += w;
        }
        color = weightSum >= 1.0 ? viewSum / weightSum : viewSum + (1.0 - weightSum) * color;
    }

    o_color = vec4(u_outputSrgb == 1 ? linearToSrgb(color) : color, 1.0);
}
