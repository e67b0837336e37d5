// Operator HMI: logs in (or, on a gateway with no account yet, makes the first one from the
// one-time setup link), then polls the gateway's /api/status every 250 ms and sends commands to
// /api/command with the session's CSRF token.
"use strict";

const POLL_MS = 250;
const FETCH_TIMEOUT_MS = 1000;
const LOGIN_TIMEOUT_MS = 15000;   // a password hash is slow on purpose
const SVG_NS = "http://www.w3.org/2000/svg";

// what an operator reads for the PLC's alarm bits (names from the exchange map; unknown ones shown as named)
const ALARM_TEXT = {
  ALM_ESTOP: "EMERGENCY STOP",
  ALM_PRESSURE_LOW: "Pressure too low: spraying stopped",
  ALM_PRESSURE_SENSOR: "Pressure transmitter fault",
  ALM_FLOW_SENSOR: "Flowmeter fault",
  ALM_GATEWAY_STALE: "Gateway section data (LiDAR or map) stale: following the optical sensors",
  ALM_SETPOINT_CLAMPED: "LiDAR canopy cross-section out of range (limited)",
  ALM_QUEUE_OVERFLOW: "Look-ahead queue overflow",
  ALM_OPTICAL_LEFT: "Optical sensor LEFT fault",
  ALM_OPTICAL_RIGHT: "Optical sensor RIGHT fault",
  ALM_HEIGHT_LEFT: "Height sensor LEFT fault",
  ALM_HEIGHT_RIGHT: "Height sensor RIGHT fault",
  ALM_BAD_COMMAND: "PLC refused a command",
  ALM_LEAD_LIMITED: "Delay compensation limited",
  ALM_SPEED_INVALID: "Speed reading invalid",
  ALM_DOSE_SHORT: "Dose cannot be held at this speed and pressure: slow down",
  ALM_TRIM_LIMIT: "Flowmeter trim at its limit: check the nozzles, the filter and the flowmeter",
  GW_NOT_FINITE: "PLC holds a value that is not a number",
  GW_BUILD_MISMATCH: "PLC runs another program version: nothing is written (deploy this build)",
};

const $ = (sel) => document.querySelector(sel);
let builtSections = 0;
let lastStatus = null;
let shownAlarms = null, shownTotals = null;
let csrf = null, polling = false;

function svg(tag, attrs) {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  return el;
}

// Two columns of sections, 1 lowest, with the spray fan pointing away from the sprayer.
function buildBooms(n) {
  const g = $("#sections");
  g.replaceChildren();
  const pitch = Math.min(52, 220 / n), h = pitch - 8, bottom = 300;
  for (const side of ["left", "right"]) {
    const x = side === "left" ? 190 : 410, out = side === "left" ? 40 : 600, edge = side === "left" ? x : x + 40;
    g.appendChild(svg("path", {class: "pipe", d: `M${x + 20} ${bottom + h} L${x + 20} ${bottom - (n - 1) * pitch}` +
                                              ` M${x + 20} 200 L${side === "left" ? 250 : 390} 200`}));
    for (let k = 1; k <= n; k++) {
      const y = bottom - (k - 1) * pitch;
      const sec = svg("g", {id: `sec-${side}-${k}`, class: "section"});
      sec.appendChild(svg("polygon", {class: "spray",
        points: `${edge},${y + h * 0.35} ${edge},${y + h * 0.65} ${out},${y + h + 6} ${out},${y - 6}`}));
      sec.appendChild(svg("rect", {class: "body", x: x, y: y, width: 40, height: h, rx: 6}));
      const t = svg("text", {class: "num", x: x + 20, y: y + h / 2 + 9});
      t.textContent = String(k);
      sec.appendChild(t);
      g.appendChild(sec);
    }
  }
  builtSections = n;
}

function fmt(v, digits) {
  return typeof v === "number" && isFinite(v) ? v.toFixed(digits) : "—";
}

function setLink(cls, text) {
  const el = $("#link");
  el.className = "pill " + cls;
  el.textContent = text;
}

function render(s) {
  lastStatus = s;
  const live = s.link === "up";
  // frozen values (no link, or a PLC that stopped scanning) must not look live
  document.body.classList.toggle("nolink", !live || !s.plc_running);
  if (!live) {
    setLink("down", "PLC LINK DOWN" + (s.link_error ? ": " + s.link_error : ""));
  } else if (!s.plc_running) {
    setLink("stale", "PLC NOT SCANNING");
  } else {
    setLink("up", "PLC OK");
  }
  for (const b of document.querySelectorAll(".mode")) {
    b.classList.toggle("active", live && s.mode === b.dataset.mode);
    b.classList.toggle("requested", live && s.mode_commanded === b.dataset.mode);
  }
  for (const b of document.querySelectorAll(".source")) b.classList.toggle("active", live && s.source === b.dataset.source);
  const comp = $("#compensate");
  comp.classList.toggle("on", live && s.compensate === true);
  comp.querySelector("b").textContent = live && s.compensate ? "ON" : "OFF";

  const valves = live ? s.valves : null;
  const n = valves ? valves.left.length : builtSections || 5;
  if (n !== builtSections) buildBooms(n);
  for (const side of ["left", "right"]) {
    for (let k = 1; k <= n; k++) $(`#sec-${side}-${k}`).classList.toggle("open", !!(valves && valves[side][k - 1]));
    $(`#lamp-${side}`).classList.toggle("on", live && s.lamps[side]);
  }
  $("#main-valve").classList.toggle("open", !!(valves && valves.main));
  $("#activity").textContent = live ? activity(s) : "";

  $("#pressure").textContent = live ? fmt(s.pressure_bar, 1) : "—";
  $("#flow").textContent = live ? fmt(s.flow_lpm, 1) : "—";
  $("#speed").textContent = live ? fmt(s.speed_kmh, 1) : "—";
  $("#max-speed").textContent = live && s.max_speed_kmh !== null ? fmt(s.max_speed_kmh, 1) : "—";
  $("#trim").textContent = live ? fmt(s.trim, 2) : "—";
  const dose = $("#dose");
  // the PLC's dose is shown unless the operator is typing one
  if (document.activeElement !== dose && !dose.dataset.edited) dose.value = live && s.dose_l_m3 ? String(s.dose_l_m3) : "";
  renderAlarms(live ? s.alarms : null);
  const pill = $("#alarm-pill"), count = live ? s.alarms.length : 0;
  pill.hidden = count === 0;
  pill.textContent = count === 1 ? "1 ALARM" : `${count} ALARMS`;
  renderTotals(live ? s.totals_l : null);
  renderFarm(s);
}

// the farm link (sprayer gateway --farm): its state, what waits in the outbox, and the job
function renderFarm(s) {
  const f = s.farm_link;
  $("#farm-panel").hidden = !f || f.state === "off";
  if (!f || f.state === "off") return;
  const waiting = f.backlog === null ? "" : `, ${f.backlog} waiting to be sent`;
  const line = $("#farm-link");
  line.textContent = `Farm link ${f.state}${waiting}` + (f.error ? ` (${f.error})` : "");
  line.className = f.state === "connected" ? "ok" : "warn";
  for (const k of ["block", "product"]) {
    const el = $(`#job-${k}`);
    // the gateway's job is shown unless the operator is typing one
    if (document.activeElement !== el && !el.dataset.edited) el.value = (s.job && s.job[k]) || "";
  }
}

async function sendJob() {
  const msg = $("#job-message");
  const job = {};
  for (const k of ["block", "product"]) job[k] = $(`#job-${k}`).value.trim() || null;
  try {
    const r = await fetchJson("/api/job", {method: "POST", body: JSON.stringify(job),
                                           headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf}});
    msg.textContent = r.ok ? "" : (r.body.error || `refused (${r.status})`);
    if (r.ok) for (const k of ["block", "product"]) delete $(`#job-${k}`).dataset.edited;
    if (r.status === 401) showLogin("login", "Session ended: log in again.");
  } catch (e) {
    msg.textContent = "gateway unreachable: job not sent";
  }
}

function activity(s) {
  const st = new Set(s.status);
  const words = [];
  words.push(st.has("STS_SPRAYING") ? "SPRAYING" : "not spraying");
  if (!st.has("STS_MAIN_SWITCH")) words.push("main switch OFF");
  if (s.mode === "sensor") words.push({lidar: "following LiDAR", map: "following the tree map"}[s.source_active]
                                      || "following optical sensors");
  if (st.has("STS_BELOW_MIN_SPEED") && s.mode === "sensor") words.push("too slow for sensor mode");
  return words.join(" · ");
}

function alarmText(a) {
  const vmax = lastStatus && lastStatus.max_speed_kmh;
  if (a === "ALM_DOSE_SHORT" && vmax) return `Dose cannot be held: at most ${fmt(vmax, 1)} km/h at this pressure`;
  return ALARM_TEXT[a] || a;
}

function renderAlarms(alarms) {
  const items = alarms === null ? [["LINK", "No data from the PLC"]] : alarms.map((a) => [a, alarmText(a)]);
  const key = JSON.stringify(items);
  if (key === shownAlarms) return;      // rebuilt only when it changes: no flicker, nothing to re-read
  shownAlarms = key;
  const ul = $("#alarms");
  ul.replaceChildren();
  if (items.length === 0) {
    const li = document.createElement("li");
    li.className = "none";
    li.textContent = "none";
    ul.appendChild(li);
  }
  for (const [name, text] of items) {
    const li = document.createElement("li");
    li.dataset.name = name;
    li.textContent = text;
    ul.appendChild(li);
  }
}

function renderTotals(totals) {
  const body = $("#totals tbody");
  const modes = totals ? Object.keys(totals) : [];
  if (JSON.stringify(modes) !== shownTotals) {          // one row per mode, made once
    shownTotals = JSON.stringify(modes);
    body.replaceChildren();
    for (const mode of modes) {
      const tr = document.createElement("tr");
      tr.dataset.mode = mode;
      for (const cls of ["name", "left", "right", "both"]) {
        const td = document.createElement("td");
        td.className = cls;
        tr.appendChild(td);
      }
      tr.firstChild.textContent = mode[0].toUpperCase() + mode.slice(1);
      body.appendChild(tr);
    }
  }
  for (const mode of modes) {
    const sides = totals[mode], tr = body.querySelector(`tr[data-mode="${mode}"]`);
    tr.querySelector(".left").textContent = fmt(sides.left, 1);
    tr.querySelector(".right").textContent = fmt(sides.right, 1);
    tr.querySelector(".both").textContent = fmt((sides.left || 0) + (sides.right || 0), 1);
  }
}

async function fetchJson(url, options, timeoutMs = FETCH_TIMEOUT_MS) {
  const ctrl = new AbortController();
  const timer = setTimeout(() => ctrl.abort(), timeoutMs);
  try {
    const r = await fetch(url, {...options, signal: ctrl.signal, cache: "no-store"});
    const body = await r.json();
    return {ok: r.ok, status: r.status, body};
  } finally {
    clearTimeout(timer);
  }
}

async function poll() {
  if (csrf === null) {                    // logged out: the poll stops until the next login
    polling = false;
    return;
  }
  try {
    const r = await fetchJson("/api/status");
    if (r.status === 401) {
      polling = false;
      showLogin("login", "Session ended: log in again.");
      return;
    }
    render(r.ok ? r.body : {link: "down", link_error: r.body.error || `gateway answered ${r.status}`});
  } catch (e) {
    render({link: "down", link_error: "gateway unreachable"});
  }
  setTimeout(poll, POLL_MS);
}

async function send(command) {
  const msg = $("#message");
  try {
    const r = await fetchJson("/api/command", {method: "POST", body: JSON.stringify(command),
                                               headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf}});
    msg.textContent = r.ok ? "" : (r.body.error || `refused (${r.status})`);
    if (r.status === 401) showLogin("login", "Session ended: log in again.");
  } catch (e) {
    msg.textContent = "gateway unreachable: command not sent";
  }
}

// ------------------------------------------------------------ login and first-run setup
let loginMode = "login", setupToken = null;

function showLogin(mode, help) {
  csrf = null;
  loginMode = mode;
  $("#user").hidden = $("#logout").hidden = true;
  $("#login").hidden = false;
  $("#login-title").textContent = mode === "setup" ? "First run: create the admin account" : "Log in";
  $("#login-help").textContent = help || "";
  $("#login-repeat-row").hidden = mode !== "setup";
  $("#login-repeat").required = mode === "setup";
  $("#login-password").autocomplete = mode === "setup" ? "new-password" : "current-password";
  $("#login-submit").textContent = mode === "setup" ? "Create and log in" : "Log in";
  $("#login-submit").disabled = mode === "no-account";
  $("#login-message").textContent = "";
  $("#login-name").focus();
}

function loggedIn(who) {
  csrf = who.csrf;
  $("#login").hidden = true;
  $("#login-password").value = $("#login-repeat").value = "";
  $("#user").textContent = `${who.user} (${who.role})`;
  $("#user").dataset.role = who.role;
  $("#user").hidden = $("#logout").hidden = false;
  document.body.classList.toggle("viewer", who.role === "viewer");
  for (const b of document.querySelectorAll("#controls button, #job-set")) b.disabled = who.role === "viewer";
  if (!polling) {
    polling = true;
    poll();
  }
}

async function submitLogin(ev) {
  ev.preventDefault();
  const msg = $("#login-message");
  const name = $("#login-name").value.trim(), password = $("#login-password").value;
  if (loginMode === "setup" && password !== $("#login-repeat").value) {
    msg.textContent = "the two passwords differ";
    return;
  }
  const url = loginMode === "setup" ? "/api/setup" : "/api/login";
  const body = loginMode === "setup" ? {token: setupToken, name, password} : {name, password};
  try {
    const r = await fetchJson(url, {method: "POST", headers: {"Content-Type": "application/json"},
                                    body: JSON.stringify(body)}, LOGIN_TIMEOUT_MS);
    if (r.ok) {
      if (loginMode === "setup") history.replaceState(null, "", location.pathname);   // the link is spent
      loggedIn(r.body);
    } else {
      msg.textContent = r.body.error || `refused (${r.status})`;
      $("#login-password").value = "";
    }
  } catch (e) {
    msg.textContent = "gateway unreachable";
  }
}

async function logout() {
  try {
    await fetchJson("/api/logout", {method: "POST", headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf},
                                    body: "{}"});
  } finally {
    showLogin("login", "Logged out.");
  }
}

async function start() {
  setupToken = new URLSearchParams(location.hash.slice(1)).get("setup");
  try {
    const r = await fetchJson("/api/session");
    if (r.ok) return loggedIn(r.body);
    if (!r.body.setup) return showLogin("login");
    if (setupToken) return showLogin("setup", "Choose the name and password of the first admin.");
    showLogin("no-account", "No account exists yet: open the one-time setup link the gateway printed on its console.");
  } catch (e) {
    showLogin("login", "gateway unreachable");
  }
}

for (const b of document.querySelectorAll(".mode")) b.addEventListener("click", () => send({mode: b.dataset.mode}));
for (const b of document.querySelectorAll(".source")) b.addEventListener("click", () => send({source: b.dataset.source}));
$("#compensate").addEventListener("click", () => send({compensate: !(lastStatus && lastStatus.compensate)}));
$("#dose-form").addEventListener("submit", (e) => {
  e.preventDefault();
  // a number goes as one; anything else as typed, so the gateway's refusal names it
  const text = $("#dose").value.trim().replace(",", ".");
  const n = Number(text);
  send({dose: text !== "" && Number.isFinite(n) ? n : text});
  delete $("#dose").dataset.edited;
  $("#dose").blur();
});
$("#dose").addEventListener("input", () => { $("#dose").dataset.edited = "1"; });
$("#job-form").addEventListener("submit", (e) => { e.preventDefault(); sendJob(); });
for (const k of ["block", "product"]) $(`#job-${k}`).addEventListener("input", (e) => { e.target.dataset.edited = "1"; });
$("#login-form").addEventListener("submit", submitLogin);
$("#logout").addEventListener("click", logout);
buildBooms(5);
start();
