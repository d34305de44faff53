// pistex editor: the page of `pistex serve` (docs/EDITOR.md).
//
// The texture is drawn by WebGL2 with the GLSL ES shaders that `pistex shader --lang glsl-es --bind`
// exports (entries `fragment` and `solid`), fetched from /api/shader: no texture shader is written
// here. The two vertex shaders below only place geometry (a screen quad, a sphere) and hand the
// fragment shader its exemplar coordinates. Models stay JSON text end to end, so their 64-bit seeds
// are never rounded by JavaScript numbers.
"use strict";

const $ = (id) => document.getElementById(id);
const canvas = $("view");
const gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: false });

const state = {
  photo: null, // File of the analysed photo
  model: null, // model JSON text from /api/analyze
  second: null, // model JSON text of the morph target
  view: null, // last /api/view answer
  mode: "2d",
  origin: [0, 0],
  scale: 1,
  z: 0,
  gains: [],
  contrast: 1,
  rotate: 0,
  anisotropy: 1,
  t: 0,
  structure: true, // show the model's structure layer (when it has one)
  modelId: 0, // counts loaded photos: what the detail texture belongs to
  angle: 0,
  frameMs: 0, // time of the last synchronised frame (refresh, sphere), ms
  fresh: false, // the next /api/view answer is the first of a newly loaded photo
  drawn: 0,
  inflight: 0,
  timer: null,
  seq: 0,
};

function setStatus(kind, text) {
  const s = $("status");
  s.dataset.state = kind;
  s.textContent = text;
}

async function api(path, init) {
  const r = await fetch(path, init);
  if (!r.ok) {
    let msg = `${r.status} ${r.statusText}`;
    try {
      msg = (await r.json()).error;
    } catch (_) {}
    throw new Error(msg);
  }
  return r;
}

function postJson(path, body) {
  return api(path, { method: "POST", headers: { "content-type": "application/json" }, body });
}

// The edited model as request JSON, built as text around the model texts.
function textureJson() {
  let s = '{"model":' + state.model;
  if (state.second && state.t > 0) s += ',"morph":{"model":' + state.second + ',"t":' + state.t + "}";
  return (
    s + ',"band_gains":' + JSON.stringify(state.gains) + ',"contrast":' + state.contrast +
    ',"rotate":' + state.rotate + ',"anisotropy":' + state.anisotropy + ',"structure":' + state.structure + "}"
  );
}

// ---- WebGL2 -------------------------------------------------------------------------------------

const VERTEX_2D = `#version 300 es
precision highp float;
uniform vec2 u_origin;
uniform float u_scale;
uniform vec2 u_size;
in vec2 a_corner;
smooth out vec2 _vs2fs_location0;
void main() {
  _vs2fs_location0 = u_origin + a_corner * u_size / u_scale;
  gl_Position = vec4(a_corner.x * 2.0 - 1.0, 1.0 - a_corner.y * 2.0, 0.0, 1.0);
}`;

const VERTEX_SLICE = `#version 300 es
precision highp float;
uniform vec2 u_origin;
uniform float u_scale;
uniform vec2 u_size;
uniform float u_z;
in vec2 a_corner;
smooth out vec3 _vs2fs_location0;
smooth out float _vs2fs_location1;
void main() {
  _vs2fs_location0 = vec3(u_origin + a_corner * u_size / u_scale, u_z);
  _vs2fs_location1 = 1.0;
  gl_Position = vec4(a_corner.x * 2.0 - 1.0, 1.0 - a_corner.y * 2.0, 0.0, 1.0);
}`;

const VERTEX_SPHERE = `#version 300 es
precision highp float;
uniform vec2 u_origin;
uniform float u_scale;
uniform float u_z;
uniform mat3 u_rotation;
in vec3 a_position;
smooth out vec3 _vs2fs_location0;
smooth out float _vs2fs_location1;
void main() {
  vec3 q = u_rotation * a_position;
  _vs2fs_location0 = a_position * (235.0 / u_scale) + vec3(u_origin, u_z);
  float light = max(dot(q, normalize(vec3(-0.45, 0.55, 0.7))), 0.0);
  _vs2fs_location1 = 0.2 + 0.8 * light;
  gl_Position = vec4(q.x * 0.92, q.y * 0.92, -q.z * 0.5, 1.0);
}`;

const gpu = { programs: {}, ubo2d: null, ubo3d: null, tile2d: null, tile3d: null, tileKey2d: "", tileKey3d: "", detail: null, detailKey: "" };

// The texture unit of each of the exported shader's samplers, by the binding naga names it after
// (`_group_0_binding_N_fs`): the 2D tile (binding 1), the 3D tile (binding 2) and the structure
// layer's detail texture (binding 5, docs/SHADERS.md).
const UNITS = { 1: 0, 2: 1, 5: 2 };

function compile(type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
  return s;
}

function link(vertex, fragment) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl.VERTEX_SHADER, vertex));
  gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fragment));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error("shader link: " + gl.getProgramInfoLog(p));
  // The exported shader's one uniform block is the model (binding point 0); its samplers take
  // the units of UNITS by their binding (a sampler of another name: by type, 2D tile or 3D tile).
  for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_UNIFORM_BLOCKS); i++) gl.uniformBlockBinding(p, i, 0);
  gl.useProgram(p);
  for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS); i++) {
    const u = gl.getActiveUniform(p, i);
    if (u.type !== gl.SAMPLER_2D && u.type !== gl.SAMPLER_3D) continue;
    const m = /binding_(\d+)/.exec(u.name);
    const unit = m && m[1] in UNITS ? UNITS[m[1]] : u.type === gl.SAMPLER_3D ? 1 : 0;
    gl.uniform1i(gl.getUniformLocation(p, u.name), unit);
  }
  return p;
}

async function loadShaders() {
  // The programs are linked per model and per structure toggle (the shader of the structured
  // texture reads the detail texture; the Gaussian model's does not).
  const key = state.modelId + "/" + state.structure;
  if (gpu.programs.flat && gpu.programKey === key) return;
  for (const p of Object.values(gpu.programs)) gl.deleteProgram(p);
  gpu.programs = {};
  const src = async (entry) =>
    (await postJson("/api/shader", '{"texture":{"model":' + state.model + ',"structure":' + state.structure + '},"lang":"glsl-es","entry":"' + entry + '","bind":true}')).text();
  const [flat, solid] = await Promise.all([src("fragment"), src("solid")]);
  gpu.programs = {
    flat: link(VERTEX_2D, flat),
    slice: link(VERTEX_SLICE, solid),
    sphere: link(VERTEX_SPHERE, solid),
  };
  gpu.programKey = key;
  // The geometry and uniform buffers outlive the models (the programs are linked per model).
  if (!gpu.quad) {
    gpu.quad = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, gpu.quad);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([0, 0, 1, 0, 0, 1, 1, 1]), gl.STATIC_DRAW);
  }
  if (!gpu.sphere) buildSphere();
  if (!gpu.ubo2d) {
    gpu.ubo2d = gl.createBuffer();
    gpu.ubo3d = gl.createBuffer();
  }
}

function buildSphere() {
  const rings = 48, segments = 96, pos = [], idx = [];
  for (let i = 0; i <= rings; i++) {
    const th = (i / rings) * Math.PI;
    for (let j = 0; j <= segments; j++) {
      const ph = (j / segments) * 2 * Math.PI;
      pos.push(Math.sin(th) * Math.cos(ph), Math.cos(th), Math.sin(th) * Math.sin(ph));
    }
  }
  for (let i = 0; i < rings; i++)
    for (let j = 0; j < segments; j++) {
      const a = i * (segments + 1) + j, b = a + segments + 1;
      idx.push(a, b, a + 1, b, b + 1, a + 1);
    }
  gpu.sphere = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, gpu.sphere);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(pos), gl.STATIC_DRAW);
  gpu.sphereIdx = gl.createBuffer();
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gpu.sphereIdx);
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint16Array(idx), gl.STATIC_DRAW);
  gpu.sphereCount = idx.length;
}

function floatTexture(target, n, data, rows) {
  const t = gl.createTexture();
  gl.bindTexture(target, t);
  gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  if (target === gl.TEXTURE_2D) gl.texImage2D(target, 0, gl.R32F, n, rows || n, 0, gl.RED, gl.FLOAT, data);
  else gl.texImage3D(target, 0, gl.R32F, n, n, n, 0, gl.RED, gl.FLOAT, data);
  return t;
}

async function ensureTiles(v) {
  const key2 = v.tile_key, key3 = v.seed + "/" + v.tile_size_3d + "/" + v.noise;
  const get = async (size, dims) =>
    new Float32Array(await (await api(`/api/tile?seed=${v.seed}&size=${size}&dims=${dims}&noise=${v.noise}`)).arrayBuffer());
  if (gpu.tileKey2d !== key2) {
    // A directional model has a tile per band, made from its profiles: ask for the edited model's.
    const data =
      v.tile_rows === v.tile_size
        ? await get(v.tile_size, 2)
        : new Float32Array(await (await postJson("/api/tile2d", '{"texture":' + textureJson() + "}")).arrayBuffer());
    if (gpu.tile2d) gl.deleteTexture(gpu.tile2d);
    gpu.tile2d = floatTexture(gl.TEXTURE_2D, v.tile_size, data, v.tile_rows);
    gpu.tileKey2d = key2;
  }
  if (gpu.tileKey3d !== key3) {
    const data = await get(v.tile_size_3d, 3);
    if (gpu.tile3d) gl.deleteTexture(gpu.tile3d);
    gpu.tile3d = floatTexture(gl.TEXTURE_3D, v.tile_size_3d, data);
    gpu.tileKey3d = key3;
  }
}

// The structure layer's detail texture (binding 5): RGBA16F with the layer's mip levels from
// /api/detail, linear filtering between texels and levels, repeating (as the shader's sampler,
// docs/SHADERS.md). It depends on the loaded model only: the edits that would change it are not
// taken while the layer is shown.
async function ensureDetail(v) {
  if (!v.structure) return;
  const key = String(state.modelId);
  if (gpu.detailKey === key) return;
  const data = new Float32Array(await (await postJson("/api/detail", '{"texture":' + textureJson() + "}")).arrayBuffer());
  if (gpu.detail) gl.deleteTexture(gpu.detail);
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  let at = 0;
  v.detail_sizes.forEach(([w, h], level) => {
    gl.texImage2D(gl.TEXTURE_2D, level, gl.RGBA16F, w, h, 0, gl.RGBA, gl.FLOAT, data.subarray(at, at + 4 * w * h));
    at += 4 * w * h;
  });
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_BASE_LEVEL, 0);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAX_LEVEL, v.detail_sizes.length - 1);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
  gpu.detail = t;
  gpu.detailKey = key;
}

function upload(v) {
  gl.bindBuffer(gl.UNIFORM_BUFFER, gpu.ubo2d);
  gl.bufferData(gl.UNIFORM_BUFFER, new Uint32Array(v.words_2d), gl.DYNAMIC_DRAW);
  gl.bindBuffer(gl.UNIFORM_BUFFER, gpu.ubo3d);
  gl.bufferData(gl.UNIFORM_BUFFER, new Uint32Array(v.words_3d), gl.DYNAMIC_DRAW);
}

function rotation(angle) {
  const c = Math.cos(angle), s = Math.sin(angle), ct = Math.cos(0.35), st = Math.sin(0.35);
  // Tilt about x after a turn about y (column-major).
  return new Float32Array([c, st * s, -ct * s, 0, ct, st, s, -st * c, ct * c]);
}

// ---- what applies to the loaded model -----------------------------------------------------------
//
// The page shows one model at a time: a photo's texture (with its photo) or a material (from its
// model file). Loading either resets what belonged to the previous one, and disables the controls
// that do not apply, their tooltip saying why.

// Enables or disables a control (an element or its id) and its label; `why` is the tooltip of a
// disabled one.
function allow(control, on, why) {
  const el = typeof control === "string" ? $(control) : control;
  el.disabled = !on;
  const label = el.closest("label");
  for (const e of label ? [el, label] : [el]) {
    e.title = on ? "" : why;
    e.classList.toggle("off", !on);
  }
}

const modeInput = (mode) => document.querySelector(`input[name="mode"][value="${mode}"]`);

const WHY = {
  materialSolid: "a material's maps are drawn in 2D; the solid views (slice, sphere) show a photo's texture",
  materialCompare: "compare measures the view against the photo it was analysed from; a material is loaded from its model file, without a photo",
  materialMorph: "the editor morphs photos' textures only",
  materialOrientation: "a material's orientation cannot be edited here",
  materialDownload: "downloads are of a photo's texture; render a material's maps with `pistex render MODEL --maps all`",
  materialEdit: "this version of pistex does not edit a material's bands (`pistex edit` takes single-photo models)",
  materialContrast: "this version of pistex does not edit a material's contrast (`pistex edit` takes single-photo models)",
  isotropic: "the texture is isotropic: it has no orientation to turn or sharpen",
  noPhoto: "analyse a photo first",
  noSecond: "load a second photo or model first",
  noLayer: "the model has no structure layer (its photo's detail is Gaussian, or it was analysed with structure off)",
  structured: "edits apply to the Gaussian model: untick \"structure layer\" to edit (pistex edit takes models without the layer)",
};

// While the structure layer is shown, the edits (band gains, contrast, orientation, morph) are
// disabled: the library edits only the Gaussian model (docs/EDITOR.md). Unticked, they apply to
// the Gaussian model, which the view then shows.
function structureControls(v) {
  allow("structure", v.layer, WHY.noLayer);
  $("structure-note").textContent = !v.layer
    ? ""
    : v.structure
      ? "shown: the photo's detail over the coarse octaves; untick it to edit the Gaussian model"
      : "off: the Gaussian model alone; the edits apply to it";
  if (!v.layer) return;
  const on = v.structure;
  for (const s of document.querySelectorAll("#band-sliders input")) allow(s, !on, WHY.structured);
  for (const id of ["contrast", "reset-edits", "second-input"]) allow(id, !on, WHY.structured);
  allow("morph", !on && !!state.second, on ? WHY.structured : WHY.noSecond);
  for (const id of ["rotate", "anisotropy"]) allow(id, !on && v.direction_deg != null, on ? WHY.structured : WHY.isotropic);
}

// Sets which controls apply: `kind` "photo" (a photo's texture), "material" (with `info` from
// /api/material) or "none" (nothing loaded yet).
function applies(kind, info) {
  const photo = kind === "photo", material = kind === "material";
  const why = material ? null : WHY.noPhoto;
  for (const mode of ["slice", "sphere"]) allow(modeInput(mode), !material, WHY.materialSolid);
  allow("spin", !material, WHY.materialSolid);
  allow("z", !material, WHY.materialSolid);
  allow("compare", photo, why || WHY.materialCompare);
  allow("second-input", photo, material ? WHY.materialMorph : WHY.noPhoto);
  allow("morph", photo && !!state.second, material ? WHY.materialMorph : state.second ? why : WHY.noSecond);
  allow("contrast", photo || (material && info.edits.contrast), why || WHY.materialContrast);
  for (const id of ["rotate", "anisotropy"]) allow(id, photo, why || WHY.materialOrientation);
  allow("reset-edits", photo || (material && (info.edits.band_gains || info.edits.contrast)), why || WHY.materialEdit);
  for (const id of ["dl-model", "dl-png", "dl-shader", "dl-tiles", "lang"]) allow(id, photo, why || WHY.materialDownload);
  for (const id of ["light-azimuth", "light-elevation"]) allow(id, material, "the light shades a material's albedo by its normals; load a material");
}

// Forgets the loaded model's state: the photo, the material and its GPU resources, the morph
// target, the edits, the band sliders, the orientation and the comparison. Answers of requests
// still in flight are dropped.
function forget() {
  state.seq++;
  clearTimeout(state.timer);
  state.timer = null;
  state.photo = null;
  state.model = null;
  state.view = null;
  state.second = null;
  state.t = 0;
  state.fresh = false;
  $("second-input").value = "";
  $("morph").value = 0;
  $("morph-out").textContent = "0.00";
  const m = state.material;
  if (m) {
    for (const t of [m.tile2d, m.tile3d, ...m.targets]) gl.deleteTexture(t);
    gl.deleteFramebuffer(m.fbo);
    gl.deleteProgram(m.program);
    gl.deleteProgram(m.display);
  }
  state.material = null;
  $("material-input").value = "";
  const tabs = $("material-tabs");
  tabs.className = "hint";
  tabs.textContent = "no material loaded";
  // A photo's programs are linked again for the next model (its shader may differ).
  for (const p of Object.values(gpu.programs)) gl.deleteProgram(p);
  gpu.programs = {};
  gpu.tileKey2d = "";
  if (gpu.detail) gl.deleteTexture(gpu.detail);
  gpu.detail = null;
  gpu.detailKey = "";
  state.structure = true;
  $("structure").checked = true;
  allow("structure", false, WHY.noLayer);
  $("structure-note").textContent = "";
  state.gains = [];
  resetEdits();
  const box = $("band-sliders");
  box.dataset.bands = "";
  box.className = "hint";
  box.textContent = "analyse a photo first";
  $("direction-out").textContent = "–";
  $("stats").textContent = "";
  $("photo").removeAttribute("src");
  $("drop-hint").hidden = false;
}

// Every edit back to its neutral value, sliders included (without a new request).
function resetEdits() {
  state.gains = state.gains.map(() => 1);
  for (const s of document.querySelectorAll("#band-sliders input")) {
    s.value = 1;
    s.nextSibling.textContent = "1.00";
  }
  state.contrast = 1;
  $("contrast").value = 1;
  $("contrast-out").textContent = "1.00";
  state.rotate = 0;
  $("rotate").value = 0;
  $("rotate-out").textContent = "0°";
  state.anisotropy = 1;
  $("anisotropy").value = 1;
  $("anisotropy-out").textContent = "1.00";
}

// ---- slow frames --------------------------------------------------------------------------------
//
// Without GPU acceleration (a software rasteriser: SwiftShader, llvmpipe) a frame of the solid
// texture on the sphere takes seconds to a minute, and a turning sphere freezes the page. The
// sphere starts still where the renderer is a software one or a frame measured slow, with a line
// saying why; ticking "rotate" turns it anyway.

const renderer = (() => {
  if (!gl) return "";
  const ext = gl.getExtension("WEBGL_debug_renderer_info");
  return String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
})();
const software = /swiftshader|llvmpipe|softpipe|software|basic render/i.test(renderer);
// A 2D frame slower than this predicts a sphere frame slower than a second (the solid texture
// costs tens of times more per pixel).
const SLOW_2D_MS = 40;
// A sphere frame slower than this stops the rotation.
const SLOW_SPHERE_MS = 250;

// Draws and waits for the frame to be finished (a one-pixel read), returning its time in ms.
function timedDraw() {
  const t0 = performance.now();
  draw();
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
  state.frameMs = performance.now() - t0;
  return state.frameMs;
}

function slowLine(text) {
  $("slow").hidden = !text;
  $("slow").textContent = text || "";
}

// Why the sphere should not turn here, or "".
function slowReason() {
  if (software) return `rotation off: this browser draws WebGL on the CPU (${renderer}), where a frame of the sphere takes seconds or more. Tick "rotate" to turn it anyway.`;
  if (state.frameMs > SLOW_2D_MS) return `rotation off: a frame of the view took ${state.frameMs.toFixed(0)} ms here, and the sphere costs far more (no GPU acceleration?). Tick "rotate" to turn it anyway.`;
  return "";
}

// ---- materials ----------------------------------------------------------------------------------
//
// A material's maps are drawn by its GLSL ES fragment shader from /api/material (`pistex shader
// MODEL --lang glsl-es --entry fragment`): one colour target per map and one for the normal, into
// textures of the canvas's size. A display pass shows one target, or lights the material: the
// albedo under a directional light, shaded by the normal target (Lambert, a little ambient).

const DISPLAY = `#version 300 es
precision highp float;
uniform sampler2D u_map;
uniform sampler2D u_albedo;
uniform sampler2D u_normal;
uniform int u_lit;
uniform float u_green;
uniform vec3 u_light;
in vec2 v_uv;
out vec4 color;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  if (u_lit == 0) {
    color = vec4(texelFetch(u_map, p, 0).rgb, 1.0);
    return;
  }
  vec3 n = texelFetch(u_normal, p, 0).xyz * 2.0 - 1.0;
  n.y *= u_green;
  float shade = 0.15 + 0.85 * max(dot(normalize(n), u_light), 0.0);
  color = vec4(texelFetch(u_albedo, p, 0).rgb * shade, 1.0);
}`;

const VERTEX_DISPLAY = `#version 300 es
in vec2 a_corner;
out vec2 v_uv;
void main() {
  v_uv = a_corner;
  gl_Position = vec4(a_corner * 2.0 - 1.0, 0.0, 1.0);
}`;

// The light's direction in tangent space (x right, y up the picture, z out of it).
function lightDirection() {
  const az = (Number($("light-azimuth").value) * Math.PI) / 180;
  const el = (Number($("light-elevation").value) * Math.PI) / 180;
  return [Math.cos(el) * Math.cos(az), Math.cos(el) * Math.sin(az), Math.sin(el)];
}

async function loadMaterial(text) {
  try {
    setStatus("busy", "building the material's shader…");
    const body = '{"model":' + text + "}";
    const info = await (await postJson("/api/material", body)).json();
    const tiles = new Float32Array(await (await postJson("/api/material-tiles", body)).arrayBuffer());
    const targets = info.maps.length + 1;
    if (targets > gl.getParameter(gl.MAX_DRAW_BUFFERS))
      throw new Error(`the material needs ${targets} colour targets; this browser's WebGL2 draws ${gl.getParameter(gl.MAX_DRAW_BUFFERS)}`);
    const n = info.tile_size, n3 = info.tile_size_3d;
    forget();
    state.mode = "2d";
    modeInput("2d").checked = true;
    slowLine("");
    const program = link(VERTEX_2D, info.shader);
    const display = link(VERTEX_DISPLAY, DISPLAY);
    const tile2d = floatTexture(gl.TEXTURE_2D, n, tiles.subarray(0, n * info.tile_rows), info.tile_rows);
    const tile3d = floatTexture(gl.TEXTURE_3D, n3, tiles.subarray(n * info.tile_rows));
    const fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    const list = [];
    for (let k = 0; k < targets; k++) {
      const t = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, t);
      gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA8, canvas.width, canvas.height);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + k, gl.TEXTURE_2D, t, 0);
      list.push(t);
    }
    gl.drawBuffers(list.map((_, k) => gl.COLOR_ATTACHMENT0 + k));
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    if (!gpu.quad) {
      gpu.quad = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, gpu.quad);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([0, 0, 1, 0, 0, 1, 1, 1]), gl.STATIC_DRAW);
    }
    // The albedo that lighting shades: the first colour map, else the first map.
    let albedo = info.maps.findIndex((x) => x.channels >= 3);
    if (albedo < 0) albedo = 0;
    state.material = { info, program, display, tile2d, tile3d, fbo, targets: list, albedo, tab: "lit", text };
    buildTabs(info);
    $("drop-hint").innerHTML = "a material is shown (loaded from its model, no photo)<br>drop a photo here to analyse one";
    $("direction-out").textContent = "– (a material)";
    applies("material", info);
    if (info.edits.band_gains) syncBandSliders(info.bands, scheduleMaterial);
    else {
      const box = $("band-sliders");
      box.className = "hint off";
      box.textContent = "band gains: " + WHY.materialEdit;
      box.title = WHY.materialEdit;
    }
    $("view-label").textContent = "material: " + info.maps.map((x) => x.name).join(", ") + ", normal";
    redraw();
    setStatus("ready", `material of ${info.maps.length} maps · scale ${fmt(state.scale)}`);
  } catch (e) {
    setStatus("error", e.message);
  }
}

// The material's edits (band gains, contrast) as a new shader of the same maps, after `delay` ms,
// coalescing; only the latest answer is drawn.
function scheduleMaterial(delay = 60) {
  clearTimeout(state.timer);
  state.timer = setTimeout(async () => {
    state.timer = null;
    const m = state.material;
    if (!m) return;
    const my = ++state.seq;
    state.inflight++;
    setStatus("busy", "editing the material…");
    try {
      const body = '{"model":' + m.text + ',"band_gains":' + JSON.stringify(state.gains) + ',"contrast":' + state.contrast + "}";
      const info = await (await postJson("/api/material", body)).json();
      if (my !== state.seq || state.material !== m) return;
      const program = link(VERTEX_2D, info.shader);
      gl.deleteProgram(m.program);
      m.program = program;
      m.key = null;
      redraw();
      setStatus("ready", `material of ${info.maps.length} maps, edited · scale ${fmt(state.scale)}`);
    } catch (e) {
      if (my === state.seq) setStatus("error", e.message);
    } finally {
      state.inflight--;
    }
  }, delay);
}

function buildTabs(info) {
  const box = $("material-tabs");
  box.className = "";
  box.textContent = "";
  for (const name of [...info.maps.map((x) => x.name), "normal", "lit"]) {
    const label = document.createElement("label");
    const input = Object.assign(document.createElement("input"), { type: "radio", name: "map-tab", value: name, checked: name === "lit" });
    input.addEventListener("change", () => {
      state.material.tab = name;
      redraw();
    });
    label.append(input, " " + name + " ");
    box.append(label);
  }
}

function drawMaterial() {
  const m = state.material;
  // The maps are drawn again only when the view moves; tabs and the light only redo the display.
  const key = state.origin.join(",") + "/" + state.scale;
  if (m.key !== key) {
    drawMaps(m);
    m.key = key;
  }
  display(m);
  state.drawn++;
}

function drawMaps(m) {
  gl.bindFramebuffer(gl.FRAMEBUFFER, m.fbo);
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.useProgram(m.program);
  gl.activeTexture(gl.TEXTURE0);
  gl.bindTexture(gl.TEXTURE_2D, m.tile2d);
  gl.activeTexture(gl.TEXTURE1);
  gl.bindTexture(gl.TEXTURE_3D, m.tile3d);
  const u = (name) => gl.getUniformLocation(m.program, name);
  gl.uniform2f(u("u_origin"), state.origin[0], state.origin[1]);
  gl.uniform1f(u("u_scale"), state.scale);
  gl.uniform2f(u("u_size"), canvas.width, canvas.height);
  gl.bindBuffer(gl.ARRAY_BUFFER, gpu.quad);
  const a = gl.getAttribLocation(m.program, "a_corner");
  gl.enableVertexAttribArray(a);
  gl.vertexAttribPointer(a, 2, gl.FLOAT, false, 0, 0);
  gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
}

function display(m) {
  // The display pass: the chosen target, or the lit material. The canvas's rows are bottom-up, the
  // targets' as drawn (the vertex shader put row 0 on top), so texel (x, y) is pixel (x, y).
  gl.useProgram(m.display);
  const names = m.info.maps.map((x) => x.name);
  const tab = m.tab === "normal" ? names.length : names.indexOf(m.tab);
  const bind = (unit, t, name) => {
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, t);
    gl.uniform1i(gl.getUniformLocation(m.display, name), unit);
  };
  bind(0, m.targets[Math.max(tab, 0)], "u_map");
  bind(1, m.targets[m.albedo], "u_albedo");
  bind(2, m.targets[names.length], "u_normal");
  gl.uniform1i(gl.getUniformLocation(m.display, "u_lit"), m.tab === "lit" ? 1 : 0);
  gl.uniform1f(gl.getUniformLocation(m.display, "u_green"), m.info.normal_green);
  gl.uniform3fv(gl.getUniformLocation(m.display, "u_light"), lightDirection());
  gl.bindBuffer(gl.ARRAY_BUFFER, gpu.quad);
  const a = gl.getAttribLocation(m.display, "a_corner");
  gl.enableVertexAttribArray(a);
  gl.vertexAttribPointer(a, 2, gl.FLOAT, false, 0, 0);
  gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
  const err = gl.getError();
  if (err !== gl.NO_ERROR) throw new Error("WebGL error " + err);
}

function draw() {
  if (state.material) return drawMaterial();
  if (!state.view || !gpu.programs.flat) return;
  const p = gpu.programs[state.mode === "2d" ? "flat" : state.mode];
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.07, 0.07, 0.07, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.useProgram(p);
  gl.bindBufferBase(gl.UNIFORM_BUFFER, 0, state.mode === "2d" ? gpu.ubo2d : gpu.ubo3d);
  gl.activeTexture(gl.TEXTURE0);
  gl.bindTexture(gl.TEXTURE_2D, gpu.tile2d);
  gl.activeTexture(gl.TEXTURE1);
  gl.bindTexture(gl.TEXTURE_3D, gpu.tile3d);
  gl.activeTexture(gl.TEXTURE2);
  gl.bindTexture(gl.TEXTURE_2D, state.view.structure ? gpu.detail : null);
  const u = (name) => gl.getUniformLocation(p, name);
  gl.uniform2f(u("u_origin"), state.origin[0], state.origin[1]);
  gl.uniform1f(u("u_scale"), state.scale);
  gl.uniform2f(u("u_size"), canvas.width, canvas.height);
  gl.uniform1f(u("u_z"), state.z);
  if (state.mode === "sphere") {
    gl.enable(gl.DEPTH_TEST);
    gl.uniformMatrix3fv(u("u_rotation"), false, rotation(state.angle));
    gl.bindBuffer(gl.ARRAY_BUFFER, gpu.sphere);
    const a = gl.getAttribLocation(p, "a_position");
    gl.enableVertexAttribArray(a);
    gl.vertexAttribPointer(a, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gpu.sphereIdx);
    gl.drawElements(gl.TRIANGLES, gpu.sphereCount, gl.UNSIGNED_SHORT, 0);
    gl.disable(gl.DEPTH_TEST);
  } else {
    gl.bindBuffer(gl.ARRAY_BUFFER, gpu.quad);
    const a = gl.getAttribLocation(p, "a_corner");
    gl.enableVertexAttribArray(a);
    gl.vertexAttribPointer(a, 2, gl.FLOAT, false, 0, 0);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
  }
  const err = gl.getError();
  if (err !== gl.NO_ERROR) throw new Error("WebGL error " + err);
}

function spin() {
  if (state.mode !== "sphere" || !$("spin").checked || state.material) return;
  state.angle += 0.01;
  let ms;
  try {
    ms = timedDraw();
  } catch (e) {
    setStatus("error", e.message);
    return;
  }
  if (ms > SLOW_SPHERE_MS && !state.forceSpin) {
    $("spin").checked = false;
    slowLine(`rotation stopped: a frame of the sphere took ${(ms / 1000).toFixed(1)} s here (no GPU acceleration?). Tick "rotate" to turn it anyway.`);
    return;
  }
  requestAnimationFrame(spin);
}

// ---- requests -----------------------------------------------------------------------------------

// Fetches the words of the edited model for the current scale (after `delay` ms, coalescing), then
// draws. Only the latest request's answer is drawn.
function schedule(delay = 40) {
  clearTimeout(state.timer);
  state.timer = setTimeout(() => {
    state.timer = null;
    refresh();
  }, delay);
}

async function refresh() {
  if (!state.model) return;
  const my = ++state.seq;
  state.inflight++;
  setStatus("busy", "rendering…");
  try {
    await loadShaders();
    const body = '{"texture":' + textureJson() + ',"scale":' + state.scale + "}";
    const v = await (await postJson("/api/view", body)).json();
    await ensureTiles(v);
    await ensureDetail(v);
    if (my !== state.seq) return;
    state.view = v;
    upload(v);
    syncBandSliders(v.bands, () => schedule());
    if (state.fresh) {
      // Orientation edits apply to a directional photo; judged on the unedited model.
      state.fresh = false;
      for (const id of ["rotate", "anisotropy"]) allow(id, v.direction_deg != null, WHY.isotropic);
    }
    structureControls(v);
    if (state.mode === "sphere") draw();
    else timedDraw();
    state.drawn++;
    const dir = v.direction_deg == null ? "isotropic" : `direction ${v.direction_deg.toFixed(1)}° (${v.direction_db.toFixed(1)} dB)`;
    $("direction-out").textContent = dir;
    const layer = !v.layer ? "" : v.structure ? " · structure layer" : " · Gaussian model (structure layer off)";
    setStatus("ready", `${v.channels} channel(s) × ${v.bands} bands · ${dir}${layer} · scale ${fmt(state.scale)}`);
  } catch (e) {
    if (my === state.seq) setStatus("error", e.message);
  } finally {
    state.inflight--;
  }
}

function fmt(x) {
  return x >= 1 ? x.toFixed(2) : "1/" + (1 / x).toFixed(x > 0.1 ? 2 : 0);
}

async function analyzePhoto(file) {
  setStatus("busy", `analysing ${file.name}…`);
  const size = state.structureSize ? "&structure_size=" + state.structureSize : "";
  const r = await api("/api/analyze?structure=" + $("structure-mode").value + size, { method: "POST", headers: { "x-filename": file.name }, body: file });
  return r.text();
}

async function loadPhoto(file) {
  try {
    const model = await analyzePhoto(file);
    forget();
    state.photo = file;
    state.model = model;
    state.modelId++;
    state.fresh = true;
    $("photo").src = URL.createObjectURL(file);
    $("drop-hint").hidden = true;
    $("view-label").textContent = "procedural texture of " + file.name;
    applies("photo");
    await refresh();
  } catch (e) {
    setStatus("error", e.message);
  }
}

async function loadSecond(file) {
  try {
    const text = /\.json$/i.test(file.name) ? await file.text() : await analyzePhoto(file);
    state.second = text;
    allow("morph", !!state.model, WHY.noPhoto);
    await refresh();
  } catch (e) {
    setStatus("error", e.message);
  }
}

// Builds a slider per band (once per band count) whose changes call `changed`.
function syncBandSliders(bands, changed) {
  const box = $("band-sliders");
  if (box.dataset.bands === String(bands)) return;
  box.dataset.bands = String(bands);
  box.className = "";
  box.title = "";
  box.textContent = "";
  state.gains = state.gains.slice(0, bands);
  while (state.gains.length < bands) state.gains.push(1);
  for (let i = 0; i < bands; i++) {
    const label = document.createElement("label");
    label.className = "row";
    label.textContent = `band ${i} (${2 ** i} px)`;
    const input = document.createElement("input");
    Object.assign(input, { type: "range", id: "band-" + i, min: 0, max: 2, step: 0.01, value: state.gains[i] });
    const out = document.createElement("output");
    out.textContent = state.gains[i].toFixed(2);
    input.addEventListener("input", () => {
      state.gains[i] = Number(input.value);
      out.textContent = state.gains[i].toFixed(2);
      changed();
    });
    label.append(input, out);
    box.append(label);
  }
}

function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

function baseName() {
  return state.photo ? state.photo.name.replace(/\.[^.]*$/, "") : "texture";
}

// ---- events -------------------------------------------------------------------------------------

const drop = $("drop");
drop.addEventListener("click", () => $("photo-input").click());
$("photo-input").addEventListener("change", (e) => e.target.files[0] && loadPhoto(e.target.files[0]));
drop.addEventListener("dragover", (e) => {
  e.preventDefault();
  drop.classList.add("over");
});
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files[0]) loadPhoto(e.dataTransfer.files[0]);
});
$("material-input").addEventListener("change", async (e) => e.target.files[0] && loadMaterial(await e.target.files[0].text()));
for (const id of ["light-azimuth", "light-elevation"])
  $(id).addEventListener("input", (e) => {
    $(id + "-out").textContent = e.target.value + "°";
    redraw();
  });
$("second-input").addEventListener("change", (e) => e.target.files[0] && loadSecond(e.target.files[0]));
$("structure").addEventListener("change", (e) => {
  state.structure = e.target.checked;
  if (state.structure) {
    // The layer takes no edits: back to the unedited model.
    resetEdits();
    state.t = 0;
    $("morph").value = 0;
    $("morph-out").textContent = "0.00";
  }
  schedule(0);
});

for (const r of document.querySelectorAll('input[name="mode"]'))
  r.addEventListener("change", () => {
    state.mode = r.value;
    slowLine("");
    if (state.mode === "sphere") {
      const why = state.forceSpin ? "" : slowReason();
      if (why) {
        $("spin").checked = false;
        slowLine(why);
      }
      requestAnimationFrame(spin);
    }
    redraw();
  });

function redraw() {
  try {
    draw();
  } catch (e) {
    setStatus("error", e.message);
  }
}

function setScale(scale, about) {
  scale = Math.min(16, Math.max(2 ** -12, scale));
  const m = about || [canvas.width / 2, canvas.height / 2];
  state.origin = [state.origin[0] + m[0] / state.scale - m[0] / scale, state.origin[1] + m[1] / state.scale - m[1] / scale];
  state.scale = scale;
  $("zoom").value = Math.log2(scale);
  $("zoom-out").textContent = fmt(scale);
  // Draw at once (the shader fades bands by the new footprint), then fetch the histogram curves
  // filtered for it.
  redraw();
  schedule(120);
}

canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const r = canvas.getBoundingClientRect();
  setScale(state.scale * Math.exp(-e.deltaY * 0.0015), [e.clientX - r.left, e.clientY - r.top]);
}, { passive: false });

let dragFrom = null;
canvas.addEventListener("pointerdown", (e) => {
  dragFrom = [e.clientX, e.clientY];
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener("pointermove", (e) => {
  if (!dragFrom) return;
  state.origin[0] -= (e.clientX - dragFrom[0]) / state.scale;
  state.origin[1] -= (e.clientY - dragFrom[1]) / state.scale;
  dragFrom = [e.clientX, e.clientY];
  redraw();
});
canvas.addEventListener("pointerup", () => (dragFrom = null));

$("spin").addEventListener("change", () => {
  // Ticked by hand: the user asked for it, slow or not.
  state.forceSpin = $("spin").checked;
  if (state.forceSpin && state.mode === "sphere" && slowReason())
    slowLine("the sphere turns slowly here: " + slowReason().replace(/^rotation off: /, "").replace(/ Tick .*$/, ""));
  else if (!state.forceSpin) slowLine("");
  requestAnimationFrame(spin);
});
$("zoom").addEventListener("input", (e) => setScale(2 ** Number(e.target.value)));
$("z").addEventListener("input", (e) => {
  state.z = Number(e.target.value);
  $("z-out").textContent = e.target.value;
  redraw();
});
$("contrast").addEventListener("input", (e) => {
  state.contrast = Number(e.target.value);
  $("contrast-out").textContent = state.contrast.toFixed(2);
  if (state.material) scheduleMaterial();
  else schedule();
});
$("rotate").addEventListener("input", (e) => {
  state.rotate = Number(e.target.value);
  $("rotate-out").textContent = state.rotate.toFixed(0) + "°";
  schedule();
});
$("anisotropy").addEventListener("input", (e) => {
  state.anisotropy = Number(e.target.value);
  $("anisotropy-out").textContent = state.anisotropy.toFixed(2);
  schedule();
});
$("morph").addEventListener("input", (e) => {
  state.t = Number(e.target.value);
  $("morph-out").textContent = state.t.toFixed(2);
  schedule();
});
$("reset").addEventListener("click", () => {
  state.origin = [0, 0];
  setScale(1);
  state.origin = [0, 0];
  redraw();
});
$("reset-edits").addEventListener("click", () => {
  resetEdits();
  if (state.material) scheduleMaterial();
  else schedule();
});

$("compare").addEventListener("click", async () => {
  if (state.material) return setStatus("error", WHY.materialCompare);
  if (!state.photo || !state.view) return setStatus("error", "analyse a photo first");
  try {
    const blob = await new Promise((r) => canvas.toBlob(r, "image/png"));
    const form = new FormData();
    form.append("photo", state.photo, state.photo.name);
    form.append("candidate", blob, "view.png");
    const r = await (await api("/api/compare", { method: "POST", body: form })).json();
    const rows = [
      ["band error (dB)", r.band_error_db.map((e) => (e >= 0 ? "+" : "") + e.toFixed(2)).join(" ")],
      ["mean |band error|", r.mean_band_error_db.toFixed(2) + " dB"],
      ["histogram W1 R G B", r.wasserstein.map((w) => w.toFixed(2)).join(" ") + " (0–255)"],
      ["covariance error", r.covariance_error.toFixed(4)],
      ["periodicity", r.periodicity_photo.toFixed(3) + " photo / " + r.periodicity_candidate.toFixed(3) + " view"],
    ];
    const table = $("stats");
    table.textContent = "";
    for (const [k, v] of rows) table.insertRow().append(Object.assign(document.createElement("td"), { textContent: k }), Object.assign(document.createElement("td"), { textContent: v }));
    setStatus("ready", "compared the view with " + state.photo.name);
  } catch (e) {
    setStatus("error", e.message);
  }
});

$("dl-model").addEventListener("click", () => {
  if (state.view) download(new Blob([state.view.model], { type: "application/json" }), baseName() + ".pistex.json");
});
$("dl-png").addEventListener("click", async () => {
  if (!state.view) return;
  try {
    setStatus("busy", "rendering the PNG…");
    const w = Number($("png-w").value), h = Number($("png-h").value);
    const z = state.mode === "2d" ? "" : ',"z":' + state.z;
    const body = '{"texture":' + textureJson() + ',"width":' + w + ',"height":' + h + ',"scale":' + state.scale +
      ',"origin":[' + state.origin.join(",") + "]" + z + "}";
    download(await (await postJson("/api/render", body)).blob(), `${baseName()}-${w}x${h}.png`);
    setStatus("ready", `rendered ${w}×${h}`);
  } catch (e) {
    setStatus("error", e.message);
  }
});
$("dl-shader").addEventListener("click", async () => {
  if (!state.view) return;
  try {
    const lang = $("lang").value;
    const entry = state.mode === "2d" ? "fragment" : "solid";
    const body = '{"texture":' + textureJson() + ',"lang":"' + lang + '","entry":"' + entry + '"}';
    const ext = { "glsl-es": "frag", glsl: "frag", wgsl: "wgsl", hlsl: "hlsl", msl: "metal" }[lang];
    download(await (await postJson("/api/shader", body)).blob(), `${baseName()}.${ext}`);
  } catch (e) {
    setStatus("error", e.message);
  }
});
$("dl-tiles").addEventListener("click", async () => {
  const v = state.view;
  if (!v) return;
  for (const [size, dims] of [[v.tile_size, 2], [v.tile_size_3d, 3]]) {
    const r = await api(`/api/tile?seed=${v.seed}&size=${size}&dims=${dims}&noise=${v.noise}`);
    download(await r.blob(), `${baseName()}.tile${dims}d.f32`);
  }
});

// ---- for tests and scripts ----------------------------------------------------------------------

window.pistex = {
  // True when no request is pending and the last one drew.
  idle: () => !state.timer && state.inflight === 0 && $("status").dataset.state === "ready",
  drawn: () => state.drawn,
  status: () => $("status").textContent,
  view: () => ({ origin: state.origin.slice(), scale: state.scale, z: state.z, mode: state.mode, width: canvas.width, height: canvas.height }),
  model: () => state.view && state.view.model,
  // The canvas as RGB bytes, top row first, base64.
  pixels: () => {
    const w = canvas.width, h = canvas.height, rgba = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, rgba);
    let s = "";
    for (let y = h - 1; y >= 0; y--)
      for (let x = 0; x < w; x++) {
        const k = 4 * (y * w + x);
        s += String.fromCharCode(rgba[k], rgba[k + 1], rgba[k + 2]);
      }
    return btoa(s);
  },
  setView: (origin, scale, z) => {
    state.origin = origin.slice();
    state.z = z || 0;
    setScale(scale, [0, 0]);
    state.origin = origin.slice();
    redraw();
  },
  // The material view: load a material's model text, pick a tab (a map's name, "normal", "lit"),
  // set the light (degrees).
  loadMaterial: (text) => loadMaterial(text),
  setTab: (name) => document.querySelector(`input[name="map-tab"][value="${name}"]`).click(),
  setLight: (azimuth, elevation) => {
    for (const [id, v] of [["light-azimuth", azimuth], ["light-elevation", elevation]]) {
      $(id).value = v;
      $(id).dispatchEvent(new Event("input"));
    }
  },
  light: () => lightDirection(),
  // How the next photo is analysed: structure "auto", "on" or "off" (the select), and the
  // layer's largest edge in pixels (null: the default).
  setAnalysis: (structure, size) => {
    $("structure-mode").value = structure;
    state.structureSize = size;
  },
  // The structure toggle, as a click on it would set it.
  setStructure: (on) => {
    if ($("structure").checked !== on) $("structure").click();
  },
  setMode: (mode) => {
    document.querySelector(`input[name="mode"][value="${mode}"]`).click();
  },
  // The renderer WebGL reports, whether the page takes it for a software one, and the time of the
  // last synchronised frame (ms).
  renderer: () => ({ renderer, software, frameMs: state.frameMs }),
};

if (!gl) setStatus("error", "this browser has no WebGL2; the editor needs it");
else {
  applies("none");
  if (software) {
    $("spin").checked = false;
    $("spin").closest("label").title = slowReason();
  }
}
