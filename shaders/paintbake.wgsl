// paintbake runtime shader (WGSL / WebGPU): vertex entry point vs_main, fragment entry point
// fs_main.
//
// The twin of paintbake.vert + paintbake.frag (GLSL ES 3.00): the same math, in the same order
// and with the same uniform names, and the CPU reference renderer
// (crates/paintbake/src/shading.rs: Light::incidence, shade_value, bracket, blend_levels) is
// the reference for both. Change all three together. Lights the surface in world space, then
// picks and lerps the two shade-level atlases that bracket the lit value (paper section
// 4.1.1, eq. 1-2; SPEC "Semantics"). The bindings and the byte layout of Params are
// documented in README.md beside this file (a test checks the table against this file).

const MAX_LEVELS: i32 = 8;
const MAX_LIGHTS: i32 = 8;
const LIGHT_DIRECTIONAL: i32 = 1;
const LIGHT_SPOT: i32 = 2;
const BLEND_LUMINANCE: i32 = 1;
const MAX_VIEWS: i32 = 2;       // view-dependent paintings the shader blends
const MAX_VIEW_LEVELS: i32 = 2; // shade levels per view painting

// Every non-texture uniform, in one uniform buffer. WGSL has no bool in host-shareable memory,
// so flags are i32 (0 or 1) here and in the GLSL. Arrays of scalars and vec2 would need a
// 16-byte element stride in the uniform address space anyway, so they are arrays of vec4 with
// the value in .x (.xy for the cone); the GLSL declares the plain types under the same names.
struct Params {
    u_model: mat4x4<f32>,        // object -> world (the node's global transform)
    u_view: mat4x4<f32>,         // world -> camera
    u_projection: mat4x4<f32>,   // camera -> clip
    u_normalMatrix: mat3x3<f32>, // transpose(inverse(mat3(u_model))); columns padded to 16 B
    u_eye: vec3<f32>,            // world-space eye position
    u_levelCount: i32,           // 1..8
    u_ambient: vec3<f32>,        // I_a
    u_lightCount: i32,           // 0..8
    u_shininessFactor: f32,      // default specular exponent e
    u_hasShininessMap: i32,      // 1: e = u_shininessMap.r * 255
    u_hasNormalMap: i32,         // 1: perturb n by u_normalMap
    u_blendMode: i32,            // 0 per_channel, 1 luminance
    u_outputSrgb: i32,           // 1: encode sRGB in the shader (for a non-sRGB target)
    u_debugShade: i32,           // 1: show the shade value as grey instead
    u_viewCount: i32,            // 0..2 view-dependent paintings
    u_levelShade: array<vec4<f32>, 8>,       // .x: ascending shades of the levels
    u_lightType: array<vec4<i32>, 8>,        // .x: 0 point, 1 directional, 2 spot
    u_lightPosition: array<vec3<f32>, 8>,    // world; point and spot
    u_lightDirection: array<vec3<f32>, 8>,   // unit, the way the light travels
    u_lightDiffuse: array<vec3<f32>, 8>,     // I_d, already times intensity
    u_lightSpecular: array<vec3<f32>, 8>,    // I_s, already times intensity
    u_lightAttenuation: array<vec3<f32>, 8>, // c0, c1, c2
    u_lightCone: array<vec4<f32>, 8>,        // .xy: spot cos(inner), cos(outer)
    u_viewEye: array<vec3<f32>, 2>,          // p_e of view painting k
    u_viewAt: array<vec3<f32>, 2>,           // p_a of view painting k
    u_viewCutoff: array<vec4<f32>, 2>,       // .x: d_m, 0 < d_m < 1
    u_viewFalloff: array<vec4<f32>, 2>,      // .x: f > 1
    u_viewLevelCount: array<vec4<i32>, 2>,   // .x: 1..2
    u_viewLevelShade: array<vec4<f32>, 4>,   // .x: painting k, level j at k * 2 + j
}

@group(0) @binding(0) var<uniform> params: Params;
// One filtering sampler (linear, mipmapped, repeat) for every texture.
@group(0) @binding(1) var u_sampler: sampler;
// One texture per shade level, not a texture array: each level is its own glTF texture.
// Created as rgba8unorm-srgb so that sampling returns linear colour.
@group(0) @binding(2) var u_level0: texture_2d<f32>;
@group(0) @binding(3) var u_level1: texture_2d<f32>;
@group(0) @binding(4) var u_level2: texture_2d<f32>;
@group(0) @binding(5) var u_level3: texture_2d<f32>;
@group(0) @binding(6) var u_level4: texture_2d<f32>;
@group(0) @binding(7) var u_level5: texture_2d<f32>;
@group(0) @binding(8) var u_level6: texture_2d<f32>;
@group(0) @binding(9) var u_level7: texture_2d<f32>;
// Tangent-space normals and 8-bit exponents: linear data (rgba8unorm, not sRGB).
@group(0) @binding(10) var u_normalMap: texture_2d<f32>;
@group(0) @binding(11) var u_shininessMap: texture_2d<f32>;
// View-dependent paintings (paper 4.1.2): the mask is linear data (visibility x mask x
// alpha in .r), the levels sRGB colour like the base levels. 16 textures in all, WebGPU's
// default limit per stage.
@group(0) @binding(12) var u_view0Mask: texture_2d<f32>;
@group(0) @binding(13) var u_view0Level0: texture_2d<f32>;
@group(0) @binding(14) var u_view0Level1: texture_2d<f32>;
@group(0) @binding(15) var u_view1Mask: texture_2d<f32>;
@group(0) @binding(16) var u_view1Level0: texture_2d<f32>;
@group(0) @binding(17) var u_view1Level1: texture_2d<f32>;

// The glTF attributes, at the same locations as in paintbake.vert.
struct VertexIn {
    @location(0) position: vec3<f32>,  // POSITION
    @location(1) normal: vec3<f32>,    // NORMAL
    @location(2) tangent: vec4<f32>,   // TANGENT (xyz, w = handedness); only read when
                                       // u_hasNormalMap = 1
    @location(3) texcoord0: vec2<f32>, // TEXCOORD_0 = the atlas UVs
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) worldPosition: vec3<f32>,
    @location(1) worldNormal: vec3<f32>,  // renormalised in fs_main after interpolation
    @location(2) worldTangent: vec4<f32>, // xyz in world space, w = handedness
    @location(3) uv: vec2<f32>,
}

@vertex
fn vs_main(input: VertexIn) -> VertexOut {
    var output: VertexOut;
    let world = params.u_model * vec4<f32>(input.position, 1.0);
    output.worldPosition = world.xyz;
    output.worldNormal = params.u_normalMatrix * input.normal;
    // Tangents lie in the surface, so they transform like positions (the model matrix),
    // not like normals.
    let model3 = mat3x3<f32>(params.u_model[0].xyz, params.u_model[1].xyz, params.u_model[2].xyz);
    output.worldTangent = vec4<f32>(model3 * input.tangent.xyz, input.tangent.w);
    output.uv = input.texcoord0;
    output.clip = params.u_projection * params.u_view * world;
    return output;
}

// x^e with pow(0, 0) = 1 and pow(0, e > 0) = 0, as IEEE 754 pow (Rust's powf, which the CPU
// twin uses) defines them; WGSL leaves pow undefined at x = 0, and e = 0 can come from a
// shininess texel of 0.
fn powSafe(x: f32, e: f32) -> f32 {
    if (x > 0.0) {
        return pow(x, e);
    }
    return select(0.0, 1.0, e == 0.0);
}

struct Incidence {
    l: vec3<f32>,
    att: f32,
}

// The unit vector l towards light i and its attenuation at p, the spot cone included
// (shading.rs: Light::incidence).
fn incidence(i: i32, p: vec3<f32>) -> Incidence {
    let direction = params.u_lightDirection[i];
    if (params.u_lightType[i].x == LIGHT_DIRECTIONAL) {
        return Incidence(-direction, 1.0);
    }
    let toLight = params.u_lightPosition[i] - p;
    let d = length(toLight);
    // A light exactly at p has no direction; fall back to its travel direction like the CPU
    // twin rather than dividing by zero.
    var l = -direction;
    if (d > 0.0) {
        l = toLight / d;
    }
    let c = params.u_lightAttenuation[i];
    var att = 1.0 / (c.x + c.y * d + c.z * d * d);
    if (params.u_lightType[i].x == LIGHT_SPOT) {
        // KHR_lights_punctual's recommended falloff: a squared linear ramp in the cosine
        // between the outer and the inner cone.
        let cosInner = params.u_lightCone[i].x;
        let cosOuter = params.u_lightCone[i].y;
        let cd = dot(direction, -l);
        let ramp = clamp((cd - cosOuter) / max(cosInner - cosOuter, 1e-4), 0.0, 1.0);
        att *= ramp * ramp;
    }
    return Incidence(l, att);
}

// The shade value s (rgb) at p with unit normal n, seen from u_eye, with exponent e
// (shading.rs: shade_value): s = I_a + sum att * (I_d max(n.l, 0) + I_s max(r.v, 0)^e).
fn shadeValue(p: vec3<f32>, n: vec3<f32>, e: f32) -> vec3<f32> {
    let toEye = params.u_eye - p;
    let eyeDistance = length(toEye);
    var v = vec3<f32>(0.0); // normalize_or_zero
    if (eyeDistance > 0.0) {
        v = toEye / eyeDistance;
    }
    var s = params.u_ambient;
    for (var i = 0; i < MAX_LIGHTS; i++) {
        if (i >= params.u_lightCount) {
            break;
        }
        let inc = incidence(i, p);
        let l = inc.l;
        let nDotL = dot(n, l);
        let diffuse = max(nDotL, 0.0);
        // No highlight on the side facing away from the light.
        var specular = 0.0;
        if (nDotL > 0.0) {
            let r = 2.0 * nDotL * n - l; // reflect(-l, n)
            specular = powSafe(max(dot(r, v), 0.0), e);
        }
        s += inc.att * (params.u_lightDiffuse[i] * diffuse + params.u_lightSpecular[i] * specular);
    }
    return s;
}

struct Bracket {
    lo: i32,
    hi: i32,
    w: f32,
}

// The levels lo, hi that bracket shade x and the weight w of hi (paper eq. 1-2), clamped to
// the end levels outside their range (shading.rs: bracket). Levels are strictly ascending,
// so the division below never sees a zero: the loop only stops where shade[i] < x <=
// shade[i+1].
fn bracket(x: f32) -> Bracket {
    let last = params.u_levelCount - 1;
    if (last <= 0 || x <= params.u_levelShade[0].x) {
        return Bracket(0, 0, 0.0);
    }
    if (x >= params.u_levelShade[last].x) {
        return Bracket(last, last, 0.0);
    }
    for (var i = 0; i < MAX_LEVELS - 1; i++) {
        if (i >= last) {
            break;
        }
        let d0 = params.u_levelShade[i].x;
        let d1 = params.u_levelShade[i + 1].x;
        if (x <= d1) {
            return Bracket(i, i + 1, (x - d0) / (d1 - d0));
        }
    }
    // Only a NaN shade gets here; it keeps level 0.
    return Bracket(0, 0, 0.0);
}

// The colour of view painting k at shade s from its level samples c0, c1 (bracketed and
// clamped like the base levels; with two levels at most, the bracket is one clamped lerp).
fn viewColor(k: i32, c0: vec3<f32>, c1: vec3<f32>, s: vec3<f32>) -> vec3<f32> {
    if (params.u_viewLevelCount[k].x < 2) {
        return c0;
    }
    let d0 = params.u_viewLevelShade[k * MAX_VIEW_LEVELS].x;
    let d1 = params.u_viewLevelShade[k * MAX_VIEW_LEVELS + 1].x;
    if (params.u_blendMode == BLEND_LUMINANCE) {
        let w = clamp(((s.r + s.g + s.b) / 3.0 - d0) / (d1 - d0), 0.0, 1.0);
        return mix(c0, c1, vec3<f32>(w));
    }
    let w = clamp((s - vec3<f32>(d0)) / (d1 - d0), vec3<f32>(0.0), vec3<f32>(1.0));
    return mix(c0, c1, w);
}

// The fade w_v of view painting k seen from u_eye (paper eq. 3-4, "d > 0" read as d > d_m;
// shading.rs: view_weight).
fn viewWeight(k: i32) -> f32 {
    let painted = params.u_viewEye[k] - params.u_viewAt[k];
    let current = params.u_eye - params.u_viewAt[k];
    let lp = length(painted);
    let lc = length(current);
    var d = 0.0;
    if (lp > 0.0 && lc > 0.0) {
        d = dot(painted / lp, current / lc);
    }
    let dm = params.u_viewCutoff[k].x;
    if (d > dm) {
        return pow((d - dm) / (1.0 - dm), params.u_viewFalloff[k].x);
    }
    return 0.0;
}

// The exact sRGB encoding curve (IEC 61966-2-1), clamped to [0,1] first like
// imaging::linear_to_srgb (pow of a negative is undefined).
fn linearToSrgb(linear: vec3<f32>) -> vec3<f32> {
    let c = clamp(linear, vec3<f32>(0.0), vec3<f32>(1.0));
    let low = c * 12.92;
    let high = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(high, low, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_main(input: VertexOut) -> @location(0) vec4<f32> {
    // Every texture is sampled here, in uniform control flow (the branches below depend on
    // uniforms only), because textureSample needs implicit derivatives for mip selection.
    // Unused level slots are skipped rather than sampled.
    var t: array<vec3<f32>, 8>;
    t[0] = textureSample(u_level0, u_sampler, input.uv).rgb;
    if (params.u_levelCount > 1) { t[1] = textureSample(u_level1, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 2) { t[2] = textureSample(u_level2, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 3) { t[3] = textureSample(u_level3, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 4) { t[4] = textureSample(u_level4, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 5) { t[5] = textureSample(u_level5, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 6) { t[6] = textureSample(u_level6, u_sampler, input.uv).rgb; }
    if (params.u_levelCount > 7) { t[7] = textureSample(u_level7, u_sampler, input.uv).rgb; }
    // View paintings: mask k in viewMask[k], and up to two colour levels each.
    var viewMask = vec2<f32>(0.0);
    var v: array<vec3<f32>, 4>;
    if (params.u_viewCount > 0) {
        viewMask.x = textureSample(u_view0Mask, u_sampler, input.uv).r;
        v[0] = textureSample(u_view0Level0, u_sampler, input.uv).rgb;
        if (params.u_viewLevelCount[0].x > 1) { v[1] = textureSample(u_view0Level1, u_sampler, input.uv).rgb; }
    }
    if (params.u_viewCount > 1) {
        viewMask.y = textureSample(u_view1Mask, u_sampler, input.uv).r;
        v[2] = textureSample(u_view1Level0, u_sampler, input.uv).rgb;
        if (params.u_viewLevelCount[1].x > 1) { v[3] = textureSample(u_view1Level1, u_sampler, input.uv).rgb; }
    }

    // Normal: the interpolated vertex normal, renormalised, optionally perturbed by the
    // tangent-space normal map (paper 4.1.1: the bump map alters n before shading).
    var n = normalize(input.worldNormal);
    if (params.u_hasNormalMap == 1) {
        let tangent = normalize(input.worldTangent.xyz);
        let bitangent = input.worldTangent.w * cross(n, tangent);
        let texel = textureSample(u_normalMap, u_sampler, input.uv).rgb;
        n = normalize(mat3x3<f32>(tangent, bitangent, n) * (2.0 * texel - 1.0));
    }

    // Specular exponent: the 8-bit exponent of the shininess atlas, or the default.
    var e = params.u_shininessFactor;
    if (params.u_hasShininessMap == 1) {
        e = textureSample(u_shininessMap, u_sampler, input.uv).r * 255.0;
    }

    let s = shadeValue(input.worldPosition, n, e);

    var color = vec3<f32>(0.0);
    if (params.u_debugShade == 1) {
        // The paper's "intensity values" view: the mean shade as grey.
        color = vec3<f32>(clamp((s.r + s.g + s.b) / 3.0, 0.0, 1.0));
    } else if (params.u_blendMode == BLEND_LUMINANCE) {
        // One bracket on the mean of s for all channels.
        let b = bracket((s.r + s.g + s.b) / 3.0);
        color = mix(t[b.lo], t[b.hi], b.w);
    } else {
        // per_channel: channel c brackets on s[c] and takes channel c of its two levels.
        for (var c = 0; c < 3; c++) {
            let b = bracket(s[c]);
            color[c] = mix(t[b.lo][c], t[b.hi][c], b.w);
        }
    }

    // View-dependent paintings override the base coat (paper 4.1.2; shading.rs:
    // combine_views): w_k = w_v x mask; normalised when they sum to one or more, the base
    // coat filling in when they sum to less. Not in the debug-shade view.
    if (params.u_debugShade == 0 && params.u_viewCount > 0) {
        var weightSum = 0.0;
        var viewSum = vec3<f32>(0.0);
        for (var k = 0; k < MAX_VIEWS; k++) {
            if (k >= params.u_viewCount) {
                break;
            }
            let w = viewWeight(k) * viewMask[k];
            viewSum += w * viewColor(k, v[k * MAX_VIEW_LEVELS], v[k * MAX_VIEW_LEVELS + 1], s);
            weightSum += w;
        }
        if (weightSum >= 1.0) {
            color = viewSum / weightSum;
        } else {
            color = viewSum + (1.0 - weightSum) * color;
        }
    }

    if (params.u_outputSrgb == 1) {
        color = linearToSrgb(color);
    }
    return vec4<f32>(color, 1.0);
}
