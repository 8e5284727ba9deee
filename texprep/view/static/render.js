// WebGL2 host of shaders/*.glsl: the passes of texprep/render/scene.py and deferred.py.
// The GLSL is the headless renderer's own files; only the #version line becomes
// "#version 300 es" + precision lines (and gl_PrimitiveID, which GLSL ES lacks, a flat varying).
import { columnMajor, inverse, matrices, mul } from "./camera.js";

const MODES = { pbr: 0, checker: 1, stretch: 4, angle: 4, area: 4, density: 5, seams: 1, normals: 2 };
const HEAT = ["stretch", "angle", "area"];
const LIGHT = { dir: [-0.5, -1.0, -0.4], color: [1.0, 0.97, 0.92], intensity: 2.0 }; // scene.Light
const SAMPLES = 4; // RenderOptions.samples
const CHECKER_CELLS = 4.0;
const MOTION_SCALE = [0.25, 0.5]; // a frame drawn while the mouse moves: this much of the canvas size
const MOTION_MS = [25, 45]; // motion frames come faster than the first: sharper; slower than the second: coarser
const sources = {};

export async function shaderText(name) {
  if (!sources[name]) sources[name] = fetch(`/shaders/${name}.glsl`).then((r) => {
    if (!r.ok) throw new Error(`shader ${name}: HTTP ${r.status}`);
    return r.text();
  });
  return sources[name];
}

const HEAD = ["#version 300 es", "precision highp float;", "precision highp int;", "precision highp sampler2D;"];

// gl.py's shader_source + program(defines): version, defines, common.glsl, the rest
export function esSource(text, { common = null, defines = [], primitive = false, vertex = false } = {}) {
  const rest = text.slice(text.indexOf("\n") + 1);
  const lines = [...HEAD, ...[...defines].sort().map((d) => `#define ${d} 1`)];
  if (vertex) {
    if (!primitive) return [...lines, rest].join("\n");
    return [...lines, "flat out highp int v_prim;", "#define main texprep_main", rest, "#undef main",
      "void main() { texprep_main(); v_prim = gl_VertexID / 3; }"].join("\n");
  }
  if (primitive) lines.push("flat in highp int v_prim;", "#define gl_PrimitiveID v_prim");
  if (common !== null) lines.push(common);
  return [...lines, rest].join("\n");
}

function halfFloats(f32) {
  // float32 -> IEEE half (round to nearest), for float textures without OES_texture_float_linear
  const out = new Uint16Array(f32.length), u = new Uint32Array(f32.buffer, f32.byteOffset, f32.length);
  for (let i = 0; i < u.length; i++) {
    const x = u[i], s = (x >>> 16) & 0x8000, e = ((x >>> 23) & 0xff) - 112, m = x & 0x7fffff;
    if (e <= 0) out[i] = s; else if (e >= 31) out[i] = s | 0x7c00;
    else out[i] = s | (e << 10) | ((m + 0x1000) >>> 13);
  }
  return out;
}

export class Renderer {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl2", { antialias: false, alpha: false, depth: false, preserveDrawingBuffer: true, premultipliedAlpha: false });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.gl = gl;
    if (!gl.getExtension("EXT_color_buffer_float")) throw new Error("WebGL2 without EXT_color_buffer_float: cannot draw the G-buffer");
    this.floatLinear = !!gl.getExtension("OES_texture_float_linear");
    this.aniso = gl.getExtension("EXT_texture_filter_anisotropic");
    this.parallel = gl.getExtension("KHR_parallel_shader_compile");
    this.programs = new Map(); // variant -> Promise of its program
    this.compiled = new Set(); // the programs linked so far (their vertex arrays name the asset's buffers)
    this.targets = new Map(); // size|emits|samples -> the frame's targets
    this.quad = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quad);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, -1, 1, 1, -1, 1, 1]), gl.STATIC_DRAW);
    this.asset = null;
    this.env = null;
  }

  // one promise per variant, shared by every caller; with KHR_parallel_shader_compile the page
  // goes on fetching while the GPU process compiles (status is read only once it is complete)
  program(vert, frag, defines = [], primitive = false) {
    const key = `${vert}|${frag}|${defines.join(",")}|${primitive}`;
    if (!this.programs.has(key)) {
      const p = this.compile(vert, frag, defines, primitive);
      this.programs.set(key, p);
      p.catch(() => this.programs.delete(key));
    }
    return this.programs.get(key);
  }

  async compile(vert, frag, defines, primitive) {
    const gl = this.gl;
    const [vs, fs, common] = await Promise.all([shaderText(vert), shaderText(frag), shaderText("common")]);
    const shader = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      return s;
    };
    const p = gl.createProgram();
    const shaders = [[shader(gl.VERTEX_SHADER, esSource(vs, { vertex: true, primitive })), vert],
      [shader(gl.FRAGMENT_SHADER, esSource(fs, { common, defines, primitive })), frag]];
    for (const [s] of shaders) gl.attachShader(p, s);
    gl.linkProgram(p);
    if (this.parallel) while (!gl.getProgramParameter(p, this.parallel.COMPLETION_STATUS_KHR)) await new Promise((r) => setTimeout(r, 4));
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) {
      for (const [s, name] of shaders) if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`${name}: ${gl.getShaderInfoLog(s)}`);
      throw new Error(`${vert} + ${frag}: ${gl.getProgramInfoLog(p)}`);
    }
    const uniforms = {};
    for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS); i++) {
      const u = gl.getActiveUniform(p, i);
      uniforms[u.name.replace(/\[0\]$/, "")] = { loc: gl.getUniformLocation(p, u.name), type: u.type };
    }
    const prog = { p, uniforms, vaos: new Map() };
    this.compiled.add(prog);
    return prog;
  }

  // the programs a frame of `mode` needs for `scene` (started early: view.js calls it on scene.json)
  programsFor(scene, mode, reflections = false) {
    const emits = scene.parts.some((p) => p.emissive_f.some((c) => c !== 0));
    const em = emits ? ["EMISSION"] : [];
    if (mode !== "pbr") return Promise.all([this.program("mesh.vert", "surface.frag", [], true)]);
    return Promise.all([...scene.parts.map((p) => this.program("mesh.vert", "gbuffer.frag", [...p.defines, ...em])),
      this.program("quad.vert", "shade.frag", [...em, "BACKGROUND", ...(reflections ? ["REFLECTIONS"] : [])])]);
  }

  set(prog, name, v) {
    const u = prog.uniforms[name];
    if (!u) return; // optimised away, as scene.set_uniform skips it
    const gl = this.gl;
    switch (u.type) {
      case gl.FLOAT: gl.uniform1f(u.loc, v); break;
      case gl.FLOAT_VEC2: gl.uniform2fv(u.loc, v); break;
      case gl.FLOAT_VEC3: gl.uniform3fv(u.loc, v); break;
      case gl.FLOAT_VEC4: gl.uniform4fv(u.loc, v); break;
      case gl.FLOAT_MAT4: gl.uniformMatrix4fv(u.loc, false, v); break;
      default: gl.uniform1i(u.loc, typeof v === "boolean" ? (v ? 1 : 0) : v);
    }
  }

  floatTexture(data, w, h, channels, { mipLevels = null, repeatX = false, filter = true } = {}) {
    const gl = this.gl;
    const fmt = channels === 3 ? [gl.RGB32F, gl.RGB16F, gl.RGB] : [gl.RG32F, gl.RG16F, gl.RG];
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const levels = mipLevels || [{ data, w, h }];
    levels.forEach((lv, i) => {
      if (this.floatLinear || !filter) gl.texImage2D(gl.TEXTURE_2D, i, fmt[0], lv.w, lv.h, 0, fmt[2], gl.FLOAT, lv.data);
      else gl.texImage2D(gl.TEXTURE_2D, i, fmt[1], lv.w, lv.h, 0, fmt[2], gl.HALF_FLOAT, halfFloats(lv.data));
    });
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAX_LEVEL, levels.length - 1);
    const min = !filter ? gl.NEAREST : levels.length > 1 ? gl.LINEAR_MIPMAP_LINEAR : gl.LINEAR;
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, min);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter ? gl.LINEAR : gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, repeatX ? gl.REPEAT : gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    return tex;
  }

  // env.json + its float32 files (texprep/view/prepare.py prepare_env), as scene.lighting_textures
  setEnv(env) {
    const [bh, bw] = env.doc.bg;
    this.env = {
      doc: env.doc,
      bg: this.floatTexture(env.bg, bw, bh, 3, { repeatX: true }),
      spec: this.floatTexture(null, 0, 0, 3, { repeatX: true, mipLevels: env.spec.map((d, i) => ({ data: d, w: env.doc.specular[i][1], h: env.doc.specular[i][0] })) }),
      lut: this.floatTexture(env.lut, env.doc.lut[1], env.doc.lut[0], 3),  // F0 scale, bias, IOR 1.5 albedo
      sh: new Float32Array(env.doc.sh),
    };
  }

  mapTexture(bitmap, srgb) {
    const gl = this.gl;
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, srgb ? gl.SRGB8_ALPHA8 : gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, bitmap);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    if (this.aniso) gl.texParameterf(gl.TEXTURE_2D, this.aniso.TEXTURE_MAX_ANISOTROPY_EXT, 8.0);
    return tex;
  }

  // scene.json, mesh.bin, lod.bin and the maps' bitmaps (prepare.write_buffers)
  setAsset(a) {
    const gl = this.gl, s = a.scene;
    const verts = new Float32Array(a.mesh, 0, s.vertices * 12);
    const idx = new Uint32Array(a.mesh, s.vertices * 48, s.indices);
    const vbo = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.STATIC_DRAW);
    const ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
    const uv1 = s.uv1 ? gl.createBuffer() : null; // TEXCOORD_1 after the indices (a baked AO reads it)
    if (uv1) {
      gl.bindBuffer(gl.ARRAY_BUFFER, uv1);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(a.mesh, s.vertices * 48 + s.indices * 4, s.vertices * 2), gl.STATIC_DRAW);
    }
    const maps = {};
    for (const [file, { bitmap, srgb }] of Object.entries(a.bitmaps)) maps[file] = this.mapTexture(bitmap, srgb);
    let lod = null; // the coarser faces of motion frames (prepare.motion_faces)
    if (a.lod && a.lod.byteLength) {
      lod = { ibo: gl.createBuffer(), count: a.lod.byteLength / 4 };
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, lod.ibo);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(a.lod), gl.STATIC_DRAW);
    }
    if (this.asset) this.dropAsset();
    this.asset = { scene: s, verts, idx, vbo, ibo, uv1, maps, seams: null, lod, faces: {}, extras: false, flat: null, vaos: [] };
    for (const prog of this.compiled) prog.vaos.clear();
  }

  // the seam edges and per-face heat colours, which only seams and the heat maps need (fetched later)
  addExtras(a) {
    const gl = this.gl;
    if (this.asset.extras) return;
    let seams = null;
    if (a.seams && a.seams.byteLength) {
      seams = { ibo: gl.createBuffer(), count: a.seams.byteLength / 4 };
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, seams.ibo);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(a.seams), gl.STATIC_DRAW);
    }
    const faces = {};
    for (const [metric, buf] of Object.entries(a.faces || {})) {
      const n = buf.byteLength / 12, w = 2048, rows = Math.ceil(n / w);
      const px = new Float32Array(rows * w * 3);
      px.set(new Float32Array(buf));
      faces[metric] = this.floatTexture(px, w, rows, 3, { filter: false });
    }
    Object.assign(this.asset, { seams, faces, extras: true });
  }

  dropAsset() {
    const gl = this.gl, a = this.asset;
    for (const b of [a.vbo, a.ibo, a.uv1, a.seams && a.seams.ibo, a.lod && a.lod.ibo, a.flat && a.flat.vbo]) if (b) gl.deleteBuffer(b);
    for (const t of [...Object.values(a.maps), ...Object.values(a.faces)]) gl.deleteTexture(t);
    for (const v of a.vaos) gl.deleteVertexArray(v);
    this.asset = null;
  }

  // the vertex array of prog over (vbo, ibo): position, normal, uv, tangent, 48 bytes a vertex
  vao(prog, vbo, ibo, tag) {
    if (prog.vaos.has(tag)) return prog.vaos.get(tag);
    const gl = this.gl;
    const v = gl.createVertexArray();
    gl.bindVertexArray(v);
    gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
    [["in_pos", 3, 0], ["in_normal", 3, 12], ["in_uv", 2, 24], ["in_tangent", 4, 32]].forEach(([n, c, off]) => {
      const loc = gl.getAttribLocation(prog.p, n);
      if (loc < 0) return;
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, c, gl.FLOAT, false, 48, off);
    });
    const loc1 = this.asset.uv1 && vbo === this.asset.vbo ? gl.getAttribLocation(prog.p, "in_uv1") : -1;
    if (loc1 >= 0) {
      gl.bindBuffer(gl.ARRAY_BUFFER, this.asset.uv1);
      gl.enableVertexAttribArray(loc1);
      gl.vertexAttribPointer(loc1, 2, gl.FLOAT, false, 8, 0);
    }
    if (ibo) gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bindVertexArray(null);
    prog.vaos.set(tag, v);
    this.asset.vaos.push(v);
    return v;
  }

  flatBuffer() {
    // one vertex per face corner, so gl_VertexID / 3 is the face (the heat maps' gl_PrimitiveID)
    const a = this.asset;
    if (!a.flat) {
      const out = new Float32Array(a.idx.length * 12);
      for (let i = 0; i < a.idx.length; i++) out.set(a.verts.subarray(a.idx[i] * 12, a.idx[i] * 12 + 12), i * 12);
      const gl = this.gl, vbo = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
      gl.bufferData(gl.ARRAY_BUFFER, out, gl.STATIC_DRAW);
      a.flat = { vbo };
    }
    return a.flat.vbo;
  }

  samples(format, wanted) {
    const gl = this.gl;
    const counts = gl.getInternalformatParameter(gl.RENDERBUFFER, format, gl.SAMPLES);
    return Math.min(wanted, counts && counts.length ? counts[0] : 0, gl.getParameter(gl.MAX_SAMPLES));
  }

  // the G-buffer of deferred.Targets: multisampled renderbuffers, resolved into textures
  gbuffer(size, emits, wanted) {
    const key = `${size}|${emits}|${wanted}`;
    if (this.targets.has(key)) return this.targets.get(key);
    const gl = this.gl;
    const formats = [gl.SRGB8_ALPHA8, gl.RGBA16F, gl.RGBA8, ...(emits ? [gl.SRGB8_ALPHA8] : [])];
    const n = Math.min(...formats.map((f) => this.samples(f, wanted)));
    const resolved = formats.map((f) => {
      const t = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, t);
      gl.texStorage2D(gl.TEXTURE_2D, 1, f, size, size);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      const fb = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, t, 0);
      return { t, fb };
    });
    const ms = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, ms);
    const rb = (fmt, att) => {
      const r = gl.createRenderbuffer();
      gl.bindRenderbuffer(gl.RENDERBUFFER, r);
      gl.renderbufferStorageMultisample(gl.RENDERBUFFER, n, fmt, size, size);
      gl.framebufferRenderbuffer(gl.FRAMEBUFFER, att, gl.RENDERBUFFER, r);
    };
    // without MSAA (motion frames) the pass draws straight into the textures: no resolve blits
    const direct = n === 0;
    formats.forEach((f, i) => direct ? gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + i, gl.TEXTURE_2D, resolved[i].t, 0)
      : rb(f, gl.COLOR_ATTACHMENT0 + i));
    rb(gl.DEPTH_COMPONENT24, gl.DEPTH_ATTACHMENT);
    gl.drawBuffers(formats.map((_, i) => gl.COLOR_ATTACHMENT0 + i));
    // the surface views: one RGBA8 target at the same MSAA (scene._targets)
    const sv = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, sv);
    const ns = this.samples(gl.RGBA8, wanted);
    for (const [fmt, att] of [[gl.RGBA8, gl.COLOR_ATTACHMENT0], [gl.DEPTH_COMPONENT24, gl.DEPTH_ATTACHMENT]]) {
      const r = gl.createRenderbuffer();
      gl.bindRenderbuffer(gl.RENDERBUFFER, r);
      gl.renderbufferStorageMultisample(gl.RENDERBUFFER, ns, fmt, size, size);
      gl.framebufferRenderbuffer(gl.FRAMEBUFFER, att, gl.RENDERBUFFER, r);
    }
    // its resolve (same format, as a multisample blit needs), then copied to the canvas
    const st = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, st);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA8, size, size);
    const sr = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, sr);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, st, 0);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    const t = { key, ms, resolved, direct, count: formats.length, surface: sv, surfaceResolved: sr, samples: n };
    this.targets.set(key, t);
    return t;
  }

  emits() {
    return this.asset.scene.parts.some((p) => p.emissive_f.some((c) => c !== 0));
  }

  async draw(state) {
    const a = this.asset, gl = this.gl, size = state.size;
    if (!a) throw new Error("no asset");
    if (state.mode === "pbr" && !this.env) throw new Error("no environment");
    if (this.canvas.width !== size) { this.canvas.width = size; this.canvas.height = size; }
    const { view, proj, eye } = matrices(state.camera, state.pan);
    const vp = mul(proj, view);
    const emits = this.emits();
    // a frame while the mouse moves is drawn at half the size without MSAA (SwiftShader shades
    // every sample) and scaled up; the settled frame, and every URL state's, is texprep render's
    const rs = state.moving ? this.motionSize(size) : size;
    this.coarse = !!(state.moving && a.lod && a.scene.parts.length <= 1); // and a coarser mesh
    const t = this.gbuffer(rs, emits, state.moving ? 0 : SAMPLES);
    // compile first: a draw never waits half-way
    // screen-space reflections on settled frames only (a motion frame keeps its pace)
    const progs = await this.programsFor(a.scene, state.mode, !!state.reflections && !state.moving);
    if (this.onCompiled) this.onCompiled();
    gl.viewport(0, 0, rs, rs);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    if (a.scene.cull) { gl.enable(gl.CULL_FACE); gl.cullFace(gl.BACK); } else gl.disable(gl.CULL_FACE);
    if (state.mode === "pbr") this.drawPbr(progs, vp, eye, t, rs, view, proj);
    else this.drawSurface(progs[0], state.mode, vp, eye, t, rs);
    if (rs !== size) { // the small frame, scaled up onto the canvas
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, t.surfaceResolved);
      gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, null);
      gl.viewport(0, 0, size, size);
      gl.blitFramebuffer(0, 0, rs, rs, 0, 0, size, size, gl.COLOR_BUFFER_BIT, gl.LINEAR);
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    }
    gl.bindVertexArray(null);
    gl.disable(gl.CULL_FACE);
    gl.disable(gl.DEPTH_TEST);
  }

  // the motion frame's size, adapted to the time between motion frames (their pace: a frame is
  // drawn per animation frame while dragging); a multiple of 16 so a few targets serve every scale
  motionSize(size) {
    const now = performance.now(), dt = now - (this.motionT || -1e9);
    this.motionT = now;
    if (this.motionScale === undefined) this.motionScale = MOTION_SCALE[1];
    if (dt < 250) {
      this.motionMs = this.motionMs === undefined ? dt : 0.7 * this.motionMs + 0.3 * dt;
      if (this.motionMs > MOTION_MS[1]) this.motionScale = Math.max(MOTION_SCALE[0], this.motionScale * 0.85);
      else if (this.motionMs < MOTION_MS[0]) this.motionScale = Math.min(MOTION_SCALE[1], this.motionScale * 1.1);
    }
    if (this.fixedMotionScale) this.motionScale = this.fixedMotionScale;
    return Math.max(16, Math.round((size * this.motionScale) / 16) * 16);
  }

  bindMaps(prog, part, unit) {
    const gl = this.gl;
    for (const name of ["albedo_map", "normal_map", "arm_map", "emissive_map", "occlusion1_map"]) {
      const m = part.maps[name];
      this.set(prog, "has_" + name.slice(0, -4), !!m);
      if (m) {
        gl.activeTexture(gl.TEXTURE0 + unit);
        gl.bindTexture(gl.TEXTURE_2D, this.asset.maps[m.file]);
        this.set(prog, name, unit++);
      }
    }
    if (!this.asset.scene.has_tangent) this.set(prog, "has_normal", false);
    return unit;
  }

  // with this.profile = {} each pass ends in a 1-pixel readback and adds its milliseconds (the benchmark)
  mark(name) {
    if (!this.profile) return;
    const gl = this.gl, px = new Uint8Array(4), fb = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    const now = performance.now();
    this.profile[name] = (this.profile[name] || 0) + now - (this.profileT || now);
    this.profileT = now;
  }

  drawPbr(progs, vp, eye, t, size, view, proj) {
    const gl = this.gl, a = this.asset;
    this.mark("setup");
    gl.bindFramebuffer(gl.FRAMEBUFFER, t.ms);
    for (let i = 0; i < t.count; i++) gl.clearBufferfv(gl.COLOR, i, [0, 0, 0, 0]);
    gl.clearBufferfv(gl.DEPTH, 0, [1]);
    this.mark("clear");
    const vpm = columnMajor(vp);
    a.scene.parts.forEach((part, i) => {
      const prog = progs[i];
      gl.useProgram(prog.p);
      this.set(prog, "mvp", vpm);
      this.set(prog, "cam_pos", eye);
      this.bindMaps(prog, part, 0);
      this.set(prog, "emissive_f", part.emissive_f);
      this.set(prog, "base_color", part.base_color);
      this.set(prog, "metallic_f", part.metallic_f);
      this.set(prog, "roughness_f", part.roughness_f);
      this.set(prog, "occlusion_f", 1.0);
      this.set(prog, "normal_scale", 1.0);
      if (this.coarse) { // a motion frame of a big single-part mesh
        gl.bindVertexArray(this.vao(prog, a.vbo, a.lod.ibo, "lod"));
        gl.drawElements(gl.TRIANGLES, a.lod.count, gl.UNSIGNED_INT, 0);
      } else {
        gl.bindVertexArray(this.vao(prog, a.vbo, a.ibo, "indexed"));
        gl.drawElements(gl.TRIANGLES, part.count * 3, gl.UNSIGNED_INT, part.first * 12);
      }
    });
    this.mark("gbuffer");
    gl.disable(gl.CULL_FACE);
    gl.disable(gl.DEPTH_TEST);
    // the MSAA resolve of every target (copy_framebuffer in deferred.render_pbr)
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, t.ms);
    for (let i = 0; i < t.count && !t.direct; i++) {
      gl.readBuffer(gl.COLOR_ATTACHMENT0 + i);
      gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, t.resolved[i].fb);
      gl.blitFramebuffer(0, 0, size, size, 0, 0, size, size, gl.COLOR_BUFFER_BIT, gl.NEAREST);
    }
    this.mark("resolve");
    const shade = progs[progs.length - 1], env = this.env;
    // onto the canvas; a motion frame into its small target (draw scales it up)
    gl.bindFramebuffer(gl.FRAMEBUFFER, size === this.canvas.width ? null : t.surfaceResolved);
    gl.useProgram(shade.p);
    // scene.bind_lighting
    this.set(shade, "specular_f", 1.0);
    this.set(shade, "exposure", 1.0);
    this.set(shade, "tonemap", 1);
    const n = Math.hypot(...LIGHT.dir);
    this.set(shade, "light_dir", LIGHT.dir.map((c) => c / n));
    this.set(shade, "light_color", LIGHT.color.map((c) => c * LIGHT.intensity));
    if (shade.uniforms.sh) gl.uniform3fv(shade.uniforms.sh.loc, env.sh);
    const bind = (tex, name, unit) => { gl.activeTexture(gl.TEXTURE0 + unit); gl.bindTexture(gl.TEXTURE_2D, tex); this.set(shade, name, unit); };
    bind(env.spec, "specular_map", 0);
    this.set(shade, "spec_max_lod", env.doc.specular.length - 1);
    bind(env.lut, "brdf_lut", 1);
    const names = ["g_albedo", "g_normal", "g_material", "g_emissive"];
    for (let i = 0; i < t.count; i++) bind(t.resolved[i].t, names[i], 2 + i);
    bind(env.bg, "env_map", 2 + t.count);
    this.set(shade, "inv_vp", columnMajor(inverse(mul(proj, view))));
    this.set(shade, "vp", vpm);
    this.set(shade, "cam_pos", eye);
    this.drawQuad(shade);
    this.mark("shade");
  }

  drawQuad(prog) {
    const gl = this.gl;
    if (!prog.quad) {
      prog.quad = gl.createVertexArray();
      gl.bindVertexArray(prog.quad);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.quad);
      const loc = gl.getAttribLocation(prog.p, "in_pos");
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 8, 0);
    }
    gl.bindVertexArray(prog.quad);
    gl.drawArrays(gl.TRIANGLES, 0, 6);
  }

  drawSurface(prog, mode, vp, eye, t, size) {
    const gl = this.gl, a = this.asset, s = a.scene;
    gl.bindFramebuffer(gl.FRAMEBUFFER, t.surface);
    gl.clearBufferfv(gl.COLOR, 0, [0.5, 0.5, 0.5, 1.0]); // the views sit on grey
    gl.clearBufferfv(gl.DEPTH, 0, [1]);
    gl.useProgram(prog.p);
    let unit = 0;
    if (mode === "normals") unit = this.bindMaps(prog, s.parts[0] || { maps: {} }, 0);
    else this.set(prog, "has_normal", false);
    this.set(prog, "normal_scale", 1.0);
    this.set(prog, "checker_cells", CHECKER_CELLS);
    this.set(prog, "texture_res", s.texture_res);
    this.set(prog, "mvp", columnMajor(vp));
    this.set(prog, "cam_pos", eye);
    this.set(prog, "mode", MODES[mode]);
    if (HEAT.includes(mode)) {
      if (!a.faces[mode]) throw new Error(`the model has no UVs: a ${mode} view needs them`);
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, a.faces[mode]);
      this.set(prog, "face_colors", unit);
      this.set(prog, "face_width", 2048);
      gl.bindVertexArray(this.vao(prog, this.flatBuffer(), null, "flat"));
      gl.drawArrays(gl.TRIANGLES, 0, a.idx.length);
    } else if (this.coarse) {
      gl.bindVertexArray(this.vao(prog, a.vbo, a.lod.ibo, "lod"));
      gl.drawElements(gl.TRIANGLES, a.lod.count, gl.UNSIGNED_INT, 0);
    } else {
      gl.bindVertexArray(this.vao(prog, a.vbo, a.ibo, "indexed"));
      gl.drawElements(gl.TRIANGLES, a.idx.length, gl.UNSIGNED_INT, 0);
    }
    if (mode === "seams" && a.seams) { // scene._draw_seams
      gl.bindVertexArray(this.vao(prog, a.vbo, a.seams.ibo, "seams"));
      this.set(prog, "mode", 6);
      this.set(prog, "flat_color", [0.95, 0.1, 0.1]);
      gl.depthFunc(gl.LEQUAL);
      gl.drawElements(gl.LINES, a.seams.count, gl.UNSIGNED_INT, 0);
      gl.depthFunc(gl.LESS);
    }
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, t.surface);
    gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, t.surfaceResolved);
    gl.blitFramebuffer(0, 0, size, size, 0, 0, size, size, gl.COLOR_BUFFER_BIT, gl.NEAREST);
    if (size !== this.canvas.width) return; // draw scales the small frame up
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, t.surfaceResolved);
    gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, null);
    gl.blitFramebuffer(0, 0, size, size, 0, 0, size, size, gl.COLOR_BUFFER_BIT, gl.NEAREST);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }
}
