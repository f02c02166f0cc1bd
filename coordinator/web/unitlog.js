// The dashboard's unit logs: each unit's number in the unit list links to what the workers
// logged while rendering it (GET /api/jobs/ID/units/U/log), shown below the list, one
// section per attempt. app.js calls linkUnitLog for every row it draws.
"use strict";

const unitLog = { job: null, unit: null };

// The panel under the unit list, made at its first use.
function unitLogPanel() {
  let p = document.getElementById("unit-log");
  if (p) return p;
  p = document.createElement("section");
  p.id = "unit-log";
  p.setAttribute("aria-live", "polite");
  p.hidden = true;
  const h = document.createElement("h3");
  h.id = "unit-log-title";
  const close = document.createElement("button");
  close.type = "button";
  close.id = "unit-log-close";
  close.textContent = "Close";
  close.addEventListener("click", () => {
    p.hidden = true;
    unitLog.job = unitLog.unit = null;
  });
  const body = document.createElement("div");
  body.id = "unit-log-body";
  p.append(h, close, body);
  const units = document.getElementById("units");
  const box = units.closest(".scroll-box") || units;
  box.after(p);
  return p;
}

function fmtUnitLogTime(t) {
  return t ? new Date(t * 1000).toISOString().replace(".000Z", "Z") : "";
}

async function showUnitLog(jobId, unit) {
  const p = unitLogPanel();
  unitLog.job = jobId;
  unitLog.unit = unit;
  p.hidden = false;
  document.getElementById("unit-log-title").textContent = "Log of unit " + unit;
  const body = document.getElementById("unit-log-body");
  body.textContent = "loading…";
  let r;
  try {
    r = await getJson(jobPath(jobId, "/units/" + unit + "/log"));
  } catch (e) {
    body.textContent = "cannot read the log: " + e.message;
    return;
  }
  if (unitLog.job !== jobId || unitLog.unit !== unit) return;  // another was asked for since
  body.textContent = "";
  if (!r.attempts.length) {
    body.textContent = "no log yet: no attempt of this unit has come back from a worker";
    return;
  }
  for (const a of r.attempts) {
    const h = document.createElement("h4");
    h.textContent = "attempt " + a.attempt + " on " + (a.worker || "–") + ": " +
      (a.failed ? "failed" : "rendered") + ", " + fmtUnitLogTime(a.time_unix) +
      (a.cut ? " (cut to what the coordinator keeps)" : "");
    if (a.failed) h.className = "st-failed";
    const pre = document.createElement("pre");
    pre.className = "unit-log-text";
    pre.textContent = a.text;
    body.append(h, pre);
  }
}

// Makes the unit number of row `tr` (the unit list's first cell) a link to the unit's log.
function linkUnitLog(tr, jobId, u) {
  const td = tr.firstElementChild;
  if (!td || !jobId) return;
  const a = document.createElement("a");
  a.href = "#";
  a.className = "unit-log-link";
  a.textContent = String(u.unit);
  a.title = "what the workers logged while rendering unit " + u.unit;
  a.addEventListener("click", (ev) => {
    ev.preventDefault();
    showUnitLog(jobId, u.unit).catch((e) => console.error(e));
  });
  td.textContent = "";
  td.appendChild(a);
}
