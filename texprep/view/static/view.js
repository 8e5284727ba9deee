// The page: its state is its URL (?model=&pack=&env=&method=&mode=&azimuth=&elevation=&distance=&fov=&size=&reflections=1),
// with `texprep render`'s names and defaults; <html data-ready="true"> once that state's frame is drawn.
import { Renderer, shaderText } from "./render.js";

const $ = (id) => document.getElementById(id);
const root = document.documentElement;
const CAMERA = { azimuth: 45, elevation: 25, distance: null, fov: 35 }; // the three-quarter view
const DENSITY_RAMP = ["#1a4de6", "#f2f2f2", "#e6331a"]; // surface.frag's density colours
let catalog = null;
let state = null;
let generation = 0; // a newer state makes an older draw's result moot
const views = {}; // "view" / "view2" -> { renderer, assetUrl }
const envCache = new Map();
const assetCache = new Map();
const times = (window.texprepTimes = {}); // page-clock milliseconds of the first load's steps (the benchmark)
const stamp = (name) => { if (!(name in times)) times[name] = performance.now(); };

function num(v, d) { const x = parseFloat(v); return Number.isFinite(x) ? x : d; }

function readUrl() {
  const q = new URLSearchParams(location.search);
  const model = catalog.models.find((m) => m.stem === q.get("model")) || catalog.models[0];
  return {
    model: model.stem,
    pack: q.has("pack") ? q.get("pack") : model.default_pack,
    env: q.get("env") || catalog.envs[0],
    method: q.get("method") || model.default_method,
    mode: q.get("mode") || "pbr",
    split: q.get("split") || "",
    reflections: q.get("reflections") === "1",
    size: Math.round(num(q.get("size"), 512)),
    camera: { azimuth: num(q.get("azimuth"), CAMERA.azimuth), elevation: num(q.get("elevation"), CAMERA.elevation),
      distance: q.has("distance") ? num(q.get("distance"), null) : null, fov: num(q.get("fov"), CAMERA.fov) },
    pan: [0, 0, 0],
  };
}

function writeUrl() {
  const q = new URLSearchParams();
  for (const k of ["model", "pack", "env", "method", "mode"]) q.set(k, state[k]);
  for (const k of ["azimuth", "elevation", "distance", "fov"]) if (state.camera[k] !== null) q.set(k, +state.camera[k].toFixed(3));
  q.set("size", state.size);
  if (state.split) q.set("split", state.split);
  if (state.reflections) q.set("reflections", "1");
  history.replaceState(null, "", `?${q}`);
}

function fill(sel, items, value, labels = {}) {
  sel.innerHTML = "";
  for (const it of items) sel.add(new Option(labels[it] || it, it, false, it === value));
  sel.value = value;
}

async function getJson(url) {
  const r = await fetch(url);
  const doc = await r.json().catch(() => ({ state: "error", error: `HTTP ${r.status}` }));
  if (!r.ok && doc.state !== "error") throw new Error(`HTTP ${r.status} for ${url}`);
  return doc;
}

async function getBuf(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`HTTP ${r.status} for ${url}`);
  return r.arrayBuffer();
}

// poll a preparation job until it is ready (its progress in the status line)
async function job(url, what) {
  for (;;) {
    const doc = await getJson(`${url}&wait=2`);
    if (doc.state === "ready") return doc;
    if (doc.state === "error") throw new Error(doc.error);
    $("status").textContent = `${what}: ${doc.progress}`;
  }
}

async function loadEnv(stem, issued = null) {
  if (!envCache.has(stem)) envCache.set(stem, (async () => {
    const ready = await job(`/api/env?env=${encodeURIComponent(stem)}`, `environment ${stem}`), base = ready.url;
    const doc = ready.doc || await getJson(`${base}env.json`);
    const all = Promise.all([getBuf(`${base}bg.f32`), getBuf(`${base}lut.f32`),
      ...doc.specular.map((_, i) => getBuf(`${base}spec${i}.f32`))]);
    if (issued) issued();
    const [bg, lut, ...spec] = await all;
    stamp("env loaded");
    return { doc, bg: new Float32Array(bg), lut: new Float32Array(lut), spec: spec.map((b) => new Float32Array(b)) };
  })());
  const p = envCache.get(stem);
  p.catch(() => envCache.delete(stem));
  return p;
}

function assetQuery(s, method) {
  return `model=${encodeURIComponent(s.model)}&pack=${encodeURIComponent(s.pack)}&method=${encodeURIComponent(method)}`;
}

// the frame's data: scene.json, then (in parallel) mesh.bin, lod.bin and the maps; `issued(scene)`
// is called once their requests are out (the page compiles its programs while they arrive)
async function loadAsset(s, method, issued = null) {
  const key = assetQuery(s, method);
  if (!assetCache.has(key)) assetCache.set(key, (async () => {
    const ready = await job(`/api/asset?${key}`, `${s.model} x ${method}`), base = ready.url;
    const scene = ready.doc || await getJson(`${base}scene.json`);
    const files = {};
    for (const p of scene.parts) for (const m of Object.values(p.maps)) files[m.file] = m.srgb;
    const all = Promise.all([getBuf(`${base}mesh.bin`), scene.lod ? getBuf(`${base}${scene.lod.file}`) : null,
      ...Object.keys(files).map(async (f) => createImageBitmap(await (await fetch(`${base}${f}`)).blob(),
        { imageOrientation: "flipY", premultiplyAlpha: "none", colorSpaceConversion: "none" }))]);
    if (issued) issued(scene);
    const [mesh, lod, ...maps] = await all;
    const bitmaps = {};
    Object.keys(files).forEach((f, i) => { bitmaps[f] = { bitmap: maps[i], srgb: files[f] }; });
    stamp("asset loaded");
    return { base, scene, mesh, lod, bitmaps, extras: null };
  })());
  const p = assetCache.get(key);
  p.catch(() => assetCache.delete(key));
  return p;
}

// seams.bin and the faces_*.bin heat colours: only the seams and heat-map modes draw them
function loadExtras(asset) {
  if (!asset.extras) {
    const { base, scene } = asset, heat = Object.keys(scene.heat);
    asset.extras = Promise.all([scene.seams ? getBuf(`${base}${scene.seams}`) : null,
      ...heat.map((m) => getBuf(`${base}${scene.heat[m].file}`))]).then(([seams, ...bufs]) => {
      const faces = {};
      heat.forEach((m, i) => { faces[m] = bufs[i]; });
      return { seams, faces };
    });
    asset.extras.catch(() => { asset.extras = null; });
  }
  return asset.extras;
}

const EXTRA_MODES = ["seams", "stretch", "angle", "area"];

function finish() {
  for (const v of Object.values(views)) {
    const gl = v.renderer.gl;
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
  }
}

function renderer(id) {
  if (!views[id]) {
    views[id] = { renderer: new Renderer($(id)), assetKey: null, env: null };
    views[id].renderer.onCompiled = () => stamp("programs compiled");
  }
  return views[id];
}

const fmt = (v) => (typeof v === "number" && !Number.isInteger(v) ? v.toFixed(3) : v ?? "-");

// the metrics stage's figures of each drawn method (a column per canvas)
function showFigures(...scenes) {
  const rows = [["triangles", (s) => s.faces], ["method", (s) => s.method], ["L2 stretch", (s, m) => m.l2_stretch],
    ["Linf stretch", (s, m) => m.linf_stretch], ["angle K (mean)", (s, m) => m.angle && m.angle.mean],
    ["area |log| (mean)", (s, m) => m.area && m.area.mean_abs_log], ["flipped faces", (s, m) => m.flipped_faces],
    ["charts", (s, m) => m.charts], ["seam vertices", (s) => s.seam_vertices]];
  $("figures").innerHTML = rows.map(([k, f]) => `<tr><td>${k}</td>${scenes.map((s) => `<td>${fmt(f(s, s.metrics || {}))}</td>`).join("")}</tr>`).join("");
}

function showColorbar(scene) {
  const bar = $("colorbar");
  const heat = scene && scene.heat[state.mode];
  if (heat) {
    $("bar").style.background = `linear-gradient(to right, ${heat.ramp.join(", ")})`;
    $("bar-label").textContent = heat.label;
    $("bar-lo").textContent = heat.lo;
    $("bar-hi").textContent = heat.hi;
  } else if (state.mode === "density") {
    $("bar").style.background = `linear-gradient(to right, ${DENSITY_RAMP.join(", ")})`;
    $("bar-label").textContent = "texels per pixel (log2)";
    $("bar-lo").textContent = "1/8";
    $("bar-hi").textContent = "8";
  }
  bar.hidden = !(heat || state.mode === "density");
}

let screenTimer = null;
function screenFigures() {
  clearTimeout(screenTimer);
  const gen = generation;
  screenTimer = setTimeout(async () => {
    const c = state.camera;
    const q = `${assetQuery(state, state.method)}&azimuth=${c.azimuth}&elevation=${c.elevation}&fov=${c.fov}&size=${state.size}` + (c.distance ? `&distance=${c.distance}` : "");
    try {
      const doc = await getJson(`/api/screen?${q}`);
      if (gen !== generation) return;
      const r = doc.result || {};
      const rows = doc.state === "error" ? [["error", doc.error]] : Object.entries(r).filter(([, v]) => typeof v === "number");
      $("screen").innerHTML = rows.map(([k, v]) => `<tr><td>${k}</td><td>${typeof v === "number" && !Number.isInteger(v) ? v.toFixed(3) : v}</td></tr>`).join("");
    } catch (e) { $("screen").innerHTML = ""; }
  }, 250);
}

async function drawOne(id, method, gen) {
  const v = renderer(id);
  const early = (scene) => v.renderer.programsFor(scene, state.mode).catch(() => {}); // draw reports a failure
  const [asset, env] = await Promise.all([loadAsset(state, method, early), state.mode === "pbr" ? loadEnv(state.env) : null]);
  const extras = EXTRA_MODES.includes(state.mode) ? await loadExtras(asset) : null;
  if (gen !== generation) return null;
  const key = assetQuery(state, method);
  if (v.assetKey !== key) { v.renderer.setAsset(asset); v.assetKey = key; }
  if (extras) v.renderer.addExtras(extras);
  if (env && v.env !== state.env) { v.renderer.setEnv(env); v.env = state.env; }
  await v.renderer.draw(state);
  return asset;
}

// draw the current state into both canvases; data-ready / data-error say how it went
async function redraw({ quick = false } = {}) {
  const gen = ++generation;
  if (!quick) { // a drag's frames leave the attributes alone; its last (full) frame sets them
    root.removeAttribute("data-ready");
    root.removeAttribute("data-error");
    writeUrl();
  }
  try {
    if (!window.texprepFirstPaintMs) { // the page's first frame: a quick one (as while dragging) first
      state.moving = true;
      try { await drawOne("view", state.method, gen); } finally { state.moving = false; }
      finish();
      window.texprepFirstPaintMs = performance.now();
      stamp("first paint");
      await new Promise((r) => requestAnimationFrame(r));
      if (gen !== generation) return;
    }
    const jobs = [drawOne("view", state.method, gen)];
    if (state.split) jobs.push(drawOne("view2", state.split, gen));
    const [asset, second] = await Promise.all(jobs);
    if (gen !== generation || !asset) return;
    if (quick) return; // a frame while dragging: the page around the canvas stays as it is (no relayout)
    $("caption").textContent = `${state.model} · ${state.method} · ${state.mode}`;
    $("caption2").textContent = state.split ? `${state.model} · ${state.split} · ${state.mode}` : "";
    $("glb").href = `${asset.base}${asset.scene.glb}`;
    showFigures(asset.scene, ...(second ? [second.scene] : []));
    showColorbar(asset.scene);
    $("status").textContent = `${asset.scene.faces} triangles · ${state.size}px`;
    $("error").hidden = true;
    root.removeAttribute("data-error");
    if (!quick) { // the frame is done, not only queued, when data-ready says so
      finish();
      window.texprepFirstFrameMs = window.texprepFirstFrameMs || performance.now();
      stamp("full frame");
    }
    requestAnimationFrame(() => {
      if (gen !== generation) return;
      root.dataset.ready = "true";
    });
    if (!quick) screenFigures();
  } catch (e) {
    if (gen !== generation) return;
    const msg = String(e && e.message ? e.message : e);
    $("error").textContent = msg;
    $("error").hidden = false;
    $("status").textContent = "failed";
    root.dataset.error = msg;
  }
}

function syncControls() {
  fill($("model"), catalog.models.map((m) => m.stem), state.model);
  fill($("pack"), ["", ...catalog.packs], state.pack, { "": "(model's own)" });
  fill($("env"), catalog.envs, state.env);
  fill($("method"), catalog.methods, state.method);
  fill($("mode"), catalog.modes, state.mode);
  fill($("method2"), catalog.methods, state.split || catalog.methods.find((m) => m !== state.method) || state.method);
  $("split").checked = !!state.split;
  $("reflections").checked = !!state.reflections;
  $("second").hidden = !state.split;
}

function bindControls() {
  const on = (id, fn) => $(id).addEventListener("change", () => { fn($(id).value); syncControls(); redraw(); });
  on("model", (v) => {
    const m = catalog.models.find((x) => x.stem === v);
    Object.assign(state, { model: v, pack: m.default_pack, method: m.default_method });
  });
  on("pack", (v) => { state.pack = v; });
  on("env", (v) => { state.env = v; });
  on("method", (v) => { state.method = v; });
  on("mode", (v) => { state.mode = v; });
  on("method2", (v) => { if (state.split) state.split = v; });
  $("reflections").addEventListener("change", () => { state.reflections = $("reflections").checked; syncControls(); redraw(); });
  $("split").addEventListener("change", () => { state.split = $("split").checked ? $("method2").value : ""; syncControls(); redraw(); });
  $("reset").addEventListener("click", () => { state.camera = { ...CAMERA }; state.pan = [0, 0, 0]; redraw(); });
  for (const id of ["view", "view2"]) bindOrbit($(id));
}

// pointer moves change the camera at once but draw at most once an animation frame (the latest state)
let motionQueued = false;
function motionFrame() {
  if (motionQueued) return;
  motionQueued = true;
  requestAnimationFrame(() => {
    motionQueued = false;
    if (state.moving) redraw({ quick: true });
  });
}

function bindOrbit(canvas) {
  let last = null;
  canvas.addEventListener("pointerdown", (e) => { last = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { last = null; state.moving = false; redraw(); });
  canvas.addEventListener("pointermove", (e) => {
    if (!last) return;
    const dx = e.clientX - last[0], dy = e.clientY - last[1];
    last = [e.clientX, e.clientY];
    const c = state.camera;
    if (e.shiftKey) { // pan in the view plane, in unit-sphere radii
      const d = (c.distance || 1.08 / Math.sin((c.fov * Math.PI) / 360)) * 2 * Math.tan((c.fov * Math.PI) / 360) / state.size;
      const az = (c.azimuth * Math.PI) / 180, el = (c.elevation * Math.PI) / 180;
      const right = [Math.cos(az), 0, -Math.sin(az)];
      const up = [-Math.sin(el) * Math.sin(az), Math.cos(el), -Math.sin(el) * Math.cos(az)];
      for (let i = 0; i < 3; i++) state.pan[i] += (-dx * right[i] + dy * up[i]) * d;
    } else {
      c.azimuth -= dx * 0.5;
      c.elevation = Math.max(-90, Math.min(90, c.elevation + dy * 0.5));
    }
    state.moving = true;
    motionFrame();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const c = state.camera;
    const d = c.distance || 1.08 / Math.sin((c.fov * Math.PI) / 360);
    c.distance = Math.max(1.05, d * Math.exp(e.deltaY * 0.001));
    redraw();
  }, { passive: false });
}

// the benchmark's orbit: n frames at stepped azimuths, one an animation frame as while dragging
// (paced: false, each finished by a 1-pixel readPixels before the next); moving: false draws full
// frames (MSAA, every face); scale: a fixed motion scale instead of the adaptive one.
// Returns { fps, scale } (the motion scale at the end).
window.texprepOrbit = async (n = 60, moving = true, { paced = true, scale = null } = {}) => {
  const v = views.view, r = v.renderer, gl = r.gl, px = new Uint8Array(4);
  state.moving = moving;
  r.fixedMotionScale = scale;
  await r.draw(state);
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const t0 = performance.now();
  for (let i = 0; i < n; i++) {
    if (paced) await new Promise((res) => requestAnimationFrame(res));
    state.camera.azimuth += 360 / n;
    await r.draw(state);
    if (!paced) gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  }
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); // the last frame is done, not only queued
  const fps = (n * 1000) / (performance.now() - t0);
  state.moving = false;
  r.fixedMotionScale = null;
  return { fps, scale: r.motionScale };
};

window.texprepRenderer = () => views.view.renderer;

async function main() {
  try {
    stamp("script");
    for (const name of ["common", "mesh.vert", "gbuffer.frag", "quad.vert", "shade.frag", "surface.frag"]) shaderText(name);
    catalog = await getJson("/api/catalog");
    state = readUrl();
    // the data's requests go out before the WebGL context is made (that blocks this thread for a
    // while on SwiftShader); the programs compile (also blocking: no KHR_parallel_shader_compile
    // there) once every buffer request is out, so the downloads overlap both
    const first = { ...state };
    const out = [new Promise((r) => loadAsset(first, first.method, r).catch(() => {})),
      first.mode === "pbr" ? new Promise((r) => loadEnv(first.env, r).catch(() => {})) : null];
    Promise.all(out).then(([scene]) => renderer("view").renderer.programsFor(scene, first.mode)).catch(() => {});
    renderer("view");
    stamp("context");
    syncControls();
    bindControls();
    await redraw();
  } catch (e) {
    root.dataset.error = String(e.message || e);
    $("error").textContent = root.dataset.error;
    $("error").hidden = false;
  }
}
main();
