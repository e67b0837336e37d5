// The farm page: log in with the HMI's accounts, pick a block and dates, see its trees on a map drawn
// from the data alone (block outline, rows, metric grid, scale bar: nothing fetched from the internet)
// and the litres and area per block, day, product and sprayer.
"use strict";
const $ = (css) => document.querySelector(css);
const SVG = "http://www.w3.org/2000/svg";
const EARTH_R = 6371008.8;                       // m, mean radius: a local plane is exact enough for a block
const W = 800, H = 600, MARGIN = 40;
const DOSE_COLOURS = [[0.5, "#2c7bb6"], [1.0, "#abd9e9"], [1.5, "#fdae61"], [Infinity, "#d7191c"]];  // l/m3
let csrf = null;

async function api(path, options = {}) {
  const r = await fetch(path, {...options, cache: "no-store", credentials: "same-origin"});
  const body = r.headers.get("Content-Type")?.startsWith("application/json") ? await r.json() : null;
  if (r.status === 401) { showLogin("Log in."); throw new Error("not logged in"); }
  if (!r.ok) throw new Error((body && body.error) || `${path}: HTTP ${r.status}`);
  return body;
}

function el(name, attrs = {}, text = null) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== null) e.textContent = text;
  return e;
}

function cell(row, text) { const td = document.createElement("td"); td.textContent = text; row.appendChild(td); }
const fmt = (x, d = 1) => (x === null || x === undefined || !isFinite(x)) ? "—" : x.toFixed(d);
const perHa = (litres, area) => area > 0 ? litres / (area / 10000) : null;

// ------------------------------------------------------------ login
function showLogin(help) {
  csrf = null;
  $("#login").hidden = false;
  $("#login-message").textContent = help || "";
  $("#user").hidden = $("#logout").hidden = true;
}

async function submitLogin(ev) {
  ev.preventDefault();
  const r = await fetch("/api/login", {method: "POST", headers: {"Content-Type": "application/json"},
    body: JSON.stringify({name: $("#login-name").value.trim(), password: $("#login-password").value})});
  const body = await r.json();
  if (!r.ok) { $("#login-message").textContent = body.error; return; }
  $("#login-password").value = "";
  loggedIn(body);
}

function loggedIn(who) {
  csrf = who.csrf;
  $("#login").hidden = true;
  $("#user").textContent = `${who.user} (${who.role})`;
  $("#user").hidden = $("#logout").hidden = false;
  loadBlocks().catch(say);
}

async function logout() {
  await fetch("/api/logout", {method: "POST", headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf}, body: "{}"});
  showLogin("Logged out.");
}

function say(err) { if (err.message !== "not logged in") $("#message").textContent = err.message; }

// ------------------------------------------------------------ data
function range() {
  const q = new URLSearchParams();
  if ($("#from").value) q.set("from", $("#from").value);
  if ($("#to").value) q.set("to", $("#to").value);
  return q;
}

async function loadBlocks() {
  const {blocks} = await api("/api/blocks");
  const sel = $("#block"), keep = sel.value;
  sel.replaceChildren(...blocks.map((b) => { const o = document.createElement("option"); o.value = o.textContent = b.block; return o; }));
  if (blocks.some((b) => b.block === keep)) sel.value = keep;
  await show();
}

async function show() {
  $("#message").textContent = "";
  const block = $("#block").value, q = range();
  const totals = await api(`/api/totals?by=block&${q}`);
  const body = $("#blocks-table tbody");
  body.replaceChildren();
  for (const r of totals.rows) {
    const tr = document.createElement("tr");
    tr.dataset.block = r.block ?? "";
    if (r.block === block) tr.classList.add("selected");
    [r.block ?? "(no job)", fmt(r.litres), fmt(r.area_m2 / 10000, 3), fmt(perHa(r.litres, r.area_m2)), String(r.passes)].forEach((t) => cell(tr, t));
    if (r.block !== null) tr.addEventListener("click", () => { $("#block").value = r.block; show().catch(say); });
    body.appendChild(tr);
  }
  if (!block) { drawMap(null, null); return; }
  q.set("block", block);
  const detail = await api(`/api/totals?by=day,product,sprayer&${q}`);
  $("#detail-title").textContent = `${block} by day, product and sprayer`;
  const dbody = $("#detail-table tbody");
  dbody.replaceChildren();
  for (const r of detail.rows) {
    const tr = document.createElement("tr");
    [r.day, r.product ?? "—", r.sprayer, fmt(r.litres), fmt(r.area_m2 / 10000, 3), fmt(perHa(r.litres, r.area_m2))].forEach((t) => cell(tr, t));
    dbody.appendChild(tr);
  }
  const enc = encodeURIComponent(block);
  q.delete("block");
  let trees = null;
  try { trees = await api(`/api/blocks/${enc}/trees`); } catch (e) { say(e); }
  const sprayed = await api(`/api/blocks/${enc}/sprayed?${q}`);
  drawMap(trees, sprayed);
}

// ------------------------------------------------------------ the map
function doseColour(dose) {
  if (dose === null || dose === undefined) return "#555";
  return DOSE_COLOURS.find(([upTo]) => dose < upTo)[1];
}

function niceStep(span) {                         // a grid of about 4-8 lines: 1, 2, 5 x 10^n metres
  const raw = span / 6, p = 10 ** Math.floor(Math.log10(raw));
  return [1, 2, 5, 10].map((k) => k * p).find((s) => s >= raw);
}

function drawMap(treeMap, sprayed) {
  const svg = $("#map");
  svg.replaceChildren();
  const trees = treeMap ? treeMap.features : [];
  const applied = sprayed ? sprayed.features : [];
  $("#map-title").textContent = treeMap ? `Tree map of ${treeMap.block}: survey ${treeMap.survey_id}, ` +
    `${new Date(treeMap.surveyed_at * 1000).toISOString().slice(0, 10)}, ${trees.length} trees` :
    (sprayed ? `No survey of ${sprayed.block}: sprayed trees only` : "Tree map");
  const pts = [...trees, ...applied].map((f) => f.geometry.coordinates);
  if (treeMap && treeMap.outline) pts.push(...treeMap.outline.coordinates[0]);
  if (!pts.length) { svg.appendChild(el("text", {x: W / 2, y: H / 2, "text-anchor": "middle"}, "nothing to draw")); return; }
  const lon0 = pts.reduce((s, p) => s + p[0], 0) / pts.length, lat0 = pts.reduce((s, p) => s + p[1], 0) / pts.length;
  const k = Math.PI / 180 * EARTH_R;
  const local = ([lon, lat]) => [(lon - lon0) * k * Math.cos(lat0 * Math.PI / 180), (lat - lat0) * k];
  const xy = pts.map(local);
  const xs = xy.map((p) => p[0]), ys = xy.map((p) => p[1]);
  const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  const scale = Math.min((W - 2 * MARGIN) / Math.max(x1 - x0, 1), (H - 2 * MARGIN) / Math.max(y1 - y0, 1));  // px per m
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const px = (p) => { const [x, y] = local(p); return [W / 2 + (x - cx) * scale, H / 2 - (y - cy) * scale]; };

  // metric grid, in metres from the block's centre
  const step = niceStep(Math.max(W, H) / scale), grid = el("g", {class: "grid"});
  const mx0 = cx - W / 2 / scale, mx1 = cx + W / 2 / scale, my0 = cy - H / 2 / scale, my1 = cy + H / 2 / scale;
  for (let gx = Math.ceil(mx0 / step) * step; gx <= mx1; gx += step) {
    const sx = W / 2 + (gx - cx) * scale;
    grid.appendChild(el("line", {x1: sx, y1: 0, x2: sx, y2: H}));
    grid.appendChild(el("text", {x: sx + 2, y: 12}, `${Math.round(gx)} m`));
  }
  for (let gy = Math.ceil(my0 / step) * step; gy <= my1; gy += step) {
    const sy = H / 2 - (gy - cy) * scale;
    grid.appendChild(el("line", {x1: 0, y1: sy, x2: W, y2: sy}));
    grid.appendChild(el("text", {x: 2, y: sy - 2}, `${Math.round(gy)} m`));
  }
  svg.appendChild(grid);

  if (treeMap && treeMap.outline) {
    const ring = treeMap.outline.coordinates[0].map(px).map((p) => p.join(",")).join(" ");
    svg.appendChild(el("polygon", {class: "outline", points: ring}));
  }

  // rows: each row's trees joined in order along the row's own main direction
  const rows = new Map();
  for (const f of trees) if (f.properties.row) (rows.get(f.properties.row) || rows.set(f.properties.row, []).get(f.properties.row)).push(f);
  for (const [name, members] of rows) {
    const axis = principalAxis(members.map((f) => local(f.geometry.coordinates)));
    const along = (f) => { const [x, y] = local(f.geometry.coordinates); return x * axis[0] + y * axis[1]; };
    const line = members.sort((a, b) => along(a) - along(b)).map((f) => px(f.geometry.coordinates).join(",")).join(" ");
    svg.appendChild(el("polyline", {class: "row-line", points: line, "data-row": name}));
  }

  // trees: size from canopy volume, colour from the latest dose applied to them (grey: not sprayed)
  const latest = new Map();
  for (const f of applied) latest.set(`${f.properties.tree}/${f.properties.side}`, f.properties);
  const maxVol = Math.max(0.01, ...trees.map((f) => f.properties.volume_m3));
  const seen = new Set();
  for (const f of trees) {
    const [sx, sy] = px(f.geometry.coordinates), key = `${f.properties.tree}/${f.properties.side}`, dose = latest.get(key);
    const c = el("circle", {cx: sx.toFixed(1), cy: sy.toFixed(1), r: (3 + 7 * Math.sqrt(f.properties.volume_m3 / maxVol)).toFixed(1),
      class: dose ? "tree sprayed" : "tree", fill: dose ? doseColour(dose.l_per_m3) : "#bbb", "data-tree": f.properties.tree});
    c.appendChild(el("title", {}, `${f.properties.tree} (${f.properties.side}): ${fmt(f.properties.volume_m3, 2)} m³` +
      (dose ? `, ${fmt(dose.l_per_m3, 2)} l/m³, ${fmt(dose.litres, 2)} l (${dose.product}, pass ${dose.pass_id})` : ", not sprayed")));
    svg.appendChild(c);
    seen.add(key);
  }
  for (const f of applied) {                     // sprayed where the latest survey has no tree: marked, not hidden
    if (seen.has(`${f.properties.tree}/${f.properties.side}`)) continue;
    const [sx, sy] = px(f.geometry.coordinates);
    svg.appendChild(el("path", {class: "applied-only", d: `M${sx - 5},${sy - 5}L${sx + 5},${sy + 5}M${sx - 5},${sy + 5}L${sx + 5},${sy - 5}`,
      "data-tree": f.properties.tree}));
  }

  // scale bar (one grid step) and north
  const bar = el("g", {class: "scale"});
  bar.appendChild(el("rect", {x: 20, y: H - 24, width: (step * scale).toFixed(1), height: 6}));
  bar.appendChild(el("text", {x: 20, y: H - 30}, `${step} m`));
  svg.appendChild(bar);
  svg.appendChild(el("text", {class: "north", x: W - 24, y: 40, "text-anchor": "middle"}, "N ↑"));

  const legend = $("#legend");
  legend.replaceChildren();
  let lo = 0;
  for (const [upTo, colour] of DOSE_COLOURS) {
    const s = document.createElement("span"), i = document.createElement("i");
    i.setAttribute("data-colour", colour);
    i.style.background = colour;
    s.append(i, upTo === Infinity ? `≥ ${lo} l/m³` : `${lo}–${upTo} l/m³`);
    legend.appendChild(s);
    lo = upTo;
  }
}

function principalAxis(points) {                  // unit vector of the points' main direction (rows run along it)
  if (points.length < 2) return [1, 0];
  const mx = points.reduce((s, p) => s + p[0], 0) / points.length, my = points.reduce((s, p) => s + p[1], 0) / points.length;
  let sxx = 0, syy = 0, sxy = 0;
  for (const [x, y] of points) { sxx += (x - mx) ** 2; syy += (y - my) ** 2; sxy += (x - mx) * (y - my); }
  const angle = 0.5 * Math.atan2(2 * sxy, sxx - syy);
  return [Math.cos(angle), Math.sin(angle)];
}

// ------------------------------------------------------------ start
$("#login-form").addEventListener("submit", (ev) => submitLogin(ev).catch(say));
$("#logout").addEventListener("click", () => logout().catch(say));
$("#apply").addEventListener("click", () => show().catch(say));
$("#block").addEventListener("change", () => show().catch(say));
fetch("/api/session", {cache: "no-store"}).then(async (r) => r.ok ? loggedIn(await r.json()) : showLogin(""))
  .catch(() => showLogin("farm server unreachable"));
