// paintbake runtime shading for three.js: a GLTFLoader plugin for the material extension
// PAINTBAKE_painted_shading (SPEC "Output").
//
//   import { PaintbakeShadingPlugin } from './paintbake-three.js';
//   let paintbake;
//   loader.register((parser) => (paintbake = new PaintbakeShadingPlugin(parser)));
//   const gltf = await loader.loadAsync('asset.glb');   // gltf.paintbake === paintbake
//   paintbake.setLights([{ type: 'directional', direction: [0, -1, 0], diffuse: [1, 1, 1] }]);
//
// Every material that carries the extension becomes a THREE.ShaderMaterial (GLSL3) running
// paintbake.vert / paintbake.frag beside this module, unchanged but for their `#version` line
// (three writes its own). This module only fills the uniforms exactly as shaders/README.md
// documents them; the lighting and blending math lives in the shaders alone.
//
// Options (second constructor argument, all optional):
//   shaders:      { vertex, fragment } GLSL sources, or a Promise of them (default: fetched
//                 as text from paintbake.vert / paintbake.frag relative to this module).
//   shaderBaseUrl: where to fetch them from instead (a URL or string ending in '/').
//   lights:       initial app lights (see setLights); default: the asset's KHR lights.
//   ambient:      initial I_a [r, g, b]; default: the asset's extras.paintbake.ambient.
//   outputSrgb:   u_outputSrgb (default true: WebGL2's default framebuffer is not sRGB).
//   debugShade:   u_debugShade (default false).

import * as THREE from 'three';

export const EXTENSION_NAME = 'PAINTBAKE_painted_shading';
export const MAX_LEVELS = 8;
export const MAX_LIGHTS = 8;
export const MAX_VIEWS = 2;
export const MAX_VIEW_LEVELS = 2;

const LIGHT_TYPES = { point: 0, directional: 1, spot: 2 };
const BLEND_MODES = { per_channel: 0, luminance: 1 };

/** Fetches paintbake.vert and paintbake.frag as text from `baseUrl`. */
export async function loadPaintbakeShaders(baseUrl = new URL('./', import.meta.url)) {
  const base = new URL(String(baseUrl), import.meta.url);
  const get = async (name) => {
    const url = new URL(name, base);
    const response = await fetch(url);
    if (!response.ok) {
      throw new Error(`paintbake: cannot fetch ${url}: HTTP ${response.status}`);
    }
    return response.text();
  };
  const [vertex, fragment] = await Promise.all([get('paintbake.vert'), get('paintbake.frag')]);
  return { vertex, fragment };
}

// three prepends its own `#version 300 es` (glslVersion GLSL3) and prefix, so the file's own
// version directive has to go; nothing else of the sources is touched.
function stripVersion(source) {
  return source.replace(/^\s*#version[^\n]*\n/, '');
}

const shaderCache = new Map();
function defaultShaders(baseUrl) {
  const key = String(baseUrl ?? '');
  if (!shaderCache.has(key)) {
    shaderCache.set(key, loadPaintbakeShaders(baseUrl ?? new URL('./', import.meta.url)));
  }
  return shaderCache.get(key);
}

function vec3(value, fallback) {
  if (value === undefined || value === null) return fallback.slice();
  if (value.isVector3 || value.isColor) return value.toArray();
  if (value.length !== 3 || ![...value].every(Number.isFinite)) {
    throw new Error(`paintbake: expected 3 numbers, got ${JSON.stringify(value)}`);
  }
  return [...value];
}

/**
 * One light in the form of shaders/README.md's uniforms (u_lightType, u_lightPosition,
 * u_lightDirection, u_lightDiffuse, u_lightSpecular, u_lightAttenuation, u_lightCone):
 *   { type: 'point' | 'directional' | 'spot' (or 0 | 1 | 2),
 *     position: [x, y, z],            world; point, spot (default [0, 0, 0])
 *     direction: [x, y, z],           the way the light travels; directional, spot
 *                                     (default [0, -1, 0]; normalised here)
 *     diffuse: [r, g, b],             I_d (default [1, 1, 1])
 *     specular: [r, g, b],            I_s (default = diffuse)
 *     attenuation: [c0, c1, c2],      (default [1, 0, 0])
 *     cone: [cosInner, cosOuter] }    spot (default [cos 0, cos pi/4])
 */
export function normalizeLight(light) {
  const type = typeof light.type === 'number' ? light.type : LIGHT_TYPES[light.type];
  if (![0, 1, 2].includes(type)) {
    throw new Error(`paintbake: unknown light type ${JSON.stringify(light.type)}`);
  }
  const direction = new THREE.Vector3(...vec3(light.direction, [0, -1, 0]));
  if (!(direction.lengthSq() > 0)) throw new Error('paintbake: a light direction is zero');
  direction.normalize();
  const diffuse = vec3(light.diffuse, [1, 1, 1]);
  const cone = light.cone ?? [1, Math.cos(Math.PI / 4)];
  return {
    type,
    position: vec3(light.position, [0, 0, 0]),
    direction: direction.toArray(),
    diffuse,
    specular: vec3(light.specular, diffuse),
    attenuation: vec3(light.attenuation, [1, 0, 0]),
    cone: [cone[0], cone[1]],
  };
}

// The README light of a three light node created by GLTFLoader from KHR_lights_punctual:
// world translation, world -Z, I_d / I_s / c from extras.paintbake (else colour x intensity).
function lightFromNode(node) {
  node.updateWorldMatrix(true, false);
  const m = node.matrixWorld;
  const position = new THREE.Vector3().setFromMatrixPosition(m);
  const direction = new THREE.Vector3().setFromMatrixColumn(m, 2).negate();
  const extras = node.userData?.paintbake ?? {};
  const scaled = node.color.clone().multiplyScalar(node.intensity).toArray();
  let type = LIGHT_TYPES.point;
  let cone;
  if (node.isDirectionalLight) type = LIGHT_TYPES.directional;
  if (node.isSpotLight) {
    type = LIGHT_TYPES.spot;
    // GLTFLoader: angle = outerConeAngle, penumbra = 1 - inner / outer.
    const outer = node.angle;
    const inner = (1 - node.penumbra) * outer;
    cone = [Math.cos(inner), Math.cos(outer)];
  }
  return normalizeLight({
    type,
    position: position.toArray(),
    direction: direction.lengthSq() > 0 ? direction.toArray() : [0, -1, 0],
    diffuse: extras.diffuse ?? scaled,
    specular: extras.specular ?? extras.diffuse ?? scaled,
    attenuation: extras.attenuation ?? [1, 0, 0],
    cone,
  });
}

function makeUniforms() {
  const filled = (n, pattern) => {
    const a = new Float32Array(n * pattern.length);
    for (let i = 0; i < n; i++) a.set(pattern, i * pattern.length);
    return a;
  };
  const u = {
    u_model: { value: new THREE.Matrix4() },
    u_view: { value: new THREE.Matrix4() },
    u_projection: { value: new THREE.Matrix4() },
    u_normalMatrix: { value: new THREE.Matrix3() },
    u_eye: { value: new THREE.Vector3() },
    u_levelCount: { value: 1 },
    u_ambient: { value: new THREE.Vector3(0, 0, 0) },
    u_lightCount: { value: 0 },
    u_shininessFactor: { value: 32 },
    u_hasShininessMap: { value: 0 },
    u_hasNormalMap: { value: 0 },
    u_blendMode: { value: 0 },
    u_outputSrgb: { value: 1 },
    u_debugShade: { value: 0 },
    u_levelShade: { value: filled(MAX_LEVELS, [1]) },
    u_lightType: { value: new Int32Array(MAX_LIGHTS) },
    u_lightPosition: { value: filled(MAX_LIGHTS, [0, 0, 0]) },
    u_lightDirection: { value: filled(MAX_LIGHTS, [0, -1, 0]) },
    u_lightDiffuse: { value: filled(MAX_LIGHTS, [1, 1, 1]) },
    u_lightSpecular: { value: filled(MAX_LIGHTS, [1, 1, 1]) },
    u_lightAttenuation: { value: filled(MAX_LIGHTS, [1, 0, 0]) },
    u_lightCone: { value: filled(MAX_LIGHTS, [1, Math.cos(Math.PI / 4)]) },
    u_normalMap: { value: null },
    u_shininessMap: { value: null },
    u_viewCount: { value: 0 },
    u_viewEye: { value: filled(MAX_VIEWS, [0, 0, 0]) },
    u_viewAt: { value: filled(MAX_VIEWS, [0, 0, 0]) },
    u_viewCutoff: { value: filled(MAX_VIEWS, [0.9]) },
    u_viewFalloff: { value: filled(MAX_VIEWS, [4]) },
    u_viewLevelCount: { value: new Int32Array(MAX_VIEWS).fill(1) },
    u_viewLevelShade: { value: filled(MAX_VIEWS * MAX_VIEW_LEVELS, [0]) },
  };
  for (let k = 0; k < MAX_VIEWS; k++) {
    u[`u_view${k}Mask`] = { value: null };
    for (let j = 0; j < MAX_VIEW_LEVELS; j++) u[`u_view${k}Level${j}`] = { value: null };
  }
  for (let k = 0; k < MAX_LEVELS; k++) u[`u_level${k}`] = { value: null };
  return u;
}

export class PaintbakeShadingPlugin {
  constructor(parser, options = {}) {
    this.parser = parser;
    this.name = EXTENSION_NAME;
    this.options = options;
    this.shaders = options.shaders ?? null;
    /** Final materials that run the paintbake shader (filled in afterRoot). */
    this.materials = new Set();
    this.sceneLights = [];
    this.appLights = null;
    this.ambientOverride = null;
    this.debugShade = !!options.debugShade;
    /** Preview overrides of the view paintings' cutoff d_m and falloff f (null: the asset's). */
    this.viewFade = { cutoff: null, falloff: null };
    this.outputSrgb = options.outputSrgb ?? true;
    this.warnings = [];
    if (options.lights) this.setLights(options.lights);
    if (options.ambient) this.setAmbient(options.ambient);
  }

  _shaderSources() {
    if (!this.shaders) this.shaders = defaultShaders(this.options.shaderBaseUrl);
    return Promise.resolve(this.shaders);
  }

  _warn(message) {
    this.warnings.push(message);
    console.warn(`paintbake: ${message}`);
  }

  async _texture(info, srgb, trilinear) {
    const texture = await this.parser.getDependency('texture', info.index);
    if (trilinear && info.mipLevels?.length) {
      // A custom chain (hand-painted levels, docs/conventions.md): upload exactly these
      // images as mip levels 1.. instead of letting WebGL generate them.
      const levels = await Promise.all(info.mipLevels.map((l) => this.parser.getDependency('texture', l.index)));
      texture.mipmaps = [texture.image, ...levels.map((t) => t.image)];
      texture.generateMipmaps = false;
      texture.colorSpace = srgb ? THREE.SRGBColorSpace : THREE.NoColorSpace;
      texture.minFilter = THREE.LinearMipmapLinearFilter;
      texture.magFilter = THREE.LinearFilter;
      texture.needsUpdate = true;
      return texture;
    }
    // Shade atlases are sRGB colour: an SRGBColorSpace texture is uploaded as SRGB8_ALPHA8,
    // so sampling returns linear colour. Normal and shininess atlases are linear data.
    texture.colorSpace = srgb ? THREE.SRGBColorSpace : THREE.NoColorSpace;
    if (trilinear) {
      texture.generateMipmaps = true;
      texture.minFilter = THREE.LinearMipmapLinearFilter;
      texture.magFilter = THREE.LinearFilter;
    }
    texture.needsUpdate = true;
    return texture;
  }

  /** GLTFLoader hook: builds the whole material when it carries the extension. */
  loadMaterial(materialIndex) {
    const def = this.parser.json.materials?.[materialIndex];
    const ext = def?.extensions?.[EXTENSION_NAME];
    if (!ext) return null;
    return this._buildMaterial(materialIndex, def, ext);
  }

  async _buildMaterial(materialIndex, def, ext) {
    let levels = [...(ext.shadeLevels ?? [])].sort((a, b) => a.shade - b.shade);
    if (levels.length === 0) {
      const base = def.pbrMetallicRoughness?.baseColorTexture;
      if (!base) throw new Error(`paintbake: material ${materialIndex} has no shade levels`);
      levels = [{ shade: 1, texture: base }];
    }
    if (levels.length > MAX_LEVELS) {
      this._warn(`material ${materialIndex}: ${levels.length} shade levels, using the first ${MAX_LEVELS}`);
      levels = levels.slice(0, MAX_LEVELS);
    }
    let views = ext.viewPaintings ?? [];
    if (views.length > MAX_VIEWS) {
      this._warn(`material ${materialIndex}: ${views.length} view paintings, using the first ${MAX_VIEWS}`);
      views = views.slice(0, MAX_VIEWS);
    }
    views = views.map((view) => {
      let viewLevels = [...(view.shadeLevels ?? [])].sort((a, b) => a.shade - b.shade);
      if (viewLevels.length > MAX_VIEW_LEVELS) {
        this._warn(`view painting ${view.name}: ${viewLevels.length} shade levels, using the first ${MAX_VIEW_LEVELS}`);
        viewLevels = viewLevels.slice(0, MAX_VIEW_LEVELS);
      }
      return { ...view, shadeLevels: viewLevels };
    });
    const [sources, levelTextures, normalMap, shininessMap, coverage, viewTextures] = await Promise.all([
      this._shaderSources(),
      Promise.all(levels.map((l) => this._texture(l.texture, true, true))),
      def.normalTexture ? this._texture(def.normalTexture, false, true) : null,
      ext.shininessTexture ? this._texture(ext.shininessTexture, false, true) : null,
      ext.coverageTexture ? this._texture(ext.coverageTexture, false, false) : null,
      Promise.all(views.map((view) => Promise.all([
        this._texture(view.maskTexture, false, true),
        Promise.all(view.shadeLevels.map((l) => this._texture(l.texture, true, true))),
      ]))),
    ]);

    const uniforms = makeUniforms();
    uniforms.u_levelCount.value = levels.length;
    levels.forEach((l, i) => {
      uniforms.u_levelShade.value[i] = l.shade;
      uniforms[`u_level${i}`].value = levelTextures[i];
    });
    const blend = BLEND_MODES[ext.blend ?? 'per_channel'];
    if (blend === undefined) throw new Error(`paintbake: unknown blend ${JSON.stringify(ext.blend)}`);
    uniforms.u_blendMode.value = blend;
    if (ext.shininessFactor !== undefined) uniforms.u_shininessFactor.value = ext.shininessFactor;
    if (shininessMap) {
      uniforms.u_hasShininessMap.value = 1;
      uniforms.u_shininessMap.value = shininessMap;
    }
    if (normalMap) {
      uniforms.u_hasNormalMap.value = 1;
      uniforms.u_normalMap.value = normalMap;
    }
    uniforms.u_viewCount.value = views.length;
    views.forEach((view, k) => {
      const [mask, viewLevels] = viewTextures[k];
      uniforms.u_viewEye.value.set(vec3(view.eye, [0, 0, 0]), 3 * k);
      uniforms.u_viewAt.value.set(vec3(view.at, [0, 0, 0]), 3 * k);
      uniforms.u_viewCutoff.value[k] = view.cutoff;
      uniforms.u_viewFalloff.value[k] = view.falloff;
      uniforms.u_viewLevelCount.value[k] = view.shadeLevels.length;
      uniforms[`u_view${k}Mask`].value = mask;
      view.shadeLevels.forEach((l, j) => {
        uniforms.u_viewLevelShade.value[k * MAX_VIEW_LEVELS + j] = l.shade;
        uniforms[`u_view${k}Level${j}`].value = viewLevels[j];
      });
    });

    const material = new THREE.ShaderMaterial({
      name: def.name ?? `paintbake_${materialIndex}`,
      glslVersion: THREE.GLSL3,
      vertexShader: stripVersion(sources.vertex),
      fragmentShader: stripVersion(sources.fragment),
      uniforms,
      side: def.doubleSided ? THREE.DoubleSide : THREE.FrontSide,
      lights: false,
      fog: false,
    });
    // A mesh without TANGENT: README.md allows a constant attribute (never read then).
    material.defaultAttributeValues = { ...material.defaultAttributeValues, a_tangent: [1, 0, 0, 1] };
    material.toneMapped = false;
    // three binds 'position' to location 0 unless told otherwise, which would alias the
    // shader's layout(location = 0) a_position.
    material.index0AttributeName = 'a_position';
    // JSON-safe (Material.copy deep-copies userData through JSON when GLTFLoader clones).
    material.userData.paintbake = {
      materialIndex,
      levels: levels.map((l) => l.shade),
      blend: ext.blend ?? 'per_channel',
      views: views.map((v) => ({ name: v.name, cutoff: v.cutoff, falloff: v.falloff })),
    };
    if (def.extras) material.userData.extras = def.extras;
    this._coverage ??= new Map();
    if (coverage) this._coverage.set(materialIndex, coverage);
    this.parser.associations.set(material, { materials: materialIndex });
    return material;
  }

  /** GLTFLoader hook: wires the final (possibly cloned) materials to their meshes. */
  afterRoot(result) {
    const roots = result.scenes?.length ? result.scenes : [result.scene];
    const json = this.parser.json;
    this.assetAmbient = vec3(json.asset?.extras?.paintbake?.ambient, [0, 0, 0]);
    for (const root of roots) {
      root.traverse((object) => {
        if (object.isLight && !object.isAmbientLight && !this.sceneLights.includes(object)) {
          this.sceneLights.push(object);
        }
        if (!object.isMesh) return;
        const materials = Array.isArray(object.material) ? object.material : [object.material];
        if (!materials.some((m) => m?.userData?.paintbake)) return;
        const geometry = object.geometry;
        // The shaders' attribute names (README.md "Vertex attributes"), sharing the buffers.
        for (const [name, alias] of [['position', 'a_position'], ['normal', 'a_normal'], ['tangent', 'a_tangent'], ['uv', 'a_texcoord0']]) {
          const attribute = geometry.getAttribute(name);
          if (attribute && !geometry.getAttribute(alias)) geometry.setAttribute(alias, attribute);
        }
        for (const material of materials) {
          if (!material?.userData?.paintbake) continue;
          if (!geometry.getAttribute('normal')) this._warn(`mesh ${object.name} has no NORMAL`);
          material.paintbakeCoverage = this._coverage?.get(material.userData.paintbake.materialIndex) ?? null;
          this.materials.add(material);
        }
        const previous = object.onBeforeRender;
        object.onBeforeRender = (renderer, scene, camera, geom, material, group) => {
          previous?.call(object, renderer, scene, camera, geom, material, group);
          if (material?.userData?.paintbake && material.uniforms) this._perDraw(object, camera, material);
        };
      });
    }
    if (this.sceneLights.length > MAX_LIGHTS) {
      this._warn(`${this.sceneLights.length} lights in the asset, using the first ${MAX_LIGHTS}`);
    }
    result.paintbake = this;
    this._applyAll();
    return null;
  }

  /**
   * Replaces the asset's KHR lights by the app's own (objects as in normalizeLight); null
   * goes back to the asset's lights.
   */
  setLights(lights) {
    if (lights === null || lights === undefined) {
      this.appLights = null;
    } else {
      if (lights.length > MAX_LIGHTS) this._warn(`${lights.length} lights, using the first ${MAX_LIGHTS}`);
      this.appLights = lights.slice(0, MAX_LIGHTS).map(normalizeLight);
    }
    this._applyAll();
  }

  /** Replaces I_a (u_ambient); null goes back to the asset's extras.paintbake.ambient. */
  setAmbient(ambient) {
    this.ambientOverride = ambient === null || ambient === undefined ? null : vec3(ambient, [0, 0, 0]);
    this._applyAll();
  }

  /** u_debugShade: the mean shade value as grey. */
  setDebugShade(on) {
    this.debugShade = !!on;
    this._applyAll();
  }

  /**
   * Previews the view paintings' fade (the paper's "visible angular distance" and "fade
   * speed"): cutoff d_m in (0, 1) and falloff f > 1 for every view painting; null (or an
   * absent field) goes back to the asset's values.
   */
  setViewFade({ cutoff = null, falloff = null } = {}) {
    this.viewFade = { cutoff, falloff };
    this._applyAll();
  }

  /** u_outputSrgb: true for WebGL2's default framebuffer (or any non-sRGB target). */
  setOutputSrgb(on) {
    this.outputSrgb = !!on;
    this._applyAll();
  }

  /** The extension's coverageTexture of a (final) material, or null. */
  coverageTexture(material) {
    return material?.paintbakeCoverage ?? null;
  }

  _currentLights() {
    if (this.appLights) return this.appLights;
    return this.sceneLights.slice(0, MAX_LIGHTS).map(lightFromNode);
  }

  _applyLights(u, lights) {
    u.u_lightCount.value = lights.length;
    lights.forEach((l, i) => {
      u.u_lightType.value[i] = l.type;
      u.u_lightPosition.value.set(l.position, 3 * i);
      u.u_lightDirection.value.set(l.direction, 3 * i);
      u.u_lightDiffuse.value.set(l.diffuse, 3 * i);
      u.u_lightSpecular.value.set(l.specular, 3 * i);
      u.u_lightAttenuation.value.set(l.attenuation, 3 * i);
      u.u_lightCone.value.set(l.cone, 2 * i);
    });
  }

  _applyAll() {
    const lights = this._currentLights();
    const ambient = this.ambientOverride ?? this.assetAmbient ?? [0, 0, 0];
    for (const material of this.materials) {
      const u = material.uniforms;
      this._applyLights(u, lights);
      u.u_ambient.value.fromArray(ambient);
      u.u_debugShade.value = this.debugShade ? 1 : 0;
      u.u_outputSrgb.value = this.outputSrgb ? 1 : 0;
      material.userData.paintbake.views.forEach((view, k) => {
        u.u_viewCutoff.value[k] = this.viewFade.cutoff ?? view.cutoff;
        u.u_viewFalloff.value[k] = this.viewFade.falloff ?? view.falloff;
      });
      material.uniformsNeedUpdate = true;
    }
  }

  _perDraw(object, camera, material) {
    const u = material.uniforms;
    u.u_model.value.copy(object.matrixWorld);
    u.u_normalMatrix.value.getNormalMatrix(object.matrixWorld);
    u.u_view.value.copy(camera.matrixWorldInverse);
    u.u_projection.value.copy(camera.projectionMatrix);
    u.u_eye.value.setFromMatrixPosition(camera.matrixWorld);
    // Scene lights follow their nodes (animation); app lights are already in place.
    if (!this.appLights && this.sceneLights.length) this._applyLights(u, this._currentLights());
    // Materials can be shared by several meshes: upload the per-draw values every draw.
    material.uniformsNeedUpdate = true;
  }
}

export default PaintbakeShadingPlugin;
