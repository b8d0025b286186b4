// The studio page: simulate, browse runs, fly. Talks only to this server's /api.
"use strict";
const S = window.Studio;
const TOKEN = new URLSearchParams(location.search).get("token");
const $ = id => document.getElementById(id);
const esc = s => String(s).replace(/[&<>"']/g, c => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
const withToken = url => TOKEN ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN) : url;

async function api(path, body, method) {
  const opts = { method: method || (body === undefined ? "GET" : "POST"), headers: {} };
  if (TOKEN) opts.headers.Authorization = "Bearer " + TOKEN;
  if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
  const r = await fetch(path, opts);
  const text = await r.text();
  let data = null; try { data = text ? JSON.parse(text) : null; } catch (_) { data = { error: text }; }
  if (!r.ok) throw new Error((data && data.error) || `${r.status} ${r.statusText}`);
  return data;
}

// ---------- tabs ----------
document.querySelectorAll("#tabs button").forEach(b => b.addEventListener("click", () => showPage(b.dataset.page)));
function showPage(name) {
  document.querySelectorAll("#tabs button").forEach(b => b.classList.toggle("active", b.dataset.page === name));
  document.querySelectorAll(".page").forEach(p => p.classList.toggle("active", p.id === "page-" + name));
  if (name === "runs") loadRuns();
  dirty = true;
}

// ---------- simulate ----------
const topView = new S.TopView($("top")), three = new S.View3D($("three")), plot = new S.Plot($("metrics"), $("legend"));
let model = new S.SceneModel(null), trails = new S.Trails(), positions = null, simT = null, dirty = true;
let source = null, formFields = [], original = {}, values = {}, plugins = [], es = null, running = false, paused = false;
three.redraw = () => { dirty = true; };

function frameLoop() {
  if (dirty) {
    dirty = false;
    if ($("page-simulate").classList.contains("active")) { topView.draw(model, positions, trails, simT); three.draw(model, positions, trails, simT); plot.draw(); }
    if ($("page-flight").classList.contains("active")) drawFlight();
  }
  requestAnimationFrame(frameLoop);
}
window.addEventListener("resize", () => { dirty = true; });

async function init() {
  try {
    const info = await api("/api/info");
    plugins = info.plugins.map(p => p.name);
    $("conn").textContent = `${info.version} · runs in ${info.runs_dir}`;
    const list = await api("/api/scenarios");
    $("shipped").innerHTML = list.map(s => `<option value="${esc(s.file)}">${esc(s.file)} — ${s.number} × ${esc(s.algorithm)}, ${s.time_max_s} s</option>`).join("");
    const pick = list.find(s => s.file === "pso.toml") || list[0];
    if (pick) { $("shipped").value = pick.file; await chooseSource({ kind: "shipped", name: pick.file }); }
  } catch (e) { showError("sim-error", e.message); }
  requestAnimationFrame(frameLoop);
}

$("shipped").addEventListener("change", () => chooseSource({ kind: "shipped", name: $("shipped").value }));
$("upload").addEventListener("change", async ev => {
  const f = ev.target.files[0]; if (!f) return;
  const text = await f.text();
  const safe = f.name.replace(/[^A-Za-z0-9._-]/g, "_");
  await chooseSource({ kind: f.name.toLowerCase().endsWith(".xml") ? "xml" : "toml", name: safe, text });
});
$("plugin").addEventListener("change", () => { values["swarm_algorithm_type"] = $("plugin").value; loadForm(); });
$("filter").addEventListener("input", () => renderForm());

async function chooseSource(src) { source = src; values = {}; original = {}; await loadForm(); }

function changedSet() {
  return Object.keys(values).filter(k => values[k] !== original[k]).map(k => ({ key: k, value: values[k] }));
}

async function loadForm() {
  hideError("sim-error");
  try {
    const f = await api("/api/scenario/form", { source, set: changedSet() });
    formFields = f.fields;
    for (const fl of f.fields) if (!(fl.key in original)) original[fl.key] = fl.value;
    const current = values["swarm_algorithm_type"] || f.algorithm;
    if (!("swarm_algorithm_type" in original)) original["swarm_algorithm_type"] = f.algorithm;
    $("plugin").innerHTML = f.plugins.map(p => `<option ${p === current ? "selected" : ""}>${esc(p)}</option>`).join("");
    $("scenario-label").textContent = f.label + (f.scenario ? ` — ${f.scenario.number} drones, ${f.scenario.time_max_s} s` : "");
    $("notes").innerHTML = (f.notes || []).slice(0, 6).map(n => "· " + esc(n)).join("<br>");
    if (f.error) showError("sim-error", f.error);
    if (f.preview && !running) {
      model = new S.SceneModel(f.preview); positions = null; simT = null; trails.reset();
      topView.sticky.reset(); three.sticky.reset(); dirty = true;
    }
    renderForm();
  } catch (e) { showError("sim-error", e.message); }
}

function renderForm() {
  const q = $("filter").value.trim().toLowerCase();
  const groups = new Map();
  for (const f of formFields) {
    if (f.key === "swarm_algorithm_type") continue;
    if (q && !f.key.toLowerCase().includes(q)) continue;
    if (!groups.has(f.group)) groups.set(f.group, []);
    groups.get(f.group).push(f);
  }
  const html = [];
  for (const [g, fields] of groups) {
    const open = g.startsWith("plugin") || g === "general" || q ? "open" : "";
    html.push(`<details class="group" ${open}><summary>${esc(g)}</summary>`);
    for (const f of fields) {
      const v = f.key in values ? values[f.key] : f.value;
      const changed = v !== original[f.key] ? "changed" : "";
      const input = f.kind === "bool"
        ? `<input type="checkbox" data-key="${esc(f.key)}" ${v === "true" ? "checked" : ""}>`
        : `<input data-key="${esc(f.key)}" value="${esc(v)}" ${f.kind === "number" ? 'inputmode="decimal"' : ""}>`;
      const meta = [f.unit ? `[${esc(f.unit)}]` : "", f.lower != null ? `range ${f.lower} … ${f.upper}` : "", f.default != null ? `default ${f.default}` : "", f.doc ? esc(f.doc) : ""].filter(Boolean).join(" · ");
      html.push(`<div class="field ${changed}"><span class="key" title="${esc(f.key)}">${esc(f.key.split(".").slice(f.group.startsWith("plugin") ? 2 : 1).join(".") || f.key)}</span>${input}${meta ? `<span class="meta">${meta}</span>` : ""}</div>`);
    }
    html.push("</details>");
  }
  $("form").innerHTML = html.join("") || '<p class="muted">No field.</p>';
  $("form").querySelectorAll("input").forEach(inp => inp.addEventListener("change", () => {
    values[inp.dataset.key] = inp.type === "checkbox" ? String(inp.checked) : inp.value.trim();
    inp.closest(".field").classList.toggle("changed", values[inp.dataset.key] !== original[inp.dataset.key]);
  }));
}

function showError(id, msg) { const e = $(id); e.textContent = msg; e.hidden = false; }
function hideError(id) { $(id).hidden = true; }

$("run").addEventListener("click", async () => {
  hideError("sim-error"); $("result").hidden = true;
  try {
    const r = await api("/api/sim/start", { source, set: changedSet(), speed: +$("speed").value });
    startStream(r.run);
  } catch (e) { showError("sim-error", e.message); }
});
$("pause").addEventListener("click", async () => {
  paused = !paused;
  await api("/api/sim/control", { action: paused ? "pause" : "resume" }).catch(e => showError("sim-error", e.message));
  $("pause").textContent = paused ? "▶ Resume" : "❚❚ Pause";
});
$("stop").addEventListener("click", () => api("/api/sim/control", { action: "stop" }).catch(e => showError("sim-error", e.message)));
$("speed").addEventListener("change", () => { if (running) api("/api/sim/control", { action: "speed", speed: +$("speed").value }).catch(() => {}); });

let lastTarget = 0;
topView.onTarget = xy => {
  if (!running || !model.target) return;
  const now = performance.now(); if (now - lastTarget < 50) return; lastTarget = now;
  model.target.position_m = [xy[0], xy[1], model.target.position_m[2]]; dirty = true;
  api("/api/sim/target", { x_m: xy[0], y_m: xy[1] }).catch(e => showError("sim-error", e.message));
};

function setRunning(on) {
  running = on; paused = false;
  $("pause").disabled = !on; $("stop").disabled = !on; $("pause").textContent = "❚❚ Pause";
}

function startStream(id) {
  if (es) es.close();
  trails.reset(); topView.sticky.reset(); three.sticky.reset(); positions = null; simT = null;
  setRunning(true); $("sim-status").textContent = `run ${id}: starting…`;
  es = new EventSource(withToken("/api/sim/events"));
  es.addEventListener("scene", ev => {
    const sc = JSON.parse(ev.data);
    model = new S.SceneModel(sc); plot.reset(sc.metric_names); dirty = true;
    $("top-hint").textContent = model.target && sc.algorithm === "pso" ? "drag the target with the mouse" : "";
    window.__studio = { frames: 0, metricRows: 0, scene: sc.name };
  });
  es.addEventListener("metrics", ev => { plot.add(JSON.parse(ev.data)); dirty = true; });
  es.addEventListener("frame", ev => {
    const f = JSON.parse(ev.data);
    positions = f.positions_m; simT = f.t_s; trails.push(positions); plot.add(f.metrics);
    for (const m of f.moved) model.moveObstacle(m);
    $("sim-status").textContent = `t = ${f.t_s.toFixed(1)} s · step ${f.step} / ${f.total_steps}`;
    $("progress-bar").style.width = (100 * f.step / Math.max(1, f.total_steps)).toFixed(1) + "%";
    if (window.__studio) { window.__studio.frames++; window.__studio.metricRows = plot.rows.length; }
    dirty = true;
  });
  es.addEventListener("end", ev => {
    const e = JSON.parse(ev.data); es.close(); es = null; setRunning(false);
    $("sim-status").textContent = `${e.state} at t = ${e.t_s.toFixed(1)} s`;
    if (window.__studio) window.__studio.end = e;
    showResult(e);
  });
}

async function showResult(e) {
  const box = $("result"); box.hidden = false;
  const means = e.means.map(([n, v]) => `<div>${esc(n)}</div><div>${v == null ? "–" : v.toFixed(5)}</div>`).join("");
  box.innerHTML = `<h3>Result — ${esc(e.state)}</h3>
    <div class="kv"><div>fitness F</div><div>${e.fitness == null ? "–" : e.fitness.toFixed(6)}</div>${means}
    <div>run directory</div><div>${esc(e.run || e.write_error || "")}</div></div>${e.message ? `<p class="muted">${esc(e.message)}</p>` : ""}
    <div id="result-run"></div>`;
  if (e.run) await showRun(e.run, $("result-run"));
}

// ---------- runs ----------
$("runs-refresh").addEventListener("click", loadRuns);
async function loadRuns() {
  try {
    const list = await api("/api/runs");
    $("runs-list").innerHTML = list.length ? list.map(r => {
      const s = r.summary || {}, ok = s.completed === false ? '<span class="pill bad">partial</span>' : "";
      return `<div class="run-item" data-run="${esc(r.name)}"><div class="n">${esc(r.name)}</div><div class="muted small">${s.n_agents ?? s.number ?? "?"} drones · F = ${s.fitness != null ? (+s.fitness).toFixed(4) : "–"} ${ok}</div></div>`;
    }).join("") : '<p class="muted">No run yet under the runs directory.</p>';
    $("runs-list").querySelectorAll(".run-item").forEach(el => el.addEventListener("click", () => {
      $("runs-list").querySelectorAll(".run-item").forEach(x => x.classList.toggle("sel", x === el));
      showRun(el.dataset.run, $("run-detail"));
    }));
  } catch (e) { $("runs-list").textContent = e.message; }
}

async function showRun(name, box) {
  try {
    const r = await api(`/api/runs/${encodeURIComponent(name)}`);
    const s = r.summary || {};
    const file = f => withToken(`/api/runs/${encodeURIComponent(name)}/file/${encodeURIComponent(f)}`);
    const kv = Object.entries(s).filter(([, v]) => typeof v !== "object").map(([k, v]) => `<div>${esc(k)}</div><div>${esc(typeof v === "number" ? +v.toPrecision(7) : v)}</div>`).join("");
    const pngs = r.files.filter(f => f.endsWith(".png")).map(f => `<a href="${file(f)}" target="_blank"><img src="${file(f)}" alt="${esc(f)}"></a>`).join("");
    const others = r.files.filter(f => !f.endsWith(".png")).map(f => `<a href="${file(f)}" download>${esc(f)}</a>`).join(" · ");
    box.innerHTML = `<div class="card"><h3>${esc(name)}</h3><div class="kv">${kv}</div><p class="small">${others}</p>
      <div class="buttons"><button class="render" data-view="both">Render GIF (top + 3-D)</button><button class="render" data-view="top">top view</button><button class="render" data-view="3d">3-D view</button></div>
      <div class="render-out muted small"></div></div><div class="plots">${pngs}</div>`;
    box.querySelectorAll("button.render").forEach(b => b.addEventListener("click", async () => {
      const out = box.querySelector(".render-out"); out.textContent = "rendering…";
      try {
        const g = await api(`/api/runs/${encodeURIComponent(name)}/render?view=${b.dataset.view}`, {});
        const url = file(g.file) + (TOKEN ? "&" : "?") + "v=" + Date.now();
        out.innerHTML = `${g.frames} frames, ${g.width_px}×${g.height_px} px — <a href="${url}" download="${esc(name)}.gif">download ${esc(g.file)}</a><br><img class="gif" src="${url}" style="max-width:100%;margin-top:8px;border-radius:6px">`;
      } catch (e) { out.textContent = e.message; }
    }));
  } catch (e) { box.textContent = e.message; }
}

// ---------- flight ----------
const ftop = new S.TopView($("f-top")), fthree = new S.View3D($("f-three"));
const fmodel = new S.SceneModel(null), ftrails = new S.Trails();
let fpositions = null, fstatus = null, attached = null, polling = null;
fthree.redraw = () => { dirty = true; };
function drawFlight() { ftop.draw(fmodel, fpositions, ftrails, null); fthree.draw(fmodel, fpositions, ftrails, null); }

$("attach").addEventListener("click", () => attach($("cmd-name").value.trim()));
$("detach").addEventListener("click", detach);
function detach() { if (polling) clearInterval(polling); polling = null; attached = null; $("detach").disabled = true; $("flight-status").textContent = "not attached"; }
async function attach(name) {
  detach(); hideError("flight-error"); attached = name; ftrails.reset(); ftop.sticky.reset(); fthree.sticky.reset();
  $("detach").disabled = false;
  await poll();
  polling = setInterval(poll, 250);
}
async function poll() {
  if (!attached) return;
  try {
    fstatus = await api(`/api/flight/${encodeURIComponent(attached)}/status`);
    hideError("flight-error");
    fpositions = fstatus.drones.flatMap(d => d.position_m); ftrails.push(fpositions);
    renderFlight(fstatus); dirty = true;
    if (window.__flight) window.__flight.polls++; else window.__flight = { polls: 1 };
    window.__flight.status = fstatus;
  } catch (e) { showError("flight-error", e.message); $("flight-status").textContent = `${attached}: no answer`; }
}

function renderFlight(s) {
  $("flight-status").innerHTML = `<b>${esc(attached)}</b> · ${s.rate_hz} Hz${s.realtime ? " (RT)" : ""} · plugin <b>${esc(s.plugin)}</b> gen ${s.plugin_generation}`;
  $("loop").innerHTML = `<div class="kv"><div>ticks</div><div>${s.ticks}</div><div>overruns</div><div>${s.overruns}</div>
    <div>lateness p50/p99/max</div><div>${s.lateness_us_p50.toFixed(0)} / ${s.lateness_us_p99.toFixed(0)} / ${s.lateness_us_max.toFixed(0)} µs</div>
    <div>tick p50/p99/max</div><div>${s.tick_us_p50.toFixed(0)} / ${s.tick_us_p99.toFixed(0)} / ${s.tick_us_max.toFixed(0)} µs</div><div>plugin faults</div><div>${s.faults}</div></div>`;
  const cmds = ["takeoff", "algorithm", "hover", "land", "emergency"];
  $("drones").innerHTML = `<tr><th>id</th><th>fleet</th><th>mode</th><th>bridge</th><th>battery</th><th>pose age</th><th>x / y / z m</th><th></th></tr>` +
    s.drones.map(d => `<tr data-id="${d.id}"><td>${d.id}</td><td>${esc(d.fleet)}</td><td><span class="pill ${d.lost ? "bad" : "ok"}">${esc(d.mode)}</span></td>
      <td>${d.bridge_flags.map(f => `<span class="pill">${esc(f)}</span>`).join("")}</td>
      <td>${d.battery_frac == null ? "–" : Math.round(d.battery_frac * 100) + " %"}</td><td>${d.pose_age_s == null ? "–" : d.pose_age_s.toFixed(3) + " s"}</td>
      <td>${d.position_m.map(v => v.toFixed(2)).join(" / ")}</td>
      <td>${cmds.map(c => `<button data-cmd="${c}" data-drone="${d.id}" class="${c === "emergency" ? "danger" : ""}">${c}</button>`).join(" ")}</td></tr>`).join("");
  $("fleets").innerHTML = `<tr><th>fleet</th><th>link</th><th>peer</th><th>sent</th><th>accepted</th><th>rejected</th><th>malformed</th><th>forged</th><th>replayed</th><th>stale</th></tr>` +
    s.fleets.map(f => `<tr><td>${esc(f.name)}</td><td>${esc(f.link)}</td><td><span class="pill ${f.peer === "alive" ? "ok" : "bad"}">${esc(f.peer)}</span></td><td>${f.sent}</td><td>${f.accepted}</td><td>${f.rejected}</td><td>${f.malformed}</td><td>${f.forged}</td><td>${f.replayed}</td><td>${f.stale}</td></tr>`).join("");
}

$("drones").addEventListener("click", ev => {
  const b = ev.target.closest("button[data-cmd]"); if (b) flightCommand(b.dataset.cmd, { ids: [+b.dataset.drone] }, `drone ${b.dataset.drone}`);
});
$("all-buttons").addEventListener("click", ev => {
  const b = ev.target.closest("button[data-cmd]"); if (b) flightCommand(b.dataset.cmd, "all", "all drones");
});

function confirmDialog(text) {
  return new Promise(resolve => {
    const d = $("confirm"); $("confirm-text").textContent = text; d.showModal();
    const done = v => { d.close(); $("confirm-yes").onclick = $("confirm-no").onclick = null; resolve(v); };
    $("confirm-yes").onclick = () => done(true); $("confirm-no").onclick = () => done(false);
  });
}

async function flightCommand(command, drones, who) {
  if (!attached) { showError("flight-error", "attach to a commander first"); return; }
  if (command === "emergency" && !(await confirmDialog(`Emergency: motors off now for ${who}? They will fall.`))) return;
  try { await api(`/api/flight/${encodeURIComponent(attached)}`, { op: "flight", command, drones }); hideError("flight-error"); poll(); }
  catch (e) { showError("flight-error", e.message); }
}

function parseParams(text) {
  return text.split(",").map(s => s.trim()).filter(Boolean).map(kv => {
    const [k, v] = kv.split("="); const n = Number(v);
    if (!k || v === undefined || !Number.isFinite(n)) throw new Error(`\`${kv}\`: expected name=number`);
    return [k.trim(), n];
  });
}
$("swap").addEventListener("click", async () => {
  try {
    const r = await api(`/api/flight/${encodeURIComponent(attached || "")}`, { op: "swap", plugin: $("swap-plugin").value.trim(), params: parseParams($("swap-params").value), handover: $("swap-handover").checked });
    $("flight-status").textContent = `swapped: generation ${r.result}`; hideError("flight-error");
  } catch (e) { showError("flight-error", e.message); }
});
$("set-params").addEventListener("click", async () => {
  try { await api(`/api/flight/${encodeURIComponent(attached || "")}`, { op: "set_params", params: parseParams($("swap-params").value) }); hideError("flight-error"); }
  catch (e) { showError("flight-error", e.message); }
});

init();
