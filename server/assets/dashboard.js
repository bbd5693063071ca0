// topoq dashboard: polls the daemon's JSON API and draws SVG.
//
// No framework and no build step: the daemon embeds this file, and the
// machines it runs on are offline. Every drawing also writes what it drew
// into data- attributes, so a test (or a curious person) can check the
// picture against the API without reading pixels.
"use strict";

const params = new URLSearchParams(location.search);
const S = {
  brain: params.get("brain") || "",
  agent: params.get("agent") || "",
  // A neuron number, or none (then the agent's winner is shown).
  neuron: /^\d+$/.test(params.get("neuron") || "") ? Number(params.get("neuron")) : null,
  interval: Math.max(200, Number(params.get("interval")) || 1000),
  brains: [],
  info: null,
  history: [],
  winner: null,
  tick: 0,
  projection: null,
  unprojected: null, // the brain whose projection was refused as too wide
  unprojectedAt: 0, // when (ms)
};
const SVGNS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

// ---------- helpers ----------

async function api(path) {
  const r = await fetch(path, { cache: "no-store" });
  let body = null;
  try { body = await r.json(); } catch (_) { /* not JSON */ }
  if (!r.ok) {
    const e = new Error((body && body.error) || `${r.status} ${r.statusText}`);
    e.status = r.status;
    throw e;
  }
  return body;
}

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function text(parent, x, y, s, attrs) {
  const t = el("text", Object.assign({ x, y }, attrs || {}), parent);
  t.textContent = s;
  return t;
}

function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }

function fmt(v, digits) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  const d = digits || 3;
  if (Math.abs(v) >= 1000 || Number.isInteger(v)) return Math.round(v).toLocaleString("en");
  return Number(v.toPrecision(d)).toString();
}

// Viridis, sampled at nine stops (perceptually uniform, colour-blind safe).
const VIRIDIS = [
  [68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
  [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37],
];
function colourRGB(t) {
  const x = Math.min(1, Math.max(0, Number.isFinite(t) ? t : 0)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const f = x - i;
  return VIRIDIS[i].map((a, k) => Math.round(a + f * (VIRIDIS[i + 1][k] - a)));
}
function colour(t) {
  const c = colourRGB(t);
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

function flatten(q) { return Array.isArray(q) ? q.flat(Infinity) : [q]; }

function axisLabel(a) { return a.unit ? `${a.name} (${a.unit})` : a.name; }

// A one-cell axis acts at the middle of what it can give (its limit).
function axisValue(a, coord) {
  if (a.cells > 1) return a.min + coord * (a.max - a.min) / (a.cells - 1);
  const [lo, hi] = a.limit || [a.min, a.max];
  return 0.5 * (lo + hi);
}

// The inverse of axisValue: an action part's cell coordinate.
function axisCoord(a, v) {
  return a.cells > 1 ? (v - a.min) * (a.cells - 1) / (a.max - a.min) : 0;
}

function setStatus(msg, err) {
  const s = $("status");
  s.textContent = msg;
  s.classList.toggle("err", !!err);
}

// ---------- heatmaps ----------

const BIG = { W: 440, H: 400, x0: 62, y0: 24, pw: 300, ph: 300, bar: true };
const SMALL = { W: 284, H: 262, x0: 46, y0: 22, pw: 170, ph: 170, bar: true, compact: true };
const THUMB = { W: 120, H: 120, x0: 4, y0: 16, pw: 112, ph: 100, bar: false, compact: true, bare: true };

// Draws a 2-D map over the action cells: the first axis across, the second
// up, values flat and row-major (first axis outermost). Returns the svg.
function heatmap(svg, values, cells, axes, o) {
  const L = o.layout;
  clear(svg);
  svg.setAttribute("viewBox", `0 0 ${L.W} ${L.H}`);
  const n0 = cells[0], n1 = cells.length > 1 ? cells[1] : 1;
  if (cells.length > 2 || values.length !== n0 * n1) {
    text(svg, 10, 30, `a heatmap needs a 1-D or 2-D action field (${cells.join(" x ")})`);
    return svg;
  }
  let lo = o.min, hi = o.max;
  if (lo === undefined || hi === undefined) {
    lo = Math.min(...values); hi = Math.max(...values);
  }
  const span = hi > lo ? hi - lo : 1;
  const cw = L.pw / n0, ch = L.ph / n1;
  // The cells go into one pixelated image, one pixel per cell, not one
  // SVG element each: the page redraws every second, and thousands of
  // elements would cost the browser (on the daemon's machine, perhaps)
  // far more than the daemon's answers do.
  const cv = document.createElement("canvas");
  cv.width = n0; cv.height = n1;
  const ctx = cv.getContext("2d");
  const img = ctx.createImageData(n0, n1);
  for (let i0 = 0; i0 < n0; i0++) {
    for (let i1 = 0; i1 < n1; i1++) {
      const c = colourRGB((values[i0 * n1 + i1] - lo) / span);
      const p = ((n1 - 1 - i1) * n0 + i0) * 4;
      img.data[p] = c[0]; img.data[p + 1] = c[1]; img.data[p + 2] = c[2]; img.data[p + 3] = 255;
    }
  }
  ctx.putImageData(img, 0, 0);
  el("image", {
    x: L.x0, y: L.y0, width: L.pw, height: L.ph, href: cv.toDataURL(), preserveAspectRatio: "none",
    style: "image-rendering: pixelated", class: "cells",
  }, svg);
  const cx = (c0) => L.x0 + (c0 + 0.5) * cw;
  const cy = (c1) => L.y0 + (n1 - 1 - c1 + 0.5) * ch;
  if (o.title) text(svg, L.bare ? 4 : L.x0, L.bare ? 12 : L.y0 - 8, o.title, { class: "title" });
  for (const c of o.outline || []) {
    el("rect", {
      x: L.x0 + c[0] * cw, y: L.y0 + (n1 - 1 - (c[1] || 0)) * ch, width: cw, height: ch,
      fill: "none", stroke: "#fff", "stroke-width": 1.2, class: "winner-cell",
    }, svg);
  }
  if (o.cross) {
    const x = cx(o.cross[0]), y = cy(o.cross[1] || 0), r = Math.max(5, cw * 0.9);
    for (const [dx, dy] of [[r, r], [r, -r]]) {
      el("line", { x1: x - dx, y1: y - dy, x2: x + dx, y2: y + dy, stroke: "#d1242f", "stroke-width": 2.5 }, svg);
    }
  }
  // An axis's limit (the robot's own range inside the field's) as dashed
  // lines: a winner blob beyond one is read out at the limit, so the ×
  // sits on the line rather than in the blob.
  for (const [i, a] of (o.limits ? axes || [] : []).entries()) {
    if (!a.limit || a.cells < 2 || i > 1) continue;
    for (const v of a.limit) {
      if (!(v > a.min && v < a.max)) continue;
      const c = axisCoord(a, v);
      const at = i === 0 ? { x1: cx(c), x2: cx(c), y1: L.y0, y2: L.y0 + L.ph }
        : { x1: L.x0, x2: L.x0 + L.pw, y1: cy(c), y2: cy(c) };
      el("line", Object.assign(at, {
        stroke: "#fff", "stroke-width": 1.5, "stroke-dasharray": "5 3", class: "limit-line",
      }), svg);
    }
  }
  if (o.ring) {
    el("circle", { cx: cx(o.ring[0]), cy: cy(o.ring[1] || 0), r: Math.max(5, cw * 1.4),
      fill: "none", stroke: "#fff", "stroke-width": 2, "stroke-dasharray": "3 2" }, svg);
  }
  if (!L.bare && axes && axes.length) {
    const ax = el("g", { class: "axis" }, svg);
    el("rect", { x: L.x0, y: L.y0, width: L.pw, height: L.ph, fill: "none", stroke: "#8c959f" }, ax);
    const a0 = axes[0];
    for (const c of [0, (n0 - 1) / 2, n0 - 1]) {
      el("line", { x1: cx(c), x2: cx(c), y1: L.y0 + L.ph, y2: L.y0 + L.ph + 4 }, ax);
      text(ax, cx(c), L.y0 + L.ph + 15, fmt(axisValue(a0, c), 2), { "text-anchor": "middle" });
    }
    text(ax, L.x0 + L.pw / 2, L.y0 + L.ph + (L.compact ? 29 : 32), axisLabel(a0), { "text-anchor": "middle" });
    if (axes.length > 1) {
      const a1 = axes[1];
      for (const c of [0, (n1 - 1) / 2, n1 - 1]) {
        el("line", { x1: L.x0 - 4, x2: L.x0, y1: cy(c), y2: cy(c) }, ax);
        text(ax, L.x0 - 6, cy(c) + 4, fmt(axisValue(a1, c), 2), { "text-anchor": "end" });
      }
      const yl = L.y0 + L.ph / 2, xl = L.compact ? 10 : 14;
      text(ax, xl, yl, axisLabel(a1), { "text-anchor": "middle", transform: `rotate(-90 ${xl} ${yl})` });
    }
  }
  if (L.bar) {
    const bx = L.x0 + L.pw + 10, bw = 10, steps = 32;
    const bar = el("g", { class: "colorbar" }, svg);
    for (let k = 0; k < steps; k++) {
      el("rect", { x: bx, y: L.y0 + L.ph * (1 - (k + 1) / steps), width: bw, height: L.ph / steps + 0.5,
        fill: colour((k + 0.5) / steps), "shape-rendering": "crispEdges" }, bar);
    }
    el("rect", { x: bx, y: L.y0, width: bw, height: L.ph, fill: "none", stroke: "#8c959f" }, bar);
    text(bar, bx + bw + 3, L.y0 + 9, fmt(hi), {});
    text(bar, bx + bw + 3, L.y0 + L.ph, fmt(lo), {});
    if (o.unit) text(bar, bx + bw + 3, L.y0 + L.ph / 2 + 4, o.unit, { class: "muted" });
  }
  const sum = values.reduce((a, b) => a + b, 0);
  Object.assign(svg.dataset, {
    cells: cells.join(","), n: String(values.length), min: String(lo), max: String(hi), sum: String(sum),
  });
  return svg;
}

// ---------- learning curve ----------

function drawCurve(c) {
  const svg = $("curve");
  clear(svg);
  const W = 900, H = 260, x0 = 60, x1 = W - 70, y0 = 30, y1 = H - 40;
  const n = c.steps.length;
  Object.assign(svg.dataset, {
    points: String(n), window: String(c.window), first: String(c.first),
    lastMeanSteps: n ? String(c.mean_steps[n - 1]) : "", lastSuccessRate: n ? String(c.success_rate[n - 1]) : "",
  });
  $("curve-note").textContent = `moving average over ${c.window} episodes · ${c.episodes} episodes in all`;
  if (n === 0) {
    text(svg, W / 2, H / 2, "no episode has ended yet", { "text-anchor": "middle", class: "muted" });
    return;
  }
  const maxSteps = Math.max(1, ...c.steps);
  const ex = (i) => (n === 1 ? (x0 + x1) / 2 : x0 + (i / (n - 1)) * (x1 - x0));
  const eyS = (v) => y1 - (v / maxSteps) * (y1 - y0);
  const eyR = (v) => y1 - v * (y1 - y0);
  const grid = el("g", { class: "grid" }, svg);
  const ax = el("g", { class: "axis" }, svg);
  for (let k = 0; k <= 4; k++) {
    const y = y1 - (k / 4) * (y1 - y0);
    el("line", { x1: x0, x2: x1, y1: y, y2: y }, grid);
    text(ax, x0 - 6, y + 4, `${k * 25} %`, { "text-anchor": "end", fill: "var(--success)" });
    text(ax, x1 + 6, y + 4, fmt((k / 4) * maxSteps, 3), { fill: "var(--steps)" });
  }
  el("line", { x1: x0, x2: x1, y1: y1, y2: y1 }, ax);
  const ticks = Math.min(n, 8);
  for (let k = 0; k < ticks; k++) {
    const i = ticks === 1 ? 0 : Math.round((k / (ticks - 1)) * (n - 1));
    el("line", { x1: ex(i), x2: ex(i), y1: y1, y2: y1 + 4 }, ax);
    text(ax, ex(i), y1 + 16, String(c.first + i), { "text-anchor": "middle" });
  }
  text(ax, (x0 + x1) / 2, H - 6, "episode", { "text-anchor": "middle" });
  const yl = (y0 + y1) / 2;
  text(ax, 14, yl, "success rate", { "text-anchor": "middle", transform: `rotate(-90 14 ${yl})`, fill: "var(--success)" });
  text(ax, W - 14, yl, "steps per episode", { "text-anchor": "middle", transform: `rotate(90 ${W - 14} ${yl})`, fill: "var(--steps)" });
  // Raw steps per episode, faint; the two moving averages on top.
  // One path per colour of round dots (zero-length round-capped segments):
  // two elements however long the curve.
  for (const ok of [true, false]) {
    let d = "", count = 0;
    c.steps.forEach((s, i) => {
      if (c.success[i] === ok) { d += `M${ex(i).toFixed(1)},${eyS(s).toFixed(1)}h0`; count++; }
    });
    el("path", { d, stroke: ok ? "#1a7f37" : "#bc4c00", "stroke-width": 4, "stroke-linecap": "round",
      opacity: 0.4, fill: "none", class: `raw ${ok ? "success" : "failure"}`, "data-count": String(count) }, svg);
  }
  const path = (ys, f) => ys.map((v, i) => `${i ? "L" : "M"}${ex(i).toFixed(1)},${f(v).toFixed(1)}`).join("");
  el("path", { d: path(c.mean_steps, eyS), fill: "none", stroke: "var(--steps)", "stroke-width": 2, class: "mean-steps" }, svg);
  el("path", { d: path(c.success_rate, eyR), fill: "none", stroke: "var(--success)", "stroke-width": 2, class: "success-rate" }, svg);
  const lg = el("g", {}, svg);
  const item = (x, colour, label, dash) => {
    el("line", { x1: x, x2: x + 22, y1: 14, y2: 14, stroke: colour, "stroke-width": dash ? 0 : 2 }, lg);
    if (dash) el("circle", { cx: x + 11, cy: 14, r: 2.5, fill: colour, opacity: 0.5 }, lg);
    text(lg, x + 28, 18, label);
  };
  item(x0, "var(--success)", `success rate (moving average)`);
  item(x0 + 230, "var(--steps)", `mean steps per episode (moving average)`);
  item(x0 + 520, "#66707c", "one episode (green: success)", true);
}

// ---------- state map ----------

function drawStateMap(p) {
  const svg = $("statemap");
  clear(svg);
  const W = 440, H = 400, x0 = 54, x1 = W - 16, y0 = 16, y1 = H - 44;
  const pts = p.points;
  $("proj-note").textContent = `PCA of the reference vectors (weighted sensors) · PC1 ${fmt(100 * p.explained[0], 3)} %, PC2 ${fmt(100 * p.explained[1], 3)} % of the variance`;
  svg.dataset.neurons = String(pts.length);
  svg.dataset.projection = p.method;
  if (!pts.length) return;
  const xs = pts.map((q) => q[0]), ys = pts.map((q) => q[1]);
  const pad = (lo, hi) => (hi > lo ? [lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)] : [lo - 1, hi + 1]);
  const [ax0, ax1] = pad(Math.min(...xs), Math.max(...xs));
  const [ay0, ay1] = pad(Math.min(...ys), Math.max(...ys));
  const sx = (v) => x0 + ((v - ax0) / (ax1 - ax0)) * (x1 - x0);
  const sy = (v) => y1 - ((v - ay0) / (ay1 - ay0)) * (y1 - y0);
  const ax = el("g", { class: "axis" }, svg);
  el("rect", { x: x0, y: y0, width: x1 - x0, height: y1 - y0, fill: "none" }, ax).setAttribute("stroke", "#d9dee4");
  for (const v of [ax0, (ax0 + ax1) / 2, ax1]) text(ax, sx(v), y1 + 14, fmt(v, 2), { "text-anchor": "middle" });
  for (const v of [ay0, (ay0 + ay1) / 2, ay1]) text(ax, x0 - 4, sy(v) + 4, fmt(v, 2), { "text-anchor": "end" });
  text(ax, (x0 + x1) / 2, H - 12, "first principal axis (PC1, weighted sensor units)", { "text-anchor": "middle" });
  text(ax, 10, (y0 + y1) / 2, "PC2", { "text-anchor": "middle", transform: `rotate(-90 10 ${(y0 + y1) / 2})` });
  const g = el("g", {}, svg);
  pts.forEach((q, i) => {
    const sel = i === S.neuron, win = i === S.winner;
    const c = el("circle", {
      cx: sx(q[0]).toFixed(1), cy: sy(q[1]).toFixed(1), r: sel ? 6.5 : 4.5,
      fill: sel ? "#1f6feb" : "#9aa4b0", stroke: win ? "#d1242f" : "#fff", "stroke-width": win ? 3 : 1,
      class: "neuron", "data-neuron": String(i),
    }, g);
    const t = el("title", {}, c);
    t.textContent = `neuron ${i}${win ? " (most activated by the agent's latest step)" : ""}`;
    c.addEventListener("click", () => selectNeuron(i));
  });
  svg.dataset.selected = S.neuron === null ? "" : String(S.neuron);
  svg.dataset.highlighted = S.winner === null ? "" : String(S.winner);
}

// ---------- Q-maps ----------

async function drawQmap() {
  if (S.neuron === null || !S.info) return;
  const n = await api(`/brains/${enc(S.brain)}/maps/${S.neuron}`);
  const svg = heatmap($("qmap"), flatten(n.q), S.info.axes.map((a) => a.cells), S.info.axes,
    { layout: BIG, title: `neuron ${n.id}`, unit: "Q" });
  svg.dataset.neuron = String(n.id);
  $("qmap-note").textContent = `of neuron ${n.id} · colour: interpolated Q-value, this map's min to max`;
}

async function drawHistory() {
  const box = $("history");
  const cells = S.info.axes.map((a) => a.cells);
  const maps = await Promise.all(S.history.map((i) => api(`/brains/${enc(S.brain)}/maps/${i}`).catch(() => null)));
  clear(box);
  maps.forEach((m) => {
    if (!m) return;
    const svg = el("svg", { role: "img", "aria-label": `Q-map of neuron ${m.id}` }, box);
    heatmap(svg, flatten(m.q), cells, S.info.axes, { layout: THUMB, title: `neuron ${m.id}` });
    svg.dataset.neuron = String(m.id);
    if (m.id === S.neuron) svg.classList.add("current");
    svg.addEventListener("click", () => selectNeuron(m.id));
  });
}

function selectNeuron(i) {
  S.neuron = i;
  S.history = [i, ...S.history.filter((h) => h !== i)].slice(0, 6);
  writeUrl();
  if (S.projection) drawStateMap(S.projection);
  drawQmap().catch((e) => setStatus(e.message, true));
  drawHistory().catch(() => {});
}

// ---------- the field of the latest decision ----------

const PARTS = [
  ["q", "Q part (1−T)·norm(y^smm)"],
  ["exploration", "exploration T·y^stoch"],
  ["suggestions", "suggestions"],
  ["input", "field input u (sum)"],
];

async function drawField() {
  const box = $("field"), info = $("field-info");
  if (!S.agent) {
    clear(box); info.textContent = "Pick an agent to see its field."; box.dataset.seq = ""; return;
  }
  let f;
  try {
    f = await api(`/brains/${enc(S.brain)}/agents/${enc(S.agent)}/field`);
  } catch (e) {
    if (e.status === 404 || e.status === 409) {
      clear(box); info.textContent = e.message; box.dataset.seq = ""; return;
    }
    throw e;
  }
  const all = PARTS.flatMap(([k]) => f.parts[k]);
  const lo = Math.min(...all), hi = Math.max(...all);
  clear(box);
  const marks = (k) => ({
    ring: k === "exploration" && f.stoch_cell ? f.stoch_cell : undefined,
  });
  for (const [k, title] of PARTS) {
    const svg = el("svg", { class: "plot", role: "img", "aria-label": title, "data-part": k }, box);
    heatmap(svg, f.parts[k], f.cells, f.axes, Object.assign({ layout: SMALL, title, min: lo, max: hi }, marks(k)));
  }
  const coords = f.action.map((v, i) => axisCoord(f.axes[i], v));
  if (f.parts.settled.length) {
    const svg = el("svg", { class: "plot", role: "img", "aria-label": "settled field", "data-part": "settled" }, box);
    heatmap(svg, f.parts.settled, f.cells, f.axes, {
      layout: SMALL, title: "settled y^dmm · winner · action", min: 0, max: 1,
      outline: f.winner.map((w) => w.cell), cross: coords, limits: true,
    });
  } else {
    const svg = el("svg", { class: "plot", role: "img", "aria-label": "chosen action", "data-part": "settled" }, box);
    heatmap(svg, f.parts.input, f.cells, f.axes, {
      layout: SMALL, title: "table choice (no field)", outline: f.winner.map((w) => w.cell), cross: coords, limits: true,
    });
  }
  const act = f.action.map((v, i) => `${f.axes[i].name} <b>${fmt(v, 3)}</b> ${f.axes[i].unit}`).join(", ");
  const flags = [f.explored ? "explored" : "greedy", f.suggested ? "suggestions applied" : null].filter(Boolean).join(" · ");
  info.innerHTML = `step <b>${f.seq}</b> of its episode · temperature T = <b>${fmt(f.temperature)}</b> · ` +
    `<b>${f.iterations}</b> relaxation iterations (${f.end.replace("_", " ")}) · action: ${act} · ${flags} · ` +
    `state neuron <b>${f.winner_neuron ?? "–"}</b>. ×: the action sent; white cells: the winner blob (the cells that learn); ` +
    `dashed line: an axis's limit (a blob beyond it is read out on the line); ` +
    `dashed ring: where the exploration blob was drawn. The four input maps share one colour scale.`;
  Object.assign(box.dataset, { seq: String(f.seq), episode: String(f.episode), iterations: String(f.iterations), end: f.end });
  $("field-note").textContent = `agent ${f.agent} (like the paper's Fig. 6)`;
}

// ---------- the loop ----------

function enc(s) { return encodeURIComponent(s); }

function writeUrl() {
  const p = new URLSearchParams();
  if (S.brain) p.set("brain", S.brain);
  if (S.agent) p.set("agent", S.agent);
  if (S.neuron !== null) p.set("neuron", String(S.neuron));
  if (params.has("interval")) p.set("interval", String(S.interval));
  history.replaceState(null, "", `?${p}`);
}

function fillSelect(sel, values, current, none) {
  const want = (none ? [""] : []).concat(values);
  const have = Array.from(sel.options).map((o) => o.value);
  if (want.join("\n") !== have.join("\n")) {
    clear(sel);
    for (const v of want) {
      const o = document.createElement("option");
      o.value = v; o.textContent = v || none;
      sel.appendChild(o);
    }
  }
  sel.value = current;
}

async function refresh() {
  const brains = (await api("/brains")).brains;
  S.brains = brains;
  if (!brains.some((b) => b.brain === S.brain)) {
    S.brain = brains.length ? brains[0].brain : "";
    S.neuron = null; S.history = []; S.agent = "";
  }
  fillSelect($("brain"), brains.map((b) => b.brain), S.brain);
  S.info = brains.find((b) => b.brain === S.brain) || null;
  if (!S.info) { setStatus("this daemon serves no brain", true); return; }
  const b = enc(S.brain);
  const [stats, curve, agents, learners] = await Promise.all([
    api(`/brains/${b}/stats`), api(`/brains/${b}/curve`), api(`/brains/${b}/agents`), api("/learners"),
  ]);
  $("c-steps").textContent = fmt(stats.learner_steps);
  $("c-episodes").textContent = fmt(stats.episodes);
  $("c-agents").textContent = String(agents.agents.length);
  $("c-learners").textContent = String(learners.learners.length);
  $("c-learners").title = learners.learners.join("\n");
  $("c-success").textContent = stats.success_rate === null ? "–" : `${fmt(100 * stats.success_rate)} %`;
  $("c-mean").textContent = fmt(stats.mean_steps);
  drawCurve(curve);

  const names = agents.agents.map((a) => a.agent);
  if (S.agent && !names.includes(S.agent)) names.push(S.agent); // keep a deep link visible until it steps
  fillSelect($("agent"), names, S.agent, "(none)");
  const me = agents.agents.find((a) => a.agent === S.agent);
  S.winner = me && me.winner_neuron !== null ? me.winner_neuron : null;

  if (S.info.method !== "random") {
    // A neuron the map no longer has (a link from before a reset shrank
    // a growing map, or a mistyped one) gives way to the winner.
    if (S.neuron !== null && S.neuron >= S.info.neurons) S.neuron = null;
    if (S.neuron === null) selectNeuronQuiet(S.winner ?? 0);
    // A brain with too many sensors is not projected (409), and stays so:
    // its refusal is asked again only once a minute (the daemon may have
    // been restarted with another brain of that name), not every refresh.
    if (S.unprojected !== S.brain || Date.now() - S.unprojectedAt >= 60000) {
      try {
        S.projection = await api(`/brains/${b}/projection`);
        S.unprojected = null;
        drawStateMap(S.projection);
      } catch (e) {
        // Say why, and draw the Q-maps and the field all the same.
        S.projection = null;
        if (e.status === 409) {
          S.unprojected = S.brain;
          S.unprojectedAt = Date.now();
        }
        clear($("statemap"));
        $("proj-note").textContent = e.message;
      }
    }
    await drawQmap();
    if (S.tick % 5 === 0) await drawHistory();
    await drawField();
  } else {
    $("field-info").textContent = "a random learner has no field, no state map and no Q-maps";
  }
  S.tick += 1;
  document.body.dataset.updates = String(Number(document.body.dataset.updates) + 1);
  setStatus(`live · every ${S.interval / 1000} s · updated ${new Date().toLocaleTimeString()}`);
}

function selectNeuronQuiet(i) {
  S.neuron = i;
  S.history = [i];
  writeUrl();
}

async function loop() {
  if (!document.hidden) {
    try {
      await refresh();
    } catch (e) {
      setStatus(`error: ${e.message}`, true);
    }
  }
  setTimeout(loop, S.interval);
}

$("brain").addEventListener("change", (e) => {
  S.brain = e.target.value; S.neuron = null; S.history = []; S.agent = "";
  writeUrl(); refresh().catch((err) => setStatus(err.message, true));
});
$("agent").addEventListener("change", (e) => {
  S.agent = e.target.value; writeUrl(); refresh().catch((err) => setStatus(err.message, true));
});
loop();
