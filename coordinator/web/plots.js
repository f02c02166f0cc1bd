// Tessera dashboard: the per-tile heat map with its colour bar, and the convergence plot.
// Plain functions on canvases; app.js calls them with the API's data.
"use strict";

// A perceptually ordered ramp (dark blue → green → yellow), linear between stops.
const RAMP = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
function ramp(t) {
  t = Math.min(1, Math.max(0, t)) * (RAMP.length - 1);
  const i = Math.min(RAMP.length - 2, Math.floor(t)), f = t - i;
  const c = RAMP[i].map((a, k) => Math.round(a + f * (RAMP[i + 1][k] - a)));
  return "rgb(" + c.join(",") + ")";
}

// Heat map of `tiles` ({x0 y0 x1 y1 spp rel_mse}) for a job of j.width × j.height, coloured
// by tile[mode]: samples linearly from zero, errors by their logarithm (they span decades).
// The colour bar under it shows the scale; `legend` gets its end labels.
function drawHeat(cv, bar, legend, j, tiles, mode) {
  const ctx = cv.getContext("2d");
  const box = 320;  // the canvas keeps the image's aspect ratio inside box × box
  const scale = Math.min(box / j.width, box / j.height);
  cv.width = Math.max(1, Math.round(j.width * scale));
  cv.height = Math.max(1, Math.round(j.height * scale));
  ctx.fillStyle = "#222";
  ctx.fillRect(0, 0, cv.width, cv.height);
  const vals = tiles.map((t) => t[mode]).filter((v) => v !== null && v > 0);
  const log = mode === "rel_mse";
  let lo = log ? Math.min(...vals) : 0, hi = Math.max(...vals);
  const f = log ? Math.log10 : (v) => v;
  const u = (v) => hi > lo ? (f(Math.max(v, lo)) - f(lo)) / (f(hi) - f(lo)) : 1;
  for (const t of tiles) {
    const v = t[mode];
    if (v === null || !vals.length) continue;
    ctx.fillStyle = ramp(u(v));
    ctx.fillRect(t.x0 * scale, t.y0 * scale, (t.x1 - t.x0) * scale, (t.y1 - t.y0) * scale);
  }
  ctx.strokeStyle = "rgba(255,255,255,0.25)";
  for (const t of tiles)
    ctx.strokeRect(t.x0 * scale + 0.5, t.y0 * scale + 0.5, (t.x1 - t.x0) * scale - 1,
      (t.y1 - t.y0) * scale - 1);

  const bctx = bar.getContext("2d");
  bctx.clearRect(0, 0, bar.width, bar.height);
  const name = mode === "spp" ? "samples per pixel" : "estimated relMSE (log scale)";
  if (!vals.length) {
    bar.dataset.drawn = "0";
    legend.textContent = mode === "spp" ? "no samples yet" : "error known after two passes of a tile";
    return;
  }
  for (let x = 0; x < bar.width; ++x) {
    bctx.fillStyle = ramp(x / (bar.width - 1));
    bctx.fillRect(x, 0, 1, bar.height);
  }
  bar.dataset.drawn = "1";
  const fmt = (v) => log ? v.toExponential(1) : String(Math.round(v));
  const mid = log ? Math.sqrt(lo * hi) : (lo + hi) / 2;
  legend.textContent = "";
  for (const [cls, text] of [["lo", fmt(lo)], ["mid", name + " · " + fmt(mid)], ["hi", fmt(hi)]]) {
    const s = document.createElement("span");
    s.className = cls;
    s.textContent = text;
    legend.appendChild(s);
  }
}

// Ticks of a log axis over decades [a, b]: every decade, and 2× and 5× within when the axis
// spans at most two decades (else two ticks would be all there is to read).
function logTicks(a, b) {
  const out = [];
  for (let d = a; d <= b; ++d) {
    out.push(d);
    if (b - a <= 2 && d < b) out.push(d + Math.log10(2), d + Math.log10(5));
  }
  return out;
}

// Seconds as plain decimals (0.1, 0.2, 0.5, 1, ... 5000), exponents only beyond that, so
// that neighbouring ticks read alike.
function tickLabel(v) {
  const x = 10 ** v;
  if (v < -3.5 || v > 4.5) return x.toExponential(0);
  return String(Number(x.toPrecision(1)));
}

// relMSE (`points`: {seconds error_estimate estimate_reliable rel_mse}) against render seconds
// on log-log axes: the estimate (hollow markers where it is not reliable) and, for a job with
// a reference, the true error; a dashed ∝ 1/t line from the first point, and the target when
// there is one.
function drawConvergence(cv, points, target) {
  const ctx = cv.getContext("2d");
  const W = cv.width, H = cv.height, L = 62, R = 12, T = 10, B = 34;
  ctx.clearRect(0, 0, W, H);
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#667";
  const series = [
    { key: "error_estimate", name: "estimated", color: "#2a62c9" },
    { key: "rel_mse", name: "true (reference)", color: "#d2691e" },
  ].map((s) => ({ ...s, pts: points.filter((p) => p.seconds > 0 && p[s.key] > 0) }))
    .filter((s) => s.pts.length > 0);
  if (series.length < 1) {
    ctx.textAlign = "center";
    ctx.fillText("no error estimate yet", W / 2, H / 2 - 7);
    ctx.fillText("(it needs two passes)", W / 2, H / 2 + 8);
    cv.dataset.points = "0";
    return;
  }
  cv.dataset.points = String(Math.max(...series.map((s) => s.pts.length)));
  for (const s of series) {
    s.lx = s.pts.map((p) => Math.log10(p.seconds));
    s.ly = s.pts.map((p) => Math.log10(p[s.key]));
  }
  const lx = series.flatMap((s) => s.lx), ly = series.flatMap((s) => s.ly);
  const ys = target > 0 ? ly.concat([Math.log10(target)]) : ly;
  let x0 = Math.floor(Math.min(...lx)), x1 = Math.ceil(Math.max(...lx));
  let y0 = Math.floor(Math.min(...ys)), y1 = Math.ceil(Math.max(...ys));
  if (x1 === x0) x1 += 1;
  if (y1 === y0) y0 -= 1;
  const X = (v) => L + (v - x0) / (x1 - x0) * (W - L - R);
  const Y = (v) => T + (y1 - v) / (y1 - y0) * (H - T - B);
  ctx.strokeStyle = "#d8dbe2";
  ctx.lineWidth = 1;
  ctx.textAlign = "center";
  for (const d of logTicks(x0, x1)) {
    ctx.beginPath(); ctx.moveTo(X(d), T); ctx.lineTo(X(d), H - B); ctx.stroke();
    ctx.fillText(tickLabel(d), X(d), H - B + 13);
  }
  ctx.fillText("render seconds", (L + W - R) / 2, H - 4);
  ctx.textAlign = "right";
  for (const d of logTicks(y0, y1)) {
    ctx.beginPath(); ctx.moveTo(L, Y(d)); ctx.lineTo(W - R, Y(d)); ctx.stroke();
    ctx.fillText(Math.abs(d - Math.round(d)) < 1e-9 ? "1e" + Math.round(d)
      : (10 ** d).toExponential(0), L - 4, Y(d) + 4);
  }
  ctx.save();
  ctx.translate(12, (T + H - B) / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = "center";
  ctx.fillText(series.length > 1 ? "relMSE" : series[0].name + " relMSE", 0, 0);
  ctx.restore();
  ctx.save();
  ctx.beginPath();
  ctx.rect(L, T, W - L - R, H - T - B);
  ctx.clip();
  // Monte Carlo error falls as 1/t at a constant rate: the dashed line from the first point.
  const fx = series[0].lx[0], fy = series[0].ly[0];
  ctx.setLineDash([4, 4]);
  ctx.strokeStyle = "#999";
  ctx.beginPath();
  ctx.moveTo(X(fx), Y(fy));
  ctx.lineTo(X(x1), Y(fy - (x1 - fx)));
  ctx.stroke();
  if (target > 0) {
    ctx.strokeStyle = "#b3261e";
    ctx.beginPath();
    ctx.moveTo(L, Y(Math.log10(target)));
    ctx.lineTo(W - R, Y(Math.log10(target)));
    ctx.stroke();
  }
  ctx.restore();
  ctx.lineWidth = 2;
  series.forEach((s, k) => {
    ctx.strokeStyle = s.color;
    ctx.fillStyle = s.color;
    ctx.beginPath();
    s.pts.forEach((p, i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, X(s.lx[i]), Y(s.ly[i])));
    ctx.stroke();
    // An estimate the estimator does not trust yet is a hollow marker.
    for (let i = 0; i < s.pts.length; ++i) {
      const hollow = s.key === "error_estimate" && s.pts[i].estimate_reliable === false;
      if (hollow) {
        ctx.fillStyle = "#fff";
        ctx.fillRect(X(s.lx[i]) - 3, Y(s.ly[i]) - 3, 6, 6);
        ctx.lineWidth = 1;
        ctx.strokeRect(X(s.lx[i]) - 3, Y(s.ly[i]) - 3, 6, 6);
        ctx.lineWidth = 2;
        ctx.fillStyle = s.color;
      } else {
        ctx.fillRect(X(s.lx[i]) - 2, Y(s.ly[i]) - 2, 4, 4);
      }
    }
    if (series.length > 1) {
      ctx.textAlign = "left";
      ctx.fillText(s.name, L + 8, T + 12 + 13 * k);
    }
  });
}
