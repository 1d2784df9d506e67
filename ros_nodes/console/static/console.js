// The operator console page: live charts from the console's WebSocket, buttons to the supervisor.
// Protocol: msgs_py/console_protocol.py. No framework, no build step; uPlot is vendored.
"use strict";

const params = new URLSearchParams(location.search);
const token = params.get("token") || "";
const stats = { samples: 0, frames: 0, states: [], replies: [], lastLatencyS: null, latenciesS: [],
  sampleTimesMs: [], errors: [], ends: [], stale: [], notSent: [], redrawMs: [],
  toConsoleS: [] };
window.consoleStats = stats; // read by the browser test and handy in the devtools

const ENDED = ["done", "fault", "estopped"];
const live = { t: [], stamps: [], series: {} };
let reference = null;
let limits = null;
let durationS = null;
let heartbeatS = 2.0;
let clockMode = "";
let charts = {};
let readOnly = false;
let nextId = 1;
let lastState = "";
let lastStatusMs = 0;
let dirty = false;
let lastRedrawMs = 0;
const pending = {}; // request id -> button name
const MAX_LIVE = 20000;

function el(id) { return document.getElementById(id); }

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

// --- charts ------------------------------------------------------------------------------------

function chartSpec(title, unit, lines) {
  return {
    title: title,
    width: Math.max(320, (el("heave").parentElement.clientWidth / 2) - 24),
    height: 220,
    scales: { x: { time: false, range: () => [0, durationS || 1] } },
    axes: [{ label: "run time (s)" }, { label: unit }],
    legend: { live: false }, // the numbers are in the readouts; hover still shows the cursor
    series: [{ label: "t (s)" }].concat(lines),
  };
}

function line(label, color, dash) {
  const s = { label: label, stroke: color, width: 1.5, spanGaps: true };
  if (dash) s.dash = dash;
  return s;
}

// The live table [t, ...series] and the reference table [t_ref, ...] on one x: uPlot.join
// leaves each curve undefined where the other table has its points (lines span those).
function joined(liveNames, refNames, constants) {
  const liveTable = [live.t.length ? live.t : [0]].concat(
    liveNames.map((name) => (live.t.length ? (live.series[name] || live.t.map(() => null)) : [null])));
  const tables = [liveTable];
  if (reference && refNames.length) {
    tables.push([reference.t_s].concat(refNames.map((name) => reference[name])));
  } else if (refNames.length) {
    tables.push([[0]].concat(refNames.map(() => [null])));
  }
  const data = uPlot.join(tables);
  const n = data[0].length;
  for (const value of constants) data.push(new Array(n).fill(value));
  return data;
}

function chartData(name) {
  const [hMin, hMax] = limits ? limits.heave : [null, null];
  const [pMin, pMax] = limits ? limits.pitch : [null, null];
  if (name === "heave") {
    return joined(["target_heave_m", "setpoint_heave_m", "measured_heave_m"], ["heave_m"], [hMin, hMax]);
  }
  if (name === "pitch") {
    return joined(["target_pitch_rad", "setpoint_pitch_rad", "measured_pitch_rad"], ["pitch_rad"], [pMin, pMax]);
  }
  if (name === "loads") return joined(["moment_x_nm"], ["moment_x_nm"], []);
  return reference ? [reference.t_s, reference.gust_m_s] : [[0], [null]];
}

function buildCharts() {
  for (const c of Object.values(charts)) c.destroy();
  const motion = () => [line("target", "#a77b00"), line("setpoint", "#2f5e9e"),
    line("measured", "#1d7a32"), line("free flight (offline)", "#555", [6, 4]),
    line("stroke min", "#b00020", [2, 4]), line("stroke max", "#b00020", [2, 4])];
  charts = {};
  charts.heave = new uPlot(chartSpec("heave", "m (up)", motion()), chartData("heave"), el("heave"));
  charts.pitch = new uPlot(chartSpec("pitch", "rad (nose up)", motion()), chartData("pitch"), el("pitch"));
  charts.loads = new uPlot(chartSpec("root bending moment Mx (balance)", "N m", [
    line("balance Mx", "#1d7a32"), line("free flight (offline)", "#555", [6, 4]),
  ]), chartData("loads"), el("loads"));
  charts.gust = new uPlot(chartSpec("gust at the wing", "m/s (up)", [
    line("gust (config)", "#2f5e9e", [6, 4]),
  ]), chartData("gust"), el("gust"));
}

function redraw() {
  dirty = false;
  if (!charts.heave) return;
  const begin = performance.now();
  for (const name of ["heave", "pitch", "loads"]) charts[name].setData(chartData(name), false);
  for (const name of ["heave", "pitch", "loads"]) charts[name].redraw(false, true);
  lastRedrawMs = performance.now();
  if (stats.redrawMs.length < 100000) stats.redrawMs.push(lastRedrawMs - begin);
}

function scheduleRedraw() {
  if (dirty) return;
  dirty = true;
  requestAnimationFrame(redraw);
}

// --- frames ------------------------------------------------------------------------------------

function fixed(value, scale, digits) {
  return value === null || value === undefined || !Number.isFinite(value) ? "--" : (value * scale).toFixed(digits);
}

function onSamples(frame) {
  for (let i = 0; i < frame.t_s.length; i++) {
    const t = frame.t_s[i];
    if (live.t.length && t < live.t[live.t.length - 1]) { // a new run: its own axis
      live.t.length = 0;
      live.stamps.length = 0;
      for (const values of Object.values(live.series)) values.length = 0;
    }
    live.t.push(t);
    live.stamps.push(frame.stamp_s ? frame.stamp_s[i] : t);
    for (const [name, values] of Object.entries(frame.series)) {
      (live.series[name] = live.series[name] || []).push(values[i]);
    }
  }
  if (live.t.length > MAX_LIVE) {
    const drop = live.t.length - MAX_LIVE;
    live.t.splice(0, drop);
    live.stamps.splice(0, drop);
    for (const values of Object.values(live.series)) values.splice(0, drop);
  }
  stats.samples += frame.t_s.length;
  const stamps = frame.stamp_s || [];
  const stamp = stamps[stamps.length - 1];
  if (clockMode === "realtime" && Number.isFinite(stamp)) { // wall time: balance stamp to the page
    stats.lastLatencyS = Date.now() / 1000 - stamp;
    if (stats.latenciesS.length < 100000) stats.latenciesS.push(stats.lastLatencyS);
    if (Number.isFinite(frame.sent_s) && stats.toConsoleS.length < 100000) {
      stats.toConsoleS.push(frame.sent_s - stamp); // balance stamp to the console's send
    }
  }
  if (stats.sampleTimesMs.length < 100000) stats.sampleTimesMs.push(performance.now());
  const last = (name) => { const v = frame.series[name]; return v ? v[v.length - 1] : null; };
  el("ro-heave").textContent = fixed(last("measured_heave_m"), 1000, 1);
  el("ro-pitch").textContent = fixed(last("measured_pitch_rad"), 180 / Math.PI, 2);
  el("ro-mx").textContent = fixed(last("moment_x_nm"), 1, 1);
  el("ro-fz").textContent = fixed(last("force_z_n"), 1, 1);
  el("ro-target").textContent = fixed(last("target_heave_m"), 1000, 1);
  showClock(frame.t_s[frame.t_s.length - 1]);
  scheduleRedraw();
}

function showClock(t) {
  if (!Number.isFinite(t)) return;
  el("elapsed").textContent = Math.max(0, t).toFixed(1);
  el("remaining").textContent = durationS === null ? "--" : Math.max(0, durationS - t).toFixed(1);
}

function lamp(id, level, text) { // level: "ok", "warn", "alarm", "off"
  const item = el(`lamp-${id}`);
  item.className = `lamp ${level}`;
  if (text !== undefined) item.dataset.text = text;
}

function valueOf(values, pattern) {
  for (const [key, v] of Object.entries(values)) if (pattern.test(key)) return v;
  return null;
}

const UNITS = [[/_pct$/, "%"], [/_ms$/, "ms"], [/_s$/, "s"], [/_hz$/, "Hz"], [/_nm$/, "N m"],
  [/_n$/, "N"], [/_m$/, "m"], [/_rad$/, "rad"], [/_deg$/, "deg"], [/_m_s$/, "m/s"]];

function unitOf(key) {
  for (const [pattern, unit] of UNITS) if (pattern.test(key)) return unit;
  return "";
}

function shortNumber(text) {
  const number = Number(text);
  if (text === "" || !Number.isFinite(number) || /^(true|false)$/i.test(text)) return text;
  if (Number.isInteger(number) && Math.abs(number) < 1e9) return String(number);
  return Math.abs(number) >= 1e-3 && Math.abs(number) < 1e6 ? number.toPrecision(4) : number.toExponential(3);
}

function onStatus(frame) {
  lastStatusMs = performance.now();
  lamp("link", "ok"); // heard: the page's own watchdog of the console (below) is satisfied
  const stale = frame.stale || [];
  const supervisorSilent = stale.includes("supervisor");
  const state = el("state");
  let shown = frame.state;
  let reason = frame.reason || "";
  if (supervisorSilent) {
    const age = frame.supervisor_age_s;
    reason = (age === null ? "supervisor not heard yet" : `supervisor not heard for ${age.toFixed(1)} s`) +
      ` (last state ${frame.state}): the console lost the graph or the supervisor died`;
    shown = "lost";
  }
  state.textContent = shown;
  state.className = "state " + shown + (stale.length ? " stale" : "");
  el("reason").textContent = reason;
  if (stats.states[stats.states.length - 1] !== frame.state) stats.states.push(frame.state);
  if (ENDED.includes(frame.state) && frame.reported_state === frame.state && frame.reason &&
      !stats.ends.some((e) => e.state === frame.state && e.stamp_s === frame.stamp_s)) {
    stats.ends.push({ state: frame.state, reason: frame.reason, stamp_s: frame.stamp_s,
      page_s: Date.now() / 1000 });
  }
  if (stale.length && stats.stale.length < 1000) stats.stale.push({ stale: stale, page_s: Date.now() / 1000 });
  const nodes = frame.nodes || {};
  const rows = Object.entries(nodes).sort().map(([name, n]) =>
    `<tr class="${n.stale ? "stale" : ""}"><td>${esc(name)}</td>` +
    `<td class="level-${n.level}">${esc(n.message)}</td>` +
    `<td class="${n.stale ? "level-2" : ""}">${n.age_s.toFixed(1)} s ago</td></tr>`);
  el("nodes").tBodies[0].innerHTML = rows.join("");
  const values = frame.values || {};
  const wanted = /(rate|skipped|latency|late|ticks|estimate|delay|gain|monitor|energy|tracking)/;
  const shownValues = Object.entries(values).filter(([k]) => wanted.test(k) && !/fidelity_/.test(k)).sort();
  el("values").tBodies[0].innerHTML = shownValues.map(([k, v]) =>
    `<tr><td>${esc(k)}</td><td>${esc(shortNumber(v))} ${esc(unitOf(k))}</td></tr>`).join("");
  const fidelity = Object.entries(values).filter(([k]) => /(^|\.)fidelity_/.test(k)).sort();
  el("ro-fidelity").innerHTML = fidelity.length ? fidelity.map(([k, v]) => {
    const key = k.replace(/^.*fidelity_/, "");
    return `<span class="fig">${esc(key)} <b>${esc(shortNumber(v))}</b> ${esc(unitOf(k))}</span>`;
  }).join(" ") : "--";
  // lamps
  lamp("supervisor", supervisorSilent ? "alarm" : (frame.supervisor_age_s === null ? "off" : "ok"));
  lamp("data", stale.includes("data") ? "alarm" : (frame.state === "running" ? "ok" : "off"));
  // the synchronisation monitor reports on the model's diagnostics (tracking_*, energy_lag_*)
  const model = nodes.aeroelastic_model;
  const tracking = valueOf(values, /\.(tracking_|energy_lag_)/) !== null;
  const outOfSync = model && model.level >= 2 && /sync|unstable/.test(model.message);
  lamp("monitor", outOfSync ? "alarm" : tracking ? "ok" : "off");
  // the envelope guard is the setpoint publisher's: its fault value, its level
  const guardFault = values["setpoint_publisher.fault"];
  const setpoint = nodes.setpoint_publisher;
  const guardTripped = (guardFault && !/^(|none|false)$/i.test(guardFault)) || (setpoint && setpoint.level >= 2);
  lamp("guard", guardTripped ? "alarm" : setpoint ? "ok" : "off");
  const watchdog = frame.state === "fault" &&
    /stale|timeout|not heard|missing|died|exited|lost/i.test(frame.reason || "");
  lamp("watchdogs", watchdog || stale.some((s) => s !== "data") ? "alarm" : Object.keys(nodes).length ? "ok" : "off");
  lamp("stale", stale.length ? "alarm" : "ok");
  el("stale-text").textContent = stale.length ? `stale: ${stale.join(", ")}` : "";
  const ended = ENDED.includes(frame.state);
  if (frame.state !== lastState) {
    if (ended || !lastState) loadRuns();
    lastState = frame.state;
  }
  enableButtons(frame.state);
  if (durationS !== null && ended) el("remaining").textContent = "0.0";
}

// Buttons by state: arm when idle, start when armed, stop when armed or running, E-STOP always.
const ENABLED_IN = { arm: ["idle"], start: ["armed"], stop: ["armed", "running"] };

function enableButtons(state) {
  for (const b of document.querySelectorAll("#buttons button")) {
    const states = ENABLED_IN[b.dataset.command];
    b.disabled = b.id !== "estop" && (readOnly || !states || !states.includes(state));
  }
}

function alarmBeside(command, level, text) {
  const item = el(`${command}-alarm`);
  item.className = `alarm ${level}`;
  item.textContent = text;
}

function onReply(frame) {
  stats.replies.push(frame);
  const item = document.createElement("li");
  item.textContent = `${frame.command}: ${frame.ok ? "ok" : "refused"}: ${frame.message}`;
  if (!frame.ok) item.className = "level-2";
  el("replies").prepend(item);
  delete pending[frame.id];
  alarmBeside(frame.command, frame.ok ? "ok" : "refused", frame.ok ? "ok" : `refused: ${frame.message}`);
}

function send(command) {
  if (!socket || socket.readyState !== WebSocket.OPEN) {
    stats.notSent.push(command);
    alarmBeside(command, "refused", "not sent: the console is disconnected");
    return;
  }
  const id = nextId++;
  pending[id] = command;
  alarmBeside(command, "pending", "sent");
  socket.send(JSON.stringify({ type: "command", command: command, id: id, token: token }));
}

for (const button of document.querySelectorAll("#buttons button")) {
  button.addEventListener("click", () => {
    const question = button.dataset.confirm;
    if (question && !window.confirm(question)) return; // arm and start ask; stop and e-stop never
    send(button.dataset.command);
  });
}

// --- earlier runs: the list is rebuilt only when it changes -------------------------------------

let runsShown = "";
async function loadRuns() {
  try {
    const text = await (await fetch("/api/runs")).text();
    if (text === runsShown) return;
    runsShown = text;
    const runs = JSON.parse(text);
    el("runs").innerHTML = runs.map((r) =>
      `<li><a href="#" data-run="${esc(r.name)}">${esc(r.name)}</a> ${esc(r.state)}</li>`).join("");
    for (const a of el("runs").querySelectorAll("a")) {
      a.addEventListener("click", (e) => { e.preventDefault(); showRun(runs.find((r) => r.name === a.dataset.run)); });
    }
  } catch (e) { stats.errors.push(String(e)); }
}

async function showRun(run) {
  const parts = [`<h3>${esc(run.name)}</h3>`];
  if (run.summary) {
    const summary = await (await fetch(`/runs/${encodeURIComponent(run.name)}/summary.json`)).text();
    parts.push(`<pre>${esc(summary)}</pre>`);
  }
  for (const plot of run.plots) {
    parts.push(`<img alt="${esc(plot)}" src="/runs/${encodeURIComponent(run.name)}/${encodeURIComponent(plot)}">`);
  }
  el("run-detail").innerHTML = parts.join("");
}

// --- the socket --------------------------------------------------------------------------------

function disconnected(why) {
  const state = el("state");
  state.textContent = "disconnected";
  state.className = "state disconnected stale";
  el("reason").textContent = why;
  lamp("link", "alarm");
  lamp("stale", "alarm");
}

let socket = null;
function connect() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` +
    (token ? `?token=${encodeURIComponent(token)}` : "");
  socket = new WebSocket(url);
  socket.onopen = () => lamp("link", "ok");
  socket.onmessage = (event) => {
    const frame = JSON.parse(event.data);
    stats.frames++;
    if (frame.type === "hello") {
      reference = frame.reference;
      limits = frame.limits;
      readOnly = frame.read_only;
      clockMode = frame.clock;
      durationS = frame.duration_s;
      if (frame.heartbeat_s) heartbeatS = frame.heartbeat_s;
      el("mode").textContent = `${frame.mode}, ${frame.clock} clock` +
        (durationS ? `, ${durationS} s` : "");
      const banner = el("banner");
      banner.hidden = !readOnly;
      banner.textContent = readOnly ? "read-only: this console needs its token to send commands" : "";
      enableButtons(lastState);
      buildCharts();
    } else if (frame.type === "samples") onSamples(frame);
    else if (frame.type === "status") onStatus(frame);
    else if (frame.type === "reply") onReply(frame);
    else if (frame.type === "error") stats.errors.push(frame.message);
  };
  socket.onclose = () => {
    disconnected("the console's socket is closed; reconnecting");
    for (const [id, command] of Object.entries(pending)) {
      alarmBeside(command, "refused", "no answer: the console disconnected");
      delete pending[id];
    }
    setTimeout(connect, 1000);
  };
}

// The console sends a status frame at least every 0.2 s: silence beyond the heartbeat is an alarm.
setInterval(() => {
  if (socket && socket.readyState === WebSocket.OPEN && lastStatusMs &&
      performance.now() - lastStatusMs > heartbeatS * 1000) {
    lamp("link", "alarm");
    lamp("stale", "alarm");
    el("stale-text").textContent = `stale: the console not heard for ${((performance.now() - lastStatusMs) / 1000).toFixed(1)} s`;
  }
}, 250);
setInterval(loadRuns, 2000); // a run's summary and plots appear after it ends
connect();
