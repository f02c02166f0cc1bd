// Tessera dashboard: polls the coordinator's /api/ once a second and draws what it says.
// No framework and no build step: the coordinator embeds this file as it is.
"use strict";

const POLL_MS = 1000;
const $ = (id) => document.getElementById(id);
const state = {
  jobs: [], workers: [], selected: null, exposure: 0, heatMode: "spp",
  imageKey: "", imageUrl: null, cancelArmedUntil: 0, tiles: [], points: [],
};

// ---- talking to the coordinator ------------------------------------------------------

function headers(extra) {
  const h = Object.assign({}, extra || {});
  const t = $("token").value.trim();
  if (t) h["Authorization"] = "Bearer " + t;
  return h;
}

async function api(path, opts) {
  const o = Object.assign({}, opts || {});
  o.headers = headers(o.headers);
  const r = await fetch(path, o);
  if (!r.ok) {
    let msg = r.status + " " + r.statusText;
    try { msg = (await r.json()).error || msg; } catch (e) { /* not JSON */ }
    const err = new Error(msg);
    err.status = r.status;
    throw err;
  }
  return r;
}
const getJson = async (path) => (await api(path)).json();
const post = (path, body) => api(path, {
  method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body || {}),
});

// ---- formatting ----------------------------------------------------------------------

function fmtSeconds(s) {
  if (s === null || s === undefined) return "–";
  if (s < 60) return s.toFixed(s < 10 ? 1 : 0) + " s";
  if (s < 3600) return Math.floor(s / 60) + " min " + Math.round(s % 60) + " s";
  return Math.floor(s / 3600) + " h " + Math.round((s % 3600) / 60) + " min";
}
const fmtErr = (e) => (e === null || e === undefined) ? "–" : e.toExponential(2);
// Target-error jobs: every tile has spp_reached, the worst ones up to spp_max_reached.
const fmtSpp = (j) => j.target_error && j.spp_max_reached > j.spp_reached
  ? j.spp_reached + "–" + j.spp_max_reached + "/" + j.spp : j.spp_reached + "/" + j.spp;
const fmtRate = (j) => j.spp_per_second === null ? "–" :
  j.units_per_second.toFixed(1) + " u/s, " + j.spp_per_second.toFixed(1) + " spp/s";

function cell(tr, text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

// ---- job list ------------------------------------------------------------------------

function renderJobs() {
  const tbody = $("jobs").querySelector("tbody");
  const focusedId = document.activeElement && document.activeElement.dataset
    ? document.activeElement.dataset.job : null;
  tbody.textContent = "";
  for (const j of state.jobs) {
    const tr = document.createElement("tr");
    tr.dataset.job = j.id;
    tr.tabIndex = 0;
    tr.setAttribute("aria-selected", String(j.id === state.selected));
    cell(tr, j.name + " (" + j.id + ")");
    cell(tr, j.state, "st-" + j.state);
    cell(tr, String(j.priority));
    const p = cell(tr, "");
    const bar = document.createElement("span");
    bar.className = "bar";
    const fill = document.createElement("i");
    fill.style.width = (100 * j.progress).toFixed(1) + "%";
    bar.appendChild(fill);
    p.appendChild(bar);
    p.appendChild(document.createTextNode(j.units_done + "/" + j.units_total));
    cell(tr, fmtSpp(j));
    cell(tr, fmtRate(j));
    cell(tr, j.state === "running" ? fmtSeconds(j.eta_seconds) : "–");
    cell(tr, fmtErr(j.error_estimate) + (j.target_error ? " → " + fmtErr(j.target_error) : ""));
    cell(tr, String(j.invalid_samples));
    tr.addEventListener("click", () => select(j.id));
    tr.addEventListener("keydown", (e) => { if (e.key === "Enter") select(j.id); });
    tbody.appendChild(tr);
    if (j.id === focusedId) tr.focus();
  }
  $("no-jobs").hidden = state.jobs.length > 0;
}

function select(id) {
  if (state.selected !== id) {
    state.selected = id;
    state.imageKey = "";
    state.tiles = [];
    state.points = [];
    disarmCancel();
    $("action-msg").textContent = "";
  }
  renderJobs();
  renderJob();
  refreshSelected();
}

function moveSelection(step) {
  if (!state.jobs.length) return;
  let i = state.jobs.findIndex((j) => j.id === state.selected);
  i = i < 0 ? 0 : Math.min(state.jobs.length - 1, Math.max(0, i + step));
  select(state.jobs[i].id);
  const row = $("jobs").querySelector('tr[data-job="' + CSS.escape(state.jobs[i].id) + '"]');
  if (row) row.focus();
}

// ---- one job -------------------------------------------------------------------------

const selectedJob = () => state.jobs.find((j) => j.id === state.selected);

function renderJob() {
  const j = selectedJob();
  $("job").hidden = !j;
  if (!j) return;
  $("job-h").textContent = "Job " + j.name + " (" + j.id + ")";
  const terminal = ["done", "failed", "cancelled"].includes(j.state);
  $("cancel").disabled = terminal;
  for (const b of ["prio-down", "prio-up", "prio-set", "prio"]) $(b).disabled = terminal;
  if (document.activeElement !== $("prio")) $("prio").value = j.priority;
  const facts = [
    ["state", j.state], ["size", j.width + "×" + j.height], ["spp", fmtSpp(j)],
    ["passes", j.passes_done + " / " + j.passes], ["tiles", j.tiles],
    ["units", j.units_done + " / " + j.units_total + " (" + j.units_leased + " leased)"],
    ["rate", fmtRate(j)], ["render time", fmtSeconds(j.render_seconds)],
    ["ETA", j.state === "running" ? fmtSeconds(j.eta_seconds) : "–"],
    ["est. relMSE", fmtErr(j.error_estimate)],
    ["target relMSE", j.target_error ? fmtErr(j.target_error) : "– (fixed spp)"],
    ["invalid samples", j.invalid_samples],
    ["duplicates dropped", j.duplicates_dropped], ["failed attempts", j.failed_attempts],
    ["integrator", j.integrator || "–"],
  ];
  if (j.error) facts.push(["error", j.error]);
  if (j.storage_error) facts.push(["storage", "FAILING, no units handed out: " + j.storage_error]);
  const dl = $("job-facts");
  dl.textContent = "";
  for (const [k, v] of facts) {
    const d = document.createElement("div");
    const dt = document.createElement("dt");
    dt.textContent = k;
    const dd = document.createElement("dd");
    dd.textContent = String(v);
    d.append(dt, dd);
    dl.appendChild(d);
  }
}

async function refreshImage(j) {
  // A new image only when something new was merged or the exposure moved.
  const key = j.id + "|" + j.units_done + "|" + j.state + "|" + state.exposure;
  if (key === state.imageKey) return;
  const r = await api("/api/jobs/" + encodeURIComponent(j.id) + "/image.png?exposure=" +
    state.exposure);
  const blob = await r.blob();
  if (state.selected !== j.id) return;
  const url = URL.createObjectURL(blob);
  const img = $("preview");
  // Small renders are enlarged (pixelated), large ones shrunk, to one comfortable size.
  const scale = Math.min(512 / j.width, 384 / j.height);
  img.style.width = Math.round(j.width * scale) + "px";
  await new Promise((ok) => { img.onload = ok; img.onerror = ok; img.src = url; });
  if (state.imageUrl) URL.revokeObjectURL(state.imageUrl);
  state.imageUrl = url;
  state.imageKey = key;
  img.dataset.units = String(j.units_done);
  img.dataset.spp = r.headers.get("X-Tessera-Spp") || "";
  img.dataset.loads = String(Number(img.dataset.loads || 0) + 1);
  $("preview-info").textContent = img.dataset.spp + " spp, " + j.units_done + " units merged";
}

async function refreshSelected() {
  const j = selectedJob();
  if (!j) return;
  const id = encodeURIComponent(j.id);
  const [tiles, conv] = await Promise.all([
    getJson("/api/jobs/" + id + "/tiles"), getJson("/api/jobs/" + id + "/convergence"),
  ]);
  if (state.selected !== j.id) return;
  state.tiles = tiles.tiles;
  state.points = conv.points;
  drawHeat(j);
  drawConvergence();
  await refreshImage(j);
}

// A perceptually ordered ramp (dark blue → green → yellow), linear between stops.
const RAMP = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
function ramp(t) {
  t = Math.min(1, Math.max(0, t)) * (RAMP.length - 1);
  const i = Math.min(RAMP.length - 2, Math.floor(t)), f = t - i;
  const c = RAMP[i].map((a, k) => Math.round(a + f * (RAMP[i + 1][k] - a)));
  return "rgb(" + c.join(",") + ")";
}

function drawHeat(j) {
  const cv = $("heat"), ctx = cv.getContext("2d");
  const scale = Math.min(320 / j.width, 320 / j.height);
  cv.width = Math.max(1, Math.round(j.width * scale));
  cv.height = Math.max(1, Math.round(j.height * scale));
  ctx.fillStyle = "#222";
  ctx.fillRect(0, 0, cv.width, cv.height);
  const mode = state.heatMode;
  const vals = state.tiles.map((t) => t[mode]).filter((v) => v !== null && v > 0);
  let lo = Math.min(...vals), hi = Math.max(...vals);
  // Errors span decades: colour them by log; samples linearly from zero.
  const f = mode === "rel_mse" ? Math.log10 : (v) => v;
  if (mode === "spp") lo = 0;
  for (const t of state.tiles) {
    const v = t[mode];
    if (v === null || !vals.length) continue;
    const u = hi > lo ? (f(Math.max(v, mode === "spp" ? 0 : lo)) - f(lo)) / (f(hi) - f(lo)) : 1;
    ctx.fillStyle = ramp(u);
    ctx.fillRect(t.x0 * scale, t.y0 * scale, (t.x1 - t.x0) * scale, (t.y1 - t.y0) * scale);
  }
  ctx.strokeStyle = "rgba(255,255,255,0.25)";
  for (const t of state.tiles)
    ctx.strokeRect(t.x0 * scale + 0.5, t.y0 * scale + 0.5, (t.x1 - t.x0) * scale - 1,
      (t.y1 - t.y0) * scale - 1);
  const name = mode === "spp" ? "spp" : "relMSE";
  $("heat-legend").textContent = vals.length
    ? name + " " + (mode === "spp" ? lo : lo.toExponential(1)) + " … " +
      (mode === "spp" ? hi : hi.toExponential(1))
    : (mode === "spp" ? "no samples yet" : "error known after two passes of a tile");
}

function drawConvergence() {
  const cv = $("conv"), ctx = cv.getContext("2d");
  const W = cv.width, H = cv.height, L = 54, R = 10, T = 10, B = 30;
  ctx.clearRect(0, 0, W, H);
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#667";
  const pts = state.points.filter((p) => p.seconds > 0 && p.error_estimate > 0);
  if (pts.length < 1) {
    ctx.fillText("no error estimate yet (needs two passes)", L, H / 2);
    return;
  }
  const lx = pts.map((p) => Math.log10(p.seconds)), ly = pts.map((p) => Math.log10(p.error_estimate));
  let x0 = Math.floor(Math.min(...lx)), x1 = Math.ceil(Math.max(...lx));
  let y0 = Math.floor(Math.min(...ly)), y1 = Math.ceil(Math.max(...ly));
  if (x1 === x0) x1 += 1;
  if (y1 === y0) y0 -= 1;
  const X = (v) => L + (v - x0) / (x1 - x0) * (W - L - R);
  const Y = (v) => T + (y1 - v) / (y1 - y0) * (H - T - B);
  ctx.strokeStyle = "#d8dbe2";
  ctx.lineWidth = 1;
  ctx.textAlign = "center";
  for (let d = x0; d <= x1; ++d) {
    ctx.beginPath(); ctx.moveTo(X(d), T); ctx.lineTo(X(d), H - B); ctx.stroke();
    ctx.fillText(d >= 0 ? String(10 ** d) : (10 ** d).toPrecision(1), X(d), H - B + 13);
  }
  ctx.fillText("seconds", (L + W - R) / 2, H - 3);
  ctx.textAlign = "right";
  for (let d = y0; d <= y1; ++d) {
    ctx.beginPath(); ctx.moveTo(L, Y(d)); ctx.lineTo(W - R, Y(d)); ctx.stroke();
    ctx.fillText("1e" + d, L - 4, Y(d) + 4);
  }
  // Monte Carlo error falls as 1/t at a constant rate: the dashed line from the first point.
  ctx.save();
  ctx.beginPath();
  ctx.rect(L, T, W - L - R, H - T - B);
  ctx.clip();
  ctx.setLineDash([4, 4]);
  ctx.strokeStyle = "#999";
  ctx.beginPath();
  ctx.moveTo(X(lx[0]), Y(ly[0]));
  ctx.lineTo(X(x1), Y(ly[0] - (x1 - lx[0])));
  ctx.stroke();
  ctx.restore();
  ctx.strokeStyle = "#2a62c9";
  ctx.fillStyle = "#2a62c9";
  ctx.lineWidth = 2;
  ctx.beginPath();
  pts.forEach((p, i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, X(lx[i]), Y(ly[i])));
  ctx.stroke();
  for (let i = 0; i < pts.length; ++i) ctx.fillRect(X(lx[i]) - 2, Y(ly[i]) - 2, 4, 4);
}

// ---- actions -------------------------------------------------------------------------

function disarmCancel() {
  state.cancelArmedUntil = 0;
  $("cancel").classList.remove("armed");
  $("cancel").textContent = "Cancel job";
}

async function cancelPressed() {
  const j = selectedJob();
  if (!j) return;
  // Two presses, no modal dialog: the second within 4 s confirms.
  if (Date.now() > state.cancelArmedUntil) {
    state.cancelArmedUntil = Date.now() + 4000;
    $("cancel").classList.add("armed");
    $("cancel").textContent = "Press again to cancel";
    setTimeout(() => { if (Date.now() > state.cancelArmedUntil) disarmCancel(); }, 4100);
    return;
  }
  disarmCancel();
  await act(async () => {
    const r = await (await post("/api/jobs/" + encodeURIComponent(j.id) + "/cancel")).json();
    return "job " + r.id + " is " + r.state;
  });
}

async function setPriority(p) {
  const j = selectedJob();
  if (!j || !Number.isInteger(p)) return;
  await act(async () => {
    const r = await (await post("/api/jobs/" + encodeURIComponent(j.id) + "/priority",
      {priority: p})).json();
    return "priority of " + r.id + " is now " + r.priority;
  });
}

async function act(fn) {
  try {
    $("action-msg").textContent = await fn();
  } catch (e) {
    $("action-msg").textContent = "refused: " + e.message;
  }
  await poll(false);
}

function setExposure(v) {
  state.exposure = Math.max(-8, Math.min(8, v));
  $("exposure").value = state.exposure;
  $("exposure-val").textContent = (state.exposure >= 0 ? "+" : "") + state.exposure.toFixed(1) + " EV";
  const j = selectedJob();
  if (j) refreshImage(j).catch(showError);
}

// ---- the loop ------------------------------------------------------------------------

function showError(e) {
  $("status").textContent = e.status === 401 || e.status === 403
    ? "access refused: " + e.message + " (enter the client token above)"
    : "cannot reach the coordinator: " + e.message;
  $("status").className = "st-failed";
}

let timer = null;
async function poll(reschedule = true) {
  try {
    const [jobs, workers] = await Promise.all([getJson("/api/jobs"), getJson("/api/workers")]);
    state.jobs = jobs.jobs;
    state.workers = workers.workers;
    if (!state.selected && state.jobs.length) {
      // Start on the newest job that is still running, else the newest.
      const live = state.jobs.filter((j) => j.state === "running" || j.state === "queued");
      state.selected = (live.length ? live[live.length - 1] : state.jobs[state.jobs.length - 1]).id;
    }
    renderJobs();
    renderJob();
    renderWorkers();
    await refreshSelected();
    const stalled = state.jobs.find((j) => j.storage_error);
    $("status").textContent = stalled
      ? "the coordinator cannot write its state folder: " + stalled.storage_error
      : "updated " + new Date().toLocaleTimeString();
    $("status").className = stalled ? "st-failed" : "muted";
    // When the page first shows real data: the load time that matters to a user.
    if (!performance.getEntriesByName("tessera:first-data").length)
      performance.mark("tessera:first-data");
  } catch (e) {
    showError(e);
  }
  if (reschedule) timer = setTimeout(poll, POLL_MS);
}

function renderWorkers() {
  const tbody = $("workers").querySelector("tbody");
  tbody.textContent = "";
  for (const w of state.workers) {
    const tr = document.createElement("tr");
    cell(tr, w.name);
    cell(tr, w.state, "st-" + w.state);
    cell(tr, String(w.threads));
    cell(tr, String(w.leases));
    cell(tr, String(w.units_done));
    cell(tr, String(w.units_failed));
    cell(tr, fmtSeconds(w.seconds_since_heartbeat) + " ago");
    cell(tr, w.blocklisted_jobs.length ? w.blocklisted_jobs.join(", ") : "–");
    tbody.appendChild(tr);
  }
  $("no-workers").hidden = state.workers.length > 0;
}

function onKey(e) {
  const t = e.target;
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  if (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA")) return;
  const j = selectedJob();
  switch (e.key) {
    case "j": case "ArrowDown": moveSelection(1); break;
    case "k": case "ArrowUp": moveSelection(-1); break;
    case "c": cancelPressed(); break;
    case "+": case "=": if (j) setPriority(j.priority + 1); break;
    case "-": if (j) setPriority(j.priority - 1); break;
    case "]": setExposure(state.exposure + 0.5); break;
    case "[": setExposure(state.exposure - 0.5); break;
    case "0": setExposure(0); break;
    case "h":
      state.heatMode = state.heatMode === "spp" ? "rel_mse" : "spp";
      $("heat-mode").value = state.heatMode;
      if (j) drawHeat(j);
      break;
    case "?": toggleHelp(); break;
    default: return;
  }
  e.preventDefault();
}

function toggleHelp() {
  const h = $("help");
  h.hidden = !h.hidden;
  $("help-toggle").setAttribute("aria-expanded", String(!h.hidden));
}

function init() {
  $("token").value = sessionStorage.getItem("tessera-token") || "";
  $("token").addEventListener("change", () => {
    sessionStorage.setItem("tessera-token", $("token").value.trim());
    poll(false);
  });
  $("cancel").addEventListener("click", cancelPressed);
  $("prio-up").addEventListener("click", () => { const j = selectedJob(); if (j) setPriority(j.priority + 1); });
  $("prio-down").addEventListener("click", () => { const j = selectedJob(); if (j) setPriority(j.priority - 1); });
  $("prio-set").addEventListener("click", () => setPriority(Number($("prio").value)));
  $("prio").addEventListener("keydown", (e) => { if (e.key === "Enter") setPriority(Number($("prio").value)); });
  $("exposure").addEventListener("input", () => setExposure(Number($("exposure").value)));
  $("heat-mode").addEventListener("change", () => {
    state.heatMode = $("heat-mode").value;
    const j = selectedJob();
    if (j) drawHeat(j);
  });
  $("help-toggle").addEventListener("click", toggleHelp);
  document.addEventListener("keydown", onKey);
  poll();
}

init();
