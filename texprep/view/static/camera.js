// The orbit camera of texprep/render/camera.py, line for line (row-major 4x4 arrays like numpy's).
const rad = (d) => (d * Math.PI) / 180;

export function fitDistance(fov) {
  return 1.08 / Math.sin(rad(fov) / 2); // the unit sphere fits, with margin
}

export function eyeOf(cam) {
  const d = cam.distance || fitDistance(cam.fov);
  const az = rad(cam.azimuth), el = rad(cam.elevation);
  return [d * Math.cos(el) * Math.sin(az), d * Math.sin(el), d * Math.cos(el) * Math.cos(az)];
}

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.hypot(a[0], a[1], a[2]);
const unit = (a) => { const n = norm(a); return [a[0] / n, a[1] / n, a[2] / n]; };

// (view, projection, eye); pan moves eye and target together (the page's shift-drag; 0 in URLs)
export function matrices(cam, pan = [0, 0, 0]) {
  const offset = eyeOf(cam);
  const eye = [offset[0] + pan[0], offset[1] + pan[1], offset[2] + pan[2]];
  const fwd = unit(sub([0, 0, 0], offset));
  let up = [0, 1, 0];
  if (Math.abs(dot(fwd, up)) > 0.999) up = [0, 0, fwd[1] < 0 ? -1 : 1];
  const right = unit(cross(fwd, up));
  const trueUp = cross(right, fwd);
  const rows = [right, trueUp, [-fwd[0], -fwd[1], -fwd[2]]];
  const view = [];
  for (let r = 0; r < 3; r++) view.push([...rows[r], -dot(rows[r], eye)]);
  view.push([0, 0, 0, 1]);
  const dist = norm(offset);
  const near = Math.max(dist - 1.5, 1e-3), far = dist + 1.5;
  const f = 1 / Math.tan(rad(cam.fov) / 2);
  const proj = [[f, 0, 0, 0], [0, f, 0, 0], [0, 0, (far + near) / (near - far), (2 * far * near) / (near - far)], [0, 0, -1, 0]];
  return { view, proj, eye };
}

export function mul(a, b) {
  const out = [];
  for (let i = 0; i < 4; i++) {
    out.push([0, 0, 0, 0]);
    for (let j = 0; j < 4; j++) for (let k = 0; k < 4; k++) out[i][j] += a[i][k] * b[k][j];
  }
  return out;
}

export function inverse(m) {
  // Gauss-Jordan with partial pivoting, in doubles
  const a = m.map((r, i) => [...r, ...[0, 0, 0, 0].map((_, j) => (i === j ? 1 : 0))]);
  for (let c = 0; c < 4; c++) {
    let p = c;
    for (let r = c + 1; r < 4; r++) if (Math.abs(a[r][c]) > Math.abs(a[p][c])) p = r;
    [a[c], a[p]] = [a[p], a[c]];
    const d = a[c][c];
    for (let j = 0; j < 8; j++) a[c][j] /= d;
    for (let r = 0; r < 4; r++) {
      if (r === c) continue;
      const f = a[r][c];
      for (let j = 0; j < 8; j++) a[r][j] -= f * a[c][j];
    }
  }
  return a.map((r) => r.slice(4));
}

// column-major Float32Array, what `matrix.T.tobytes()` hands moderngl
export function columnMajor(m) {
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) out[c * 4 + r] = m[r][c];
  return out;
}
