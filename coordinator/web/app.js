// Tessera dashboard: polls the coordinator's /api/ once a second and draws what it says.
// No framework and no build step: the coordinator embeds this file as it is (plots.js draws
// the heat map and the convergence plot).
"use strict";

const POLL_MS = 1000;
const UNITS_SHOWN = 200;
const $ = (id) => document.getElementById(id);
const state = {
  jobs: [], workers: [], selected: null, exposure: 0, heatMode: "spp",
  imageKey: "", imageUrl: null, armed: {}, tiles: [], points: [], units: [], unitsTotal: 0,
};
const TERMINAL = ["done", "failed", "cancelled"];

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
const post = async (path, body) => (await api(path, {
  method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body || {}),
})).json();
const jobPath = (id, rest) => "/api/jobs/" + encodeURIComponent(id) + (rest || "");

// ---- formatting ----------------------------------------------------------------------

function fmtSeconds(s) {
  if (s === null || s === undefined) return "–";
  if (s < 60) return s.toFixed(s < 10 ? 1 : 0) + " s";
  if (s < 3600) return Math.floor(s / 60) + " min " + Math.round(s % 60) + " s";
  if (s < 86400) return Math.floor(s / 3600) + " h " + Math.round((s % 3600) / 60) + " min";
  return Math.floor(s / 86400) + " d " + Math.round((s % 86400) / 3600) + " h";
}
const age = (unix) => unix ? fmtSeconds(Math.max(0, Date.now() / 1000 - unix)) + " ago" : "–";
const when = (unix) => unix ? new Date(unix * 1000).toLocaleString() : "–";
const fmtErr = (e) => (e === null || e === undefined) ? "–" : e.toExponential(2);
// A job's estimate is never shown without whether it can be trusted (estimate_note says why
// not: docs/convergence.md).
const fmtEstimate = (j) => j.error_estimate === null ? "–"
  : fmtErr(j.error_estimate) + (j.estimate_reliable ? " (reliable)" : " (not reliable)");
const estimateWhy = (j) => j.estimate_reliable ? "the estimate can be trusted"
  : "not reliable: " + (j.estimate_note || "not known");
// Target-error jobs: every tile has spp_reached, the worst ones up to spp_max_reached.
const fmtSpp = (j) => j.target_error && j.spp_max_reached > j.spp_reached
  ? j.spp_reached + "–" + j.spp_max_reached + "/" + j.spp : j.spp_reached + "/" + j.spp;
const fmtRate = (j) => j.units_per_second === null ? "–" :
  j.units_per_second.toFixed(1) + " u/s, " + j.spp_per_second.toFixed(1) + " spp/s";
// A target-error job's units are its spp cap: it usually ends long before they run out.
const fmtUnits = (j) => j.target_error
  ? j.units_done + " units" + (j.state === "done" ? "" : " (≤ " + j.units_total + ")")
  : j.units_done + "/" + j.units_total;
const fmtEta = (j) => j.state === "running" ? fmtSeconds(j.eta_seconds) : "–";

function cell(tr, text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

function button(label, onClick, cls) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = label;
  if (cls) b.className = cls;
  b.addEventListener("click", onClick);
  return b;
}

// ---- job list ------------------------------------------------------------------------

function visibleJobs() {
  const st = $("filter-state").value, name = $("filter-name").value.trim().toLowerCase();
  return state.jobs.filter((j) =>
    (!st || (st === "active" ? !TERMINAL.includes(j.state) : j.state === st)) &&
    (!name || j.name.toLowerCase().includes(name) || j.id.toLowerCase().includes(name)));
}

function renderJobs() {
  const tbody = $("jobs").querySelector("tbody");
  const focusedId = document.activeElement && document.activeElement.dataset
    ? document.activeElement.dataset.job : null;
  tbody.textContent = "";
  const shown = visibleJobs();
  for (const j of shown) {
    const tr = document.createElement("tr");
    tr.dataset.job = j.id;
    tr.tabIndex = 0;
    tr.setAttribute("aria-selected", String(j.id === state.selected));
    cell(tr, j.name + " (" + j.id + ")");
    cell(tr, j.state, "st-" + j.state);
    cell(tr, String(j.priority));
    cell(tr, age(j.submitted_unix)).title = when(j.submitted_unix);
    const p = cell(tr, "");
    const bar = document.createElement("span");
    bar.className = "bar";
    const fill = document.createElement("i");
    fill.style.width = (100 * j.progress).toFixed(1) + "%";
    bar.appendChild(fill);
    p.appendChild(bar);
    p.appendChild(document.createTextNode(fmtUnits(j)));
    cell(tr, fmtSpp(j));
    cell(tr, fmtRate(j));
    cell(tr, fmtEta(j));
    const est = cell(tr, fmtEstimate(j) + (j.target_error ? " → " + fmtErr(j.target_error) : ""));
    est.title = estimateWhy(j);
    if (j.error_estimate !== null && !j.estimate_reliable) est.classList.add("unreliable");
    cell(tr, String(j.invalid_samples));
    cell(tr, j.owner || "–");
    tr.addEventListener("click", () => select(j.id));
    tr.addEventListener("keydown", (e) => { if (e.key === "Enter") select(j.id); });
    tbody.appendChild(tr);
    if (j.id === focusedId) tr.focus();
  }
  $("no-jobs").hidden = state.jobs.length > 0;
  $("jobs-count").textContent = shown.length === state.jobs.length ? state.jobs.length + " jobs"
    : shown.length + " of " + state.jobs.length + " jobs shown";
}

function select(id) {
  if (state.selected !== id) {
    state.selected = id;
    state.imageKey = "";
    state.tiles = [];
    state.points = [];
    state.units = [];
    state.unitsTotal = 0;
    disarmAll();
    $("action-msg").textContent = "";
    $("job-error").classList.remove("open");
    // The address bar links to the job.
    if (id && location.hash !== "#job=" + encodeURIComponent(id))
      history.replaceState(null, "", "#job=" + encodeURIComponent(id));
  }
  renderJobs();
  renderJob();
  refreshSelected().catch(showError);
}

function moveSelection(step) {
  const jobs = visibleJobs();
  if (!jobs.length) return;
  let i = jobs.findIndex((j) => j.id === state.selected);
  i = i < 0 ? 0 : Math.min(jobs.length - 1, Math.max(0, i + step));
  select(jobs[i].id);
  const row = $("jobs").querySelector('tr[data-job="' + CSS.escape(jobs[i].id) + '"]');
  if (row) row.focus();
}

const jobFromHash = () => {
  const m = /^#job=(.+)$/.exec(location.hash);
  return m ? decodeURIComponent(m[1]) : null;
};

// ---- one job -------------------------------------------------------------------------

const selectedJob = () => state.jobs.find((j) => j.id === state.selected);

function renderJob() {
  const j = selectedJob();
  $("job").hidden = !j;
  if (!j) return;
  $("job-title").textContent = "Job " + j.name + " (" + j.id + ")";
  $("job-link").href = "#job=" + encodeURIComponent(j.id);
  const terminal = TERMINAL.includes(j.state);
  $("cancel").disabled = terminal;
  $("retry").disabled = !(j.state === "failed" || j.state === "cancelled");
  // One button: Pause while it renders, Resume once paused.
  $("pause").disabled = terminal;
  $("pause").textContent = j.state === "paused" ? "Resume job" : "Pause job";
  $("extend").disabled = !(j.state === "queued" || j.state === "running" || j.state === "paused" || j.state === "done");
  $("download-exr").disabled = j.units_done === 0 && j.state !== "done";
  for (const b of ["prio-down", "prio-up", "prio-set", "prio"]) $(b).disabled = terminal;
  if (document.activeElement !== $("prio")) $("prio").value = j.priority;
  const facts = [
    ["state", j.state], ["size", j.width + "×" + j.height], ["spp", fmtSpp(j)],
    ["passes", j.passes_done + " / " + j.passes], ["tiles", j.tiles],
    ["units", fmtUnits(j) + " (" + j.units_leased + " leased)"],
    ["rate", fmtRate(j)], ["render time", fmtSeconds(j.render_seconds)], ["ETA", fmtEta(j)],
    ["submitted", age(j.submitted_unix)], ["started", when(j.started_unix)],
    ["finished", when(j.finished_unix)],
    ["est. relMSE", j.error_estimate === null ? "– (" + estimateWhy(j) + ")"
      : fmtErr(j.error_estimate) + " (" + (j.estimate_reliable ? "reliable" : estimateWhy(j)) + ")"],
    ["target relMSE", j.target_error ? fmtErr(j.target_error) : "– (fixed spp)"],
    ["invalid samples", j.invalid_samples],
    ["duplicates dropped", j.duplicates_dropped], ["failed attempts", j.failed_attempts],
    ["integrator", j.integrator || "–"],
  ];
  if (j.storage_error) facts.push(["storage", "FAILING, no units handed out: " + j.storage_error]);
  if (j.require_tags.length)
    facts.push(["requires tags", j.require_tags.join(", ") + (j.waiting_reason ? ": " + j.waiting_reason : "")]);
  const dl = $("job-facts");
  dl.textContent = "";
  for (const [k, v] of facts) {
    const d = document.createElement("div");
    const dt = document.createElement("dt");
    dt.textContent = k;
    const dd = document.createElement("dd");
    dd.textContent = String(v);
    if (k === "submitted") dd.title = when(j.submitted_unix);
    d.append(dt, dd);
    dl.appendChild(d);
  }
  // One line, cut with an ellipsis; a click shows all of it.
  const err = $("job-error");
  err.hidden = !j.error;
  err.textContent = j.error ? "error: " + j.error : "";
}

async function refreshImage(j) {
  // A new image only when something new was merged or the exposure moved.
  const key = j.id + "|" + j.units_done + "|" + j.state + "|" + state.exposure;
  if (key === state.imageKey) return;
  const img = $("preview");
  if (j.units_done === 0) {
    // Nothing merged (queued, or failed before any unit): there is no image to ask for.
    img.hidden = true;
    img.removeAttribute("src");
    state.imageKey = key;
    $("preview-info").textContent = "no image yet: no unit merged";
    return;
  }
  const r = await api(jobPath(j.id, "/image.png?exposure=" + state.exposure));
  const blob = await r.blob();
  if (state.selected !== j.id) return;
  const url = URL.createObjectURL(blob);
  img.hidden = false;
  // Small renders are enlarged (pixelated), large ones shrunk, to one comfortable size.
  const scale = Math.min(400 / j.width, 300 / j.height);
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
  const failed = $("units-failed").checked ? "&failed=1" : "";
  const [tiles, conv, units] = await Promise.all([
    getJson(jobPath(j.id, "/tiles")), getJson(jobPath(j.id, "/convergence")),
    getJson(jobPath(j.id, "/units?limit=" + UNITS_SHOWN + failed)),
  ]);
  if (state.selected !== j.id) return;
  state.tiles = tiles.tiles;
  state.points = conv.points;
  state.units = units.units;
  state.unitsTotal = units.total;
  drawHeat($("heat"), $("heat-bar"), $("heat-legend"), j, state.tiles, state.heatMode);
  drawConvergence($("conv"), state.points, j.target_error);
  $("conv-target").hidden = !(j.target_error > 0);
  renderUnits();
  await refreshImage(j);
}

function renderUnits() {
  const tbody = $("units").querySelector("tbody");
  tbody.textContent = "";
  for (const u of state.units) {
    const tr = document.createElement("tr");
    tr.dataset.unit = String(u.unit);
    cell(tr, String(u.unit));
    cell(tr, String(u.tile));
    cell(tr, String(u.pass));
    cell(tr, "[" + u.sample_begin + ", " + u.sample_end + ")");
    cell(tr, u.state, "st-" + u.state);
    cell(tr, String(u.attempts), u.attempts ? "st-failed" : "");
    cell(tr, u.worker || "–");
    cell(tr, u.render_seconds === null ? "–" : u.render_seconds.toFixed(2));
    const last = u.failures.length ? u.failures[u.failures.length - 1] : null;
    const td = cell(tr, last ? (u.failures.length > 1 ? u.failures.length + "×, last: " : "") +
      (last.worker ? last.worker + ": " : "") + last.error : "–", last ? "clip" : "");
    if (last) td.title = u.failures.map((a) => when(a.time_unix) + " " + (a.worker || "") +
      ": " + a.error).join("\n");
    if (typeof linkUnitLog === "function") linkUnitLog(tr, state.selected, u);  // unitlog.js
    tbody.appendChild(tr);
  }
  $("units-count").textContent = state.units.length < state.unitsTotal
    ? "(" + state.units.length + " of " + state.unitsTotal + " shown)"
    : "(" + state.unitsTotal + ")";
}

// ---- actions -------------------------------------------------------------------------

const LABELS = {cancel: "Cancel job", delete: "Delete job"};

function disarmAll() {
  for (const k of Object.keys(LABELS)) {
    state.armed[k] = 0;
    $(k).classList.remove("armed");
    $(k).textContent = LABELS[k];
  }
}

// Destructive actions take two presses, no modal dialog: the second within 4 s confirms.
function armed(kind) {
  if (Date.now() <= (state.armed[kind] || 0)) {
    disarmAll();
    return true;
  }
  disarmAll();
  state.armed[kind] = Date.now() + 4000;
  $(kind).classList.add("armed");
  $(kind).textContent = "Press again to " + kind;
  setTimeout(() => { if (Date.now() > (state.armed[kind] || 0)) disarmAll(); }, 4100);
  return false;
}

async function cancelPressed() {
  const j = selectedJob();
  if (!j || !armed("cancel")) return;
  await act(async () => {
    const r = await post(jobPath(j.id, "/cancel"));
    return "job " + r.id + " is " + r.state;
  });
}

async function deletePressed() {
  const j = selectedJob();
  if (!j || !armed("delete")) return;
  await act(async () => {
    const r = await post(jobPath(j.id, "/delete"));
    state.selected = null;
    history.replaceState(null, "", "#");
    return "job " + r.id + " (" + r.state + ") deleted";
  });
}

async function retryPressed() {
  const j = selectedJob();
  if (!j || !(j.state === "failed" || j.state === "cancelled")) return;
  await act(async () => {
    const r = await post(jobPath(j.id, "/retry"));
    return "job " + r.id + " is " + r.state + " again: it starts over";
  });
}

async function pausePressed() {
  const j = selectedJob();
  if (!j || TERMINAL.includes(j.state)) return;
  const resume = j.state === "paused";
  await act(async () => {
    const r = await post(jobPath(j.id, resume ? "/resume" : "/pause"));
    return "job " + r.id + " is " + r.state + (resume ? "" : ": no more units are handed out, those out are merged");
  });
}

async function extendPressed() {
  const j = selectedJob();
  if (!j) return;
  const spp = Number($("extend-spp").value);
  if (!Number.isInteger(spp) || spp <= j.spp) {
    $("action-msg").textContent = "the new spp must be a whole number above the job's " + j.spp;
    return;
  }
  await act(async () => {
    const r = await post(jobPath(j.id, "/extend"), {spp});
    return "job " + r.id + " is " + r.state + ": extended to " + r.spp + " spp";
  });
}

async function downloadExr() {
  const j = selectedJob();
  if (!j) return;
  await act(async () => {
    const r = await api(jobPath(j.id, "/image.exr"));
    const blob = await r.blob();
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = (r.headers.get("Content-Disposition") || "").match(/filename="([^"]+)"/)?.[1]
      || j.id + ".exr";
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
    return "downloaded " + a.download + " (" + blob.size + " bytes, " +
      (r.headers.get("X-Tessera-Spp") || "?") + " spp)";
  });
}

async function setPriority(p) {
  const j = selectedJob();
  if (!j || !Number.isInteger(p)) return;
  await act(async () => {
    const r = await post(jobPath(j.id, "/priority"), {priority: p});
    return "priority of " + r.id + " is now " + r.priority;
  });
}

async function act(fn, where) {
  const out = $(where || "action-msg");
  try {
    out.textContent = await fn();
  } catch (e) {
    out.textContent = "refused: " + e.message;
  }
  await poll(false);
}

function workerAction(w, what) {
  const path = "/api/workers/" + encodeURIComponent(w.id);
  return act(async () => {
    if (what === "clear-blocklist") {
      const r = await post(path + "/clear-blocklist");
      return w.name + " may take units of " + (r.jobs.join(", ") || "every job") + " again";
    }
    const r = await post(path + "/mode", {mode: what});
    return w.name + " is " + r.workers.map((x) => x.state).join(", ");
  }, "worker-msg");
}

function setExposure(v) {
  state.exposure = Math.max(-8, Math.min(8, v));
  $("exposure").value = state.exposure;
  $("exposure-val").textContent = (state.exposure >= 0 ? "+" : "") + state.exposure.toFixed(1) + " EV";
  const j = selectedJob();
  if (j) refreshImage(j).catch(showError);
}

// ---- workers -------------------------------------------------------------------------

function renderWorkers() {
  const tbody = $("workers").querySelector("tbody");
  tbody.textContent = "";
  for (const w of state.workers) {
    const tr = document.createElement("tr");
    tr.dataset.worker = w.id;
    cell(tr, w.name).title = w.id + ", version " + w.version;
    cell(tr, w.state, "st-" + w.state);
    const on = cell(tr, w.jobs.length ? "" : "–");
    for (const id of w.jobs) {
      const job = state.jobs.find((j) => j.id === id);
      const a = document.createElement("a");
      a.href = "#job=" + encodeURIComponent(id);
      a.textContent = job ? job.name + " (" + id + ")" : id;
      on.appendChild(a);
    }
    cell(tr, String(w.threads));
    cell(tr, String(w.units_done));
    cell(tr, String(w.units_failed));
    cell(tr, w.seconds_since_heartbeat === null ? "–" : fmtSeconds(w.seconds_since_heartbeat) + " ago");
    cell(tr, w.blocklisted_jobs.length ? w.blocklisted_jobs.join(", ") : "–");
    cell(tr, [w.host || "–", w.cores && w.cores + " cores", w.load !== null && "load " + w.load.toFixed(2),
      w.tags.length && "tags " + w.tags.join(",")].filter(Boolean).join(", "))
      .title = [w.cpu_model, w.isa, w.version].filter(Boolean).join(" · ");
    const ctl = cell(tr, "");
    if (w.state !== "stopped" && w.state !== "offline") {
      if (w.mode === "active") {
        ctl.appendChild(button("Drain", () => workerAction(w, "drain")));
        ctl.appendChild(button("Disable", () => workerAction(w, "disabled")));
      } else {
        ctl.appendChild(button("Enable", () => workerAction(w, "active")));
      }
    }
    if (w.blocklisted_jobs.length)
      ctl.appendChild(button("Clear blocklist", () => workerAction(w, "clear-blocklist")));
    tbody.appendChild(tr);
  }
  $("no-workers").hidden = state.workers.length > 0;
}

// ---- the loop ------------------------------------------------------------------------

function showError(e) {
  $("status").textContent = e.status === 401 || e.status === 403
    ? "access refused: " + e.message + " (enter the client token above)"
    : e.status ? "the coordinator refused a request: " + e.message
    : "cannot reach the coordinator: " + e.message;
  $("status").className = "st-failed";
}

let timer = null;
async function poll(reschedule = true) {
  try {
    const [jobs, workers] = await Promise.all([getJson("/api/jobs"), getJson("/api/workers")]);
    state.jobs = jobs.jobs;
    state.workers = workers.workers;
    const linked = jobFromHash();
    if (linked && state.jobs.some((j) => j.id === linked)) state.selected = linked;
    if (state.selected && !state.jobs.some((j) => j.id === state.selected)) state.selected = null;
    if (!state.selected && state.jobs.length) {
      // Start on the newest job that is still running, else the newest.
      const live = state.jobs.filter((j) => !TERMINAL.includes(j.state));
      state.selected = (live.length ? live[live.length - 1] : state.jobs[state.jobs.length - 1]).id;
      history.replaceState(null, "", "#job=" + encodeURIComponent(state.selected));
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

function onKey(e) {
  const t = e.target;
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  if (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA")) return;
  const j = selectedJob();
  switch (e.key) {
    case "j": case "ArrowDown": moveSelection(1); break;
    case "k": case "ArrowUp": moveSelection(-1); break;
    case "c": cancelPressed(); break;
    case "r": retryPressed(); break;
    case "Delete": deletePressed(); break;
    case "+": case "=": if (j) setPriority(j.priority + 1); break;
    case "-": if (j) setPriority(j.priority - 1); break;
    case "]": setExposure(state.exposure + 0.5); break;
    case "[": setExposure(state.exposure - 0.5); break;
    case "0": setExposure(0); break;
    case "h":
      state.heatMode = state.heatMode === "spp" ? "rel_mse" : "spp";
      $("heat-mode").value = state.heatMode;
      if (j) drawHeat($("heat"), $("heat-bar"), $("heat-legend"), j, state.tiles, state.heatMode);
      break;
    case "/": $("filter-name").focus(); break;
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
  $("retry").addEventListener("click", retryPressed);
  $("pause").addEventListener("click", pausePressed);
  $("extend").addEventListener("click", extendPressed);
  $("delete").addEventListener("click", deletePressed);
  $("download-exr").addEventListener("click", downloadExr);
  $("prio-up").addEventListener("click", () => { const j = selectedJob(); if (j) setPriority(j.priority + 1); });
  $("prio-down").addEventListener("click", () => { const j = selectedJob(); if (j) setPriority(j.priority - 1); });
  $("prio-set").addEventListener("click", () => setPriority(Number($("prio").value)));
  $("prio").addEventListener("keydown", (e) => { if (e.key === "Enter") setPriority(Number($("prio").value)); });
  $("exposure").addEventListener("input", () => setExposure(Number($("exposure").value)));
  $("heat-mode").addEventListener("change", () => {
    state.heatMode = $("heat-mode").value;
    const j = selectedJob();
    if (j) drawHeat($("heat"), $("heat-bar"), $("heat-legend"), j, state.tiles, state.heatMode);
  });
  for (const id of ["filter-state", "filter-name"])
    $(id).addEventListener("input", () => renderJobs());
  $("units-failed").addEventListener("change", () => refreshSelected().catch(showError));
  $("job-error").addEventListener("click", () => $("job-error").classList.toggle("open"));
  $("job-error").addEventListener("keydown", (e) => {
    if (e.key === "Enter") $("job-error").classList.toggle("open");
  });
  window.addEventListener("hashchange", () => {
    const id = jobFromHash();
    if (id && state.jobs.some((j) => j.id === id)) select(id);
  });
  $("help-toggle").addEventListener("click", toggleHelp);
  document.addEventListener("keydown", onKey);
  state.selected = jobFromHash();
  poll();
}

init();
