// Hand-written canvas views (no third-party code): top view, orbiting 3-D view, metric plot.
"use strict";

const HUES = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#8c564b"];
const TRAIL_LEN = 60;

function fitCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(50, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(50, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return { w, h, dpr };
}

function niceStep(span) {
  const raw = Math.max(span / 5, 1e-9);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

function fmt(v) { return Math.abs(v) >= 100 ? v.toFixed(0) : +v.toFixed(2) + ""; }

// The drawable world: arena bounds, obstacle triangles (flat arrays), terrain grid.
class SceneModel {
  constructor(scene) {
    this.scene = scene || { arena: { min_m: [null, null, null], max_m: [null, null, null] }, obstacles: [] };
    this.obstacles = (this.scene.obstacles || []).map(o => ({ ...o, faces: Float32Array.from(o.faces.map(v => v ?? 0)) }));
    this.terrain = this.scene.terrain || null;
    this.dataLo = [Infinity, Infinity, Infinity];
    this.dataHi = [-Infinity, -Infinity, -Infinity];
    for (const o of this.obstacles) this.extend(o.faces);
    if (this.terrain) this.terrainTris = this.buildTerrain();
    this.target = this.obstacles.find(o => o.id === 0 && !o.static) || null;
  }
  extend(flat) {
    for (let i = 0; i < flat.length; i += 3) for (let k = 0; k < 3; k++) {
      const v = flat[i + k]; if (Number.isFinite(v)) { this.dataLo[k] = Math.min(this.dataLo[k], v); this.dataHi[k] = Math.max(this.dataHi[k], v); }
    }
  }
  // Terrain as triangles on at most 60 cells a side.
  buildTerrain() {
    const t = this.terrain, k = Math.max(1, Math.ceil(Math.max(t.rows, t.cols) / 60));
    const h = (r, c) => t.heights_m[r * t.cols + c] ?? 0;
    const at = (r, c) => [t.first_cell_m[0] + c * t.cell_m[0], t.first_cell_m[1] + r * t.cell_m[1], h(r, c)];
    let lo = Infinity, hi = -Infinity;
    for (const v of t.heights_m) if (v != null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    this.terrainRange = [lo, hi];
    const tris = [];
    for (let r = 0; r + k < t.rows; r += k) for (let c = 0; c + k < t.cols; c += k) {
      const a = at(r, c), b = at(r, c + k), d = at(r + k, c), e = at(r + k, c + k);
      tris.push([a, b, e], [a, e, d]);
    }
    for (const tr of tris) this.extend(tr.flat());
    return tris;
  }
  moveObstacle(m) {
    const o = this.obstacles.find(x => x.index === m.index);
    if (o) { o.faces = Float32Array.from(m.faces.map(v => v ?? 0)); o.position_m = m.position_m; }
  }
  bounds(positions) {
    const lo = [...this.dataLo], hi = [...this.dataHi];
    if (positions) for (let i = 0; i < positions.length; i += 3) for (let k = 0; k < 3; k++) {
      const v = positions[i + k]; if (Number.isFinite(v)) { lo[k] = Math.min(lo[k], v); hi[k] = Math.max(hi[k], v); }
    }
    const a = this.scene.arena || { min_m: [], max_m: [] };
    for (let k = 0; k < 3; k++) {
      const amin = a.min_m[k], amax = a.max_m[k];
      if (amin != null && amax != null && amax > amin) { lo[k] = amin; hi[k] = amax; }
      else if (!Number.isFinite(lo[k])) { lo[k] = k === 2 ? 0 : -1; hi[k] = k === 2 ? 2 : 1; }
      else { const pad = Math.max((hi[k] - lo[k]) * 0.08, 0.5); lo[k] -= pad; hi[k] += pad; }
    }
    lo[2] = Math.min(lo[2], 0);
    return { lo, hi };
  }
}

// Trails: the last TRAIL_LEN positions of each drone.
class Trails {
  constructor() { this.hist = []; }
  reset() { this.hist = []; }
  push(positions) {
    this.hist.push(positions);
    if (this.hist.length > TRAIL_LEN) this.hist.shift();
  }
}

// A fixed bounding box for a whole run: grows only, so the view does not jump each frame.
class StickyBounds {
  constructor() { this.b = null; }
  reset() { this.b = null; }
  update(b) {
    if (!this.b) { this.b = { lo: [...b.lo], hi: [...b.hi] }; return this.b; }
    for (let k = 0; k < 3; k++) { this.b.lo[k] = Math.min(this.b.lo[k], b.lo[k]); this.b.hi[k] = Math.max(this.b.hi[k], b.hi[k]); }
    return this.b;
  }
}

function shadeColour(normalZ, base) {
  const i = 0.45 + 0.55 * Math.min(1, Math.abs(normalZ));
  return `rgb(${Math.round(base[0] * i)},${Math.round(base[1] * i)},${Math.round(base[2] * i)})`;
}

function terrainColour(h, range) {
  const t = range[1] > range[0] ? (h - range[0]) / (range[1] - range[0]) : 0.5;
  const a = [84, 122, 74], b = [214, 196, 156];
  return `rgb(${[0, 1, 2].map(k => Math.round(a[k] + (b[k] - a[k]) * t)).join(",")})`;
}

function triNormalZ(p) {
  const u = [p[3] - p[0], p[4] - p[1], p[5] - p[2]], v = [p[6] - p[0], p[7] - p[1], p[8] - p[2]];
  const n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
  const l = Math.hypot(n[0], n[1], n[2]) || 1;
  return [n[0] / l, n[1] / l, n[2] / l];
}

class TopView {
  constructor(canvas) {
    this.canvas = canvas; this.ctx = canvas.getContext("2d");
    this.sticky = new StickyBounds(); this.onTarget = null; this.dragging = false; this.map = null;
    const pick = ev => {
      if (!this.map || !this.onTarget) return;
      const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
      const x = (ev.clientX - r.left) * dpr, y = (ev.clientY - r.top) * dpr;
      this.onTarget(this.map.inv(x, y));
    };
    canvas.addEventListener("mousedown", ev => { this.dragging = true; pick(ev); });
    canvas.addEventListener("mousemove", ev => { if (this.dragging) pick(ev); });
    window.addEventListener("mouseup", () => { this.dragging = false; });
  }
  draw(model, positions, trails, t) {
    const { w, h, dpr } = fitCanvas(this.canvas), ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.fillStyle = "#fafbfd"; ctx.fillRect(0, 0, w, h);
    const b = this.sticky.update(model.bounds(positions));
    const m = 38 * dpr, sx = (w - 2 * m) / (b.hi[0] - b.lo[0]), sy = (h - 2 * m) / (b.hi[1] - b.lo[1]);
    const s = Math.min(sx, sy), ox = m + ((w - 2 * m) - s * (b.hi[0] - b.lo[0])) / 2, oy = m + ((h - 2 * m) - s * (b.hi[1] - b.lo[1])) / 2;
    const X = x => ox + (x - b.lo[0]) * s, Y = y => h - oy - (y - b.lo[1]) * s;
    this.map = { inv: (px, py) => [b.lo[0] + (px - ox) / s, b.lo[1] + (h - oy - py) / s] };
    if (model.terrain) {
      const tr = model.terrain, k = Math.max(1, Math.ceil(Math.max(tr.rows, tr.cols) / 120));
      for (let r = 0; r < tr.rows; r += k) for (let c = 0; c < tr.cols; c += k) {
        const x = tr.first_cell_m[0] + c * tr.cell_m[0], y = tr.first_cell_m[1] + r * tr.cell_m[1];
        ctx.fillStyle = terrainColour(tr.heights_m[r * tr.cols + c] ?? 0, model.terrainRange);
        ctx.fillRect(X(x - tr.cell_m[0] * k / 2), Y(y + tr.cell_m[1] * k / 2), tr.cell_m[0] * k * s + 1, tr.cell_m[1] * k * s + 1);
      }
    }
    // Grid and labels.
    ctx.font = `${11 * dpr}px system-ui`; ctx.lineWidth = 1;
    for (let axis = 0; axis < 2; axis++) {
      const step = niceStep(b.hi[axis] - b.lo[axis]);
      for (let v = Math.ceil(b.lo[axis] / step) * step; v <= b.hi[axis] + 1e-9; v += step) {
        ctx.strokeStyle = "#e3e7ee"; ctx.beginPath();
        if (axis === 0) { ctx.moveTo(X(v), Y(b.lo[1])); ctx.lineTo(X(v), Y(b.hi[1])); }
        else { ctx.moveTo(X(b.lo[0]), Y(v)); ctx.lineTo(X(b.hi[0]), Y(v)); }
        ctx.stroke(); ctx.fillStyle = "#6b7280";
        if (axis === 0) { ctx.textAlign = "center"; ctx.fillText(fmt(v), X(v), Y(b.lo[1]) + 14 * dpr); }
        else { ctx.textAlign = "right"; ctx.fillText(fmt(v), X(b.lo[0]) - 5 * dpr, Y(v) + 4 * dpr); }
      }
    }
    ctx.strokeStyle = "#4b5563"; ctx.lineWidth = 1.5 * dpr; ctx.strokeRect(X(b.lo[0]), Y(b.hi[1]), (b.hi[0] - b.lo[0]) * s, (b.hi[1] - b.lo[1]) * s);
    ctx.textAlign = "left"; ctx.fillStyle = "#6b7280"; ctx.fillText("x / m", X(b.hi[0]) - 30 * dpr, Y(b.lo[1]) + 28 * dpr); ctx.fillText("y / m", X(b.lo[0]) - 34 * dpr, Y(b.hi[1]) - 10 * dpr);
    // Obstacles, lower faces first.
    for (const o of model.obstacles) {
      const f = o.faces, tris = [];
      for (let i = 0; i < f.length; i += 9) tris.push(i);
      tris.sort((a, c) => Math.max(f[a + 2], f[a + 5], f[a + 8]) - Math.max(f[c + 2], f[c + 5], f[c + 8]));
      const base = o === model.target ? [220, 120, 60] : [120, 134, 160];
      for (const i of tris) {
        ctx.fillStyle = shadeColour(triNormalZ(f.subarray(i, i + 9))[2], base);
        ctx.beginPath(); ctx.moveTo(X(f[i]), Y(f[i + 1])); ctx.lineTo(X(f[i + 3]), Y(f[i + 4])); ctx.lineTo(X(f[i + 6]), Y(f[i + 7])); ctx.closePath(); ctx.fill();
      }
    }
    if (model.target) {
      const p = model.target.position_m; ctx.strokeStyle = "#c2410c"; ctx.lineWidth = 2 * dpr;
      ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 9 * dpr, 0, 2 * Math.PI); ctx.moveTo(X(p[0]) - 14 * dpr, Y(p[1])); ctx.lineTo(X(p[0]) + 14 * dpr, Y(p[1])); ctx.moveTo(X(p[0]), Y(p[1]) - 14 * dpr); ctx.lineTo(X(p[0]), Y(p[1]) + 14 * dpr); ctx.stroke();
    }
    drawDrones2d(ctx, positions, trails, (x, y) => [X(x), Y(y)], dpr, false);
    drawTime(ctx, t, dpr);
  }
}

function drawTime(ctx, t, dpr) {
  if (t == null) return;
  ctx.textAlign = "left"; ctx.fillStyle = "#111827"; ctx.font = `600 ${13 * dpr}px system-ui`;
  ctx.fillText(`t = ${t.toFixed(1)} s`, 10 * dpr, 18 * dpr);
}

function drawDrones2d(ctx, positions, trails, P, dpr) {
  if (!positions) return;
  const n = positions.length / 3;
  if (trails && trails.hist.length > 1) {
    ctx.lineWidth = 1.2 * dpr; ctx.globalAlpha = 0.45;
    for (let a = 0; a < n; a++) {
      ctx.strokeStyle = HUES[a % 8]; ctx.beginPath();
      trails.hist.forEach((fr, k) => { if (fr.length < 3 * n) return; const q = P(fr[3 * a], fr[3 * a + 1], fr[3 * a + 2]); k ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
  }
  for (let a = 0; a < n; a++) {
    const q = P(positions[3 * a], positions[3 * a + 1], positions[3 * a + 2]);
    ctx.fillStyle = HUES[a % 8]; ctx.beginPath(); ctx.arc(q[0], q[1], 3.6 * dpr, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 1 * dpr; ctx.stroke();
  }
}

class View3D {
  constructor(canvas) {
    this.canvas = canvas; this.ctx = canvas.getContext("2d");
    this.az = -37.5 * Math.PI / 180; this.el = 30 * Math.PI / 180; this.zoom = 1; this.sticky = new StickyBounds();
    let last = null;
    canvas.addEventListener("mousedown", ev => { last = [ev.clientX, ev.clientY]; });
    window.addEventListener("mouseup", () => { last = null; });
    canvas.addEventListener("mousemove", ev => {
      if (!last) return;
      this.az -= (ev.clientX - last[0]) * 0.01; this.el = Math.max(-0.1, Math.min(1.55, this.el + (ev.clientY - last[1]) * 0.01));
      last = [ev.clientX, ev.clientY]; if (this.redraw) this.redraw();
    });
    canvas.addEventListener("wheel", ev => { ev.preventDefault(); this.zoom = Math.max(0.3, Math.min(8, this.zoom * (ev.deltaY < 0 ? 1.1 : 0.9))); if (this.redraw) this.redraw(); }, { passive: false });
  }
  draw(model, positions, trails, t) {
    const { w, h, dpr } = fitCanvas(this.canvas), ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.fillStyle = "#fafbfd"; ctx.fillRect(0, 0, w, h);
    const b = this.sticky.update(model.bounds(positions));
    const ca = Math.cos(this.az), sa = Math.sin(this.az), ce = Math.cos(this.el), se = Math.sin(this.el);
    const c = [0, 1, 2].map(k => (b.lo[k] + b.hi[k]) / 2);
    const plane = (x, y, z) => { x -= c[0]; y -= c[1]; z -= c[2]; const back = -x * sa + y * ca; return [x * ca + y * sa, z * ce + back * se, -back * ce + z * se]; };
    const r = 0.5 * Math.hypot(b.hi[0] - b.lo[0], b.hi[1] - b.lo[1], b.hi[2] - b.lo[2]);
    const s = this.zoom * Math.min(w, h) * 0.46 / r;
    const P = (x, y, z) => { const q = plane(x, y, z); return [w / 2 + q[0] * s, h / 2 - q[1] * s, q[2]]; };
    // Floor grid and box.
    ctx.lineWidth = 1;
    for (let axis = 0; axis < 2; axis++) {
      const step = niceStep(b.hi[axis] - b.lo[axis]);
      for (let v = Math.ceil(b.lo[axis] / step) * step; v <= b.hi[axis] + 1e-9; v += step) {
        const p = axis === 0 ? P(v, b.lo[1], b.lo[2]) : P(b.lo[0], v, b.lo[2]);
        const q = axis === 0 ? P(v, b.hi[1], b.lo[2]) : P(b.hi[0], v, b.lo[2]);
        ctx.strokeStyle = "#e3e7ee"; ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
      }
    }
    ctx.strokeStyle = "#9ca3af";
    for (let k = 0; k < 8; k++) for (let a = 0; a < 3; a++) if (!(k >> a & 1)) {
      const corner = m => [0, 1, 2].map(d => (m >> d & 1) ? b.hi[d] : b.lo[d]);
      const p = P(...corner(k)), q = P(...corner(k | 1 << a));
      ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
    }
    // Terrain and obstacle triangles, far to near.
    const tris = [];
    if (model.terrainTris) for (const tr of model.terrainTris) {
      const q = tr.map(v => P(v[0], v[1], v[2]));
      tris.push({ q, d: (q[0][2] + q[1][2] + q[2][2]) / 3, fill: terrainColour((tr[0][2] + tr[1][2] + tr[2][2]) / 3, model.terrainRange) });
    }
    for (const o of model.obstacles) {
      const f = o.faces, base = o === model.target ? [220, 120, 60] : [120, 134, 160];
      for (let i = 0; i < f.length; i += 9) {
        const q = [P(f[i], f[i + 1], f[i + 2]), P(f[i + 3], f[i + 4], f[i + 5]), P(f[i + 6], f[i + 7], f[i + 8])];
        const n = triNormalZ(f.subarray(i, i + 9)), light = Math.abs(0.32 * n[0] - 0.48 * n[1] + 0.82 * n[2]);
        const k = 0.4 + 0.6 * light;
        tris.push({ q, d: (q[0][2] + q[1][2] + q[2][2]) / 3, fill: `rgb(${Math.round(base[0] * k)},${Math.round(base[1] * k)},${Math.round(base[2] * k)})` });
      }
    }
    tris.sort((a, c2) => a.d - c2.d);
    for (const t3 of tris) {
      ctx.fillStyle = t3.fill; ctx.strokeStyle = t3.fill; ctx.beginPath();
      ctx.moveTo(t3.q[0][0], t3.q[0][1]); ctx.lineTo(t3.q[1][0], t3.q[1][1]); ctx.lineTo(t3.q[2][0], t3.q[2][1]); ctx.closePath(); ctx.fill(); ctx.stroke();
    }
    // Drones with their ground shadows.
    if (positions) {
      ctx.fillStyle = "rgba(0,0,0,0.12)";
      for (let a = 0; a < positions.length / 3; a++) { const g = P(positions[3 * a], positions[3 * a + 1], b.lo[2]); ctx.beginPath(); ctx.arc(g[0], g[1], 2.5 * dpr, 0, 2 * Math.PI); ctx.fill(); }
    }
    drawDrones2d(ctx, positions, trails, (x, y, z) => P(x, y, z), dpr);
    drawTime(ctx, t, dpr);
  }
}

class Plot {
  constructor(canvas, legend) { this.canvas = canvas; this.ctx = canvas.getContext("2d"); this.legend = legend; this.reset([]); }
  reset(names) {
    this.names = names || []; this.rows = [];
    if (this.legend) this.legend.innerHTML = this.names.map((n, k) => `<span><i style="background:${HUES[k % 8]}"></i>${n}</span>`).join("");
  }
  add(rows) { for (const r of rows) this.rows.push(r); }
  draw() {
    const { w, h, dpr } = fitCanvas(this.canvas), ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
    const m = { l: 52 * dpr, r: 12 * dpr, t: 10 * dpr, b: 24 * dpr };
    let t0 = Infinity, t1 = -Infinity, lo = Infinity, hi = -Infinity;
    for (const r of this.rows) { t0 = Math.min(t0, r[0]); t1 = Math.max(t1, r[0]); for (let k = 1; k < r.length; k++) if (r[k] != null) { lo = Math.min(lo, r[k]); hi = Math.max(hi, r[k]); } }
    if (!Number.isFinite(t0)) { t0 = 0; t1 = 1; lo = 0; hi = 1; }
    if (t1 <= t0) t1 = t0 + 1; if (hi <= lo) { hi = lo + 1; }
    const pad = (hi - lo) * 0.05; lo -= pad; hi += pad;
    const X = t => m.l + (t - t0) / (t1 - t0) * (w - m.l - m.r), Y = v => h - m.b - (v - lo) / (hi - lo) * (h - m.t - m.b);
    ctx.font = `${11 * dpr}px system-ui`; ctx.lineWidth = 1;
    const sy = niceStep(hi - lo);
    for (let v = Math.ceil(lo / sy) * sy; v <= hi; v += sy) { ctx.strokeStyle = "#eef0f4"; ctx.beginPath(); ctx.moveTo(m.l, Y(v)); ctx.lineTo(w - m.r, Y(v)); ctx.stroke(); ctx.fillStyle = "#6b7280"; ctx.textAlign = "right"; ctx.fillText(fmt(v), m.l - 6 * dpr, Y(v) + 4 * dpr); }
    const sx = niceStep(t1 - t0);
    for (let v = Math.ceil(t0 / sx) * sx; v <= t1; v += sx) { ctx.fillStyle = "#6b7280"; ctx.textAlign = "center"; ctx.fillText(fmt(v), X(v), h - 8 * dpr); }
    ctx.textAlign = "left"; ctx.fillText("t / s", w - m.r - 28 * dpr, h - 8 * dpr);
    ctx.strokeStyle = "#9ca3af"; ctx.strokeRect(m.l, m.t, w - m.l - m.r, h - m.t - m.b);
    const stride = Math.max(1, Math.floor(this.rows.length / (w / 2)));
    ctx.lineWidth = 1.6 * dpr;
    for (let k = 1; k <= this.names.length; k++) {
      ctx.strokeStyle = HUES[(k - 1) % 8]; ctx.beginPath(); let pen = false;
      for (let i = 0; i < this.rows.length; i += stride) { const r = this.rows[i], v = r[k]; if (v == null) { pen = false; continue; } pen ? ctx.lineTo(X(r[0]), Y(v)) : ctx.moveTo(X(r[0]), Y(v)); pen = true; }
      ctx.stroke();
    }
  }
}

window.Studio = { SceneModel, Trails, TopView, View3D, Plot };
