// deadtime app: the page's controls, its WebSocket to the server, and the plots.
// Every change sends the whole page state ("evaluate"); the server computes only
// the newest one. window.deadtime exposes state the browser tests read.
"use strict";

const START = JSON.parse(document.getElementById("start").textContent);
const $ = (id) => document.getElementById(id);
const state = {
  ws: null, session: null, structures: {}, seq: 0, shown: 0, sentAt: {},
  latencies: [], pins: [], last: null, convergence: [], tuning: false, errors: [],
  progressShown: [], limits: {}, refused: null,
};
window.deadtime = state;

const SCENARIO = ["t_final", "dt", "reference", "reference_time", "disturbance",
                  "disturbance_time", "u_min", "u_max", "noise_std"];
const fmt = (x, digits = 5) => (x === null || x === undefined) ? "–"
  : (Math.abs(x) === Infinity ? (x > 0 ? "∞" : "−∞") : Number(x).toPrecision(digits));

// ------------------------------------------------------------------ controls

function buildGains(key, gains) {
  const info = state.structures[key];
  const box = $("gains");
  box.replaceChildren();
  for (const name of info.gains) {
    const [lo, hi] = info.bounds[name] || [0, 1];
    const value = gains[name] ?? 0;
    const row = document.createElement("div");
    row.className = "gain";
    row.innerHTML = `<span class="name">${name}</span>
      <input type="range" id="slider-${name}" step="any">
      <input type="number" id="gain-${name}" step="any">
      <label title="hold this gain fixed while tuning"><input type="checkbox" id="fix-${name}"> fix</label>
      <div class="error" data-error-for="gain:${name}" style="grid-column: 1 / -1"></div>`;
    box.appendChild(row);
    const slider = $(`slider-${name}`), field = $(`gain-${name}`);
    slider.min = Math.min(lo, value); slider.max = Math.max(hi, value);
    slider.step = (slider.max - slider.min) / 1000 || 0.001;
    slider.value = value; field.value = value;
    slider.addEventListener("input", () => { field.value = slider.value; changed(); });
    field.addEventListener("input", () => {
      const x = Number(field.value);
      if (field.value !== "" && Number.isFinite(x)) {
        if (x < slider.min) slider.min = x;
        if (x > slider.max) slider.max = x;
        slider.value = x;
      }
      changed();
    });
    $(`fix-${name}`).addEventListener("change", changed);
  }
  $("predictor").hidden = !info.predictor;
  $("filter").hidden = !info.filter;
}

function setGains(gains) {
  for (const [name, value] of Object.entries(gains)) {
    const slider = $(`slider-${name}`), field = $(`gain-${name}`);
    if (!field) continue;
    if (value < Number(slider.min)) slider.min = value;
    if (value > Number(slider.max)) slider.max = value;
    slider.value = value; field.value = value;
  }
}

function page() {
  const key = $("structure").value;
  const gains = {}, fixed = {};
  for (const name of state.structures[key].gains) {
    const text = $(`gain-${name}`).value;
    gains[name] = text;
    if ($(`fix-${name}`).checked) fixed[name] = Number(text);
  }
  const scenario = {};
  for (const id of SCENARIO) scenario[id] = $(id).value;
  scenario.delay_profile = $("delay_profile").value;
  return {
    plant: $("plant").value, structure: key, gains, fixed,
    model: $("model").value, model_delay: $("model_delay").value, fr: $("fr").value,
    derivative: $("derivative").value, filter_n: $("filter_n").value,
    scenario, w1: $("w1").value, w2: $("w2").value, delay_range: $("delay_range").value,
    ms_max: $("ms_max").value,
  };
}

function clearErrors() {
  document.querySelectorAll("[data-error-for]").forEach((e) => { e.textContent = ""; });
  document.querySelectorAll("input.invalid").forEach((e) => e.classList.remove("invalid"));
  $("page-error").hidden = true;
}

function showError(field, message) {
  state.errors.push({ field, message });
  let target = document.querySelector(`[data-error-for="${CSS.escape(field)}"]`);
  if (!target && SCENARIO.concat(["delay_profile", "weights", "noise"]).includes(field)) {
    target = document.querySelector('[data-error-for="scenario"]');
  }
  const input = $(field.startsWith("gain:") ? `gain-${field.slice(5)}` : field);
  if (input && input.tagName === "INPUT") input.classList.add("invalid");
  if (target) { target.textContent = message; return; }
  $("page-error").textContent = message;
  $("page-error").hidden = false;
}

function send(message) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(message));
}

function changed() {
  state.seq += 1;
  state.sentAt[state.seq] = performance.now();
  send({ type: "evaluate", seq: state.seq, page: page() });
}

// ------------------------------------------------------------------ results

const LAYOUT = { margin: { l: 50, r: 10, t: 26, b: 36 }, font: { size: 11 },
                 legend: { orientation: "h", y: 1.12 }, uirevision: "keep" };
const CONFIG = { displaylogo: false, responsive: true };

function drawResponse(data) {
  const r = data.response;
  const traces = [
    { x: r.t, y: r.r, name: "r", line: { color: "#888", dash: "dot", width: 1 } },
    { x: r.t, y: r.y, name: "y", line: { color: "#1f6fb2", width: 2 } },
  ];
  // the same loop at the ends of the "robust over delays" range, as it is tuned for them
  const ends = (data.range_ends || []).map((e) => ({
    ...e, name: e.label + (e.diverged ? " diverged" : ` F ${fmt(e.F, 4)}`) }));
  ends.forEach((e, i) => traces.push({ x: r.t, y: e.y, name: e.name,
                                       line: { color: ["#7fb0dc", "#0b3d6b"][i % 2], width: 1 } }));
  state.pins.forEach((p, i) => traces.push({ x: p.t, y: p.y, name: `pinned ${i + 1} (F ${fmt(p.F, 4)})`,
                                             line: { dash: "dash", width: 1.5 } }));
  const yPlot = Plotly.react("plot-y", traces, { ...LAYOUT, title: { text: "output", x: 0.02 },
                                                 xaxis: { title: { text: "t [s]" } } }, CONFIG);
  const uTraces = [{ x: r.t, y: r.u, name: "u", line: { color: "#b35a1f", width: 1.5 } }];
  ends.forEach((e, i) => uTraces.push({ x: r.t, y: e.u, name: e.name,
                                        line: { color: ["#e0a070", "#6b300b"][i % 2], width: 1 } }));
  state.pins.forEach((p, i) => uTraces.push({ x: p.t, y: p.u, name: `pinned ${i + 1}`,
                                              line: { dash: "dash", width: 1 } }));
  Plotly.react("plot-u", uTraces, { ...LAYOUT, title: { text: "controller output", x: 0.02 } }, CONFIG);
  return yPlot;
}

function drawBode(data) {
  const b = data.bode, m = data.robustness;
  const shapes = [];
  const mark = (w, color) => shapes.push({ type: "line", xref: "x", yref: "paper", x0: w, x1: w,
                                           y0: 0, y1: 1, line: { color, dash: "dot", width: 1 } });
  if (m.gain_crossover) mark(m.gain_crossover, "#1a7f37");
  if (m.phase_crossover) mark(m.phase_crossover, "#b3261e");
  Plotly.react("plot-bode", [
    { x: b.w, y: b.mag_db, name: "|L| dB", yaxis: "y" },
    { x: b.w, y: b.phase_deg, name: "∠L °", yaxis: "y2" },
  ], { ...LAYOUT, title: { text: "loop L(jω) at the plant input", x: 0.02 }, shapes,
       xaxis: { type: "log", anchor: "y2", title: { text: "ω [rad/s]" } },
       yaxis: { title: { text: "dB" }, domain: [0.55, 1] },
       yaxis2: { title: { text: "deg" }, domain: [0, 0.45] },
       annotations: [{ xref: "paper", yref: "paper", x: 1, y: 1.08, showarrow: false,
                       text: "green: gain crossover · red: phase crossover", font: { size: 10 } }] },
  CONFIG);
}

function drawConvergence() {
  const c = state.convergence;
  Plotly.react("plot-conv", [{ x: c.map((p) => p.nfev), y: c.map((p) => p.best), mode: "lines+markers",
                               name: "best F" }],
               { ...LAYOUT, title: { text: "tuning: best F so far", x: 0.02 },
                 xaxis: { title: { text: "evaluations" } }, yaxis: { type: "log" } }, CONFIG);
}

function showResult(data) {
  state.last = data;
  const F = $("F");
  F.textContent = fmt(data.F, 8) + (data.diverged ? " (diverged)" : "");
  F.dataset.value = String(data.F);
  $("iae").textContent = fmt(data.metrics.iae);
  $("iau").textContent = fmt(data.metrics.iau);
  $("overshoot").textContent = data.metrics.overshoot === null ? "–" : `${fmt(data.metrics.overshoot, 3)} %`;
  $("settling").textContent = data.metrics.settling_time === null ? "–" : `${fmt(data.metrics.settling_time, 4)} s`;
  const m = data.robustness;
  $("gm").textContent = m.gain_margin === null ? "∞" : fmt(m.gain_margin, 3);
  $("pm").textContent = m.phase_margin === null ? "∞" : `${fmt(m.phase_margin, 3)}°` +
    (m.gain_crossings > 1 ? ` (${m.gain_crossings} crossovers)` : "");
  $("dm").textContent = m.delay_margin === null ? "∞" : `${fmt(m.delay_margin, 4)} s`;
  $("ms").textContent = fmt(m.ms, 3);
  $("interval").textContent = m.interval ? `[${fmt(m.interval[0], 4)}, ${m.interval[1] === null ? "∞" : fmt(m.interval[1], 4)}] s`
    : (m.nominal_stable === false ? "unstable at the nominal delay" : "n/a");
  $("summary").textContent = m.summary;
  drawBode(data);
  return drawResponse(data);
}

// ------------------------------------------------------------------ the socket

function onMessage(event) {
  const msg = JSON.parse(event.data);
  switch (msg.type) {
    case "refused":  // the server's limit of open tabs: say so, serve nothing
      state.refused = msg.message;
      $("page-error").textContent = msg.message;
      $("page-error").hidden = false;
      $("status").textContent = "not connected"; $("status").className = "status bad";
      break;
    case "hello": {
      state.session = msg.session;
      state.structures = msg.structures;
      state.limits = msg.limits || {};
      $("structure").replaceChildren(...Object.entries(msg.structures).map(([k, v]) => new Option(`${k} — ${v.title}`, k)));
      $("optimizer").replaceChildren(...msg.optimizers.map((o) => new Option(o, o)));
      $("structure").value = START.structure;
      $("plant").value = START.plant;
      buildGains(START.structure, START.gains);
      $("status").textContent = "connected"; $("status").className = "status ok";
      changed();
      break;
    }
    case "evaluated": {
      if (msg.seq < state.shown) break;
      state.shown = msg.seq;
      clearErrors();
      $("results").classList.remove("stale");
      const sent = state.sentAt[msg.seq];
      showResult(msg).then(() => {
        if (sent !== undefined) state.latencies.push(performance.now() - sent);
        document.body.dataset.shown = String(msg.seq);
      });
      for (const k of Object.keys(state.sentAt)) if (Number(k) <= msg.seq) delete state.sentAt[k];
      break;
    }
    case "invalid":
      if (msg.seq !== null && msg.seq !== undefined) {
        if (msg.seq < state.shown) break;
        state.shown = msg.seq;
        clearErrors();
        $("results").classList.add("stale");  // what is drawn is the last valid loop
        document.body.dataset.shown = String(msg.seq);
      }
      showError(msg.field, msg.message);
      break;
    case "start":
      buildGains($("structure").value, msg.gains);
      changed();
      break;
    case "identified":
      $("id-summary").textContent = msg.summary;
      $("plant").value = msg.plant;
      $("delay_range").value = msg.delay_range;
      $("catalog").value = "";
      newStructureOrPlant();
      break;
    case "designing":
      $("design").disabled = true; $("tune").disabled = true; $("cancel").disabled = false;
      $("design-status").textContent = "designing: every structure tuned at the Ms target " +
        "and checked across the fit's uncertainty (about a minute)…";
      $("design-result").textContent = "";
      break;
    case "designed":
      designEnded("");
      $("id-summary").textContent = msg.summary;
      $("plant").value = msg.plant;
      $("delay_range").value = msg.delay_range;
      $("catalog").value = "";
      showDesign(msg);
      if (msg.use) {  // the recommended controller, as designed, into the page
        $("structure").value = msg.use.structure;
        $("derivative").value = msg.use.derivative;
        $("filter_n").value = msg.use.filter_n;
        $("model").value = msg.use.model;
        $("model_delay").value = "";
        $("fr").value = msg.use.fr;
        buildGains(msg.use.structure, msg.use.gains);
        changed();
      } else {
        newStructureOrPlant();
      }
      break;
    case "tuning":
      state.tuning = true;
      state.convergence = [];
      state.progressShown = [];
      $("progress").max = msg.total; $("progress").value = 0;
      $("tune").disabled = true; $("cancel").disabled = false;
      $("tune-status").textContent = "tuning…";
      drawConvergence();
      break;
    case "progress":
      $("progress").value = msg.nit;
      state.progressShown.push(msg.nit);
      state.convergence.push(msg);
      $("tune-status").textContent = `iteration ${msg.nit} of ${msg.total}: best F ${fmt(msg.best, 6)} after ${msg.nfev} evaluations`;
      drawConvergence();
      break;
    case "tuned":
      tuningEnded(`tuned: F = ${fmt(msg.F, 8)}` + ($("delay_range").value.trim()
        ? " (the worst case over the delay range; the cards show the nominal delay, the plot its ends too)" : "")
        + ` — ${msg.message}`);
      setGains(msg.gains);
      $("dl-result").classList.remove("disabled");
      changed();
      break;
    case "cancelled":
      tuningEnded("cancelled");
      designEnded("");
      break;
    case "tune_error":
      tuningEnded("");
      designEnded("");
      showError(msg.field === "page" ? "tuning" : msg.field, msg.message);
      if (msg.field !== "tuning") showError("tuning", msg.message);
      break;
    default:
      break;
  }
}

function designEnded(text) {
  $("design").disabled = false; $("tune").disabled = false; $("cancel").disabled = true;
  $("design-status").textContent = text;
}

function showDesign(msg) {
  const box = $("design-result");
  box.textContent = "";
  const head = document.createElement("p");
  head.id = "design-pick";
  head.textContent = msg.pick ? `recommended: ${msg.pick}` : "no structure meets the rule";
  box.appendChild(head);
  for (const line of msg.words) {
    const p = document.createElement("p");
    p.textContent = line;
    box.appendChild(p);
  }
  const table = document.createElement("table");
  table.id = "design-table";
  const header = table.insertRow();
  for (const h of ["structure", "qualifies", "worst-case IAE", "worst-case Ms", "delays [s]", "why not"]) {
    const th = document.createElement("th"); th.textContent = h; header.appendChild(th);
  }
  for (const r of msg.rows) {
    const row = table.insertRow();
    const interval = r.interval ? `${fmt(r.interval[0], 4)}–${fmt(r.interval[1], 4)}` : "";
    for (const v of [r.structure, r.qualifies ? "yes" : "no",
                     r.worst === null ? "" : fmt(r.worst, 4),
                     r.ms_worst === null ? "" : fmt(r.ms_worst, 3), interval, r.why_not]) {
      row.insertCell().textContent = v;
    }
  }
  box.appendChild(table);
  const links = document.createElement("div");
  links.className = "downloads";
  for (const name of msg.pick ? ["design.html", "design-controller.json"] : ["design.html"]) {
    const a = document.createElement("a");
    a.textContent = name;
    a.href = `/download/${state.session}/${name}`;
    a.download = name;
    links.appendChild(a);
  }
  box.appendChild(links);
}

function tuningEnded(text) {
  state.tuning = false;
  $("tune").disabled = false; $("cancel").disabled = true;
  $("tune-status").textContent = text;
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  state.ws = ws;
  ws.onmessage = onMessage;
  ws.onclose = (event) => {
    if (state.refused) return;  // the reason is on the page already
    const why = { 1008: "refused by the server (open the URL deadtime app printed, with its token)",
                  1009: "a message too large for the server" }[event.code];
    $("status").textContent = why ? `disconnected: ${why} — reload the page` : "disconnected — reload the page";
    $("status").className = "status bad";
  };
}

function newStructureOrPlant() {
  send({ type: "start", page: page() });
}

// ------------------------------------------------------------------ wiring

$("catalog").addEventListener("change", () => {
  if ($("catalog").value) { $("plant").value = $("catalog").value; newStructureOrPlant(); }
});
$("plant").addEventListener("change", newStructureOrPlant);
$("plant").addEventListener("input", changed);
$("structure").addEventListener("change", newStructureOrPlant);
for (const id of [...SCENARIO, "delay_profile", "w1", "w2", "model", "model_delay", "fr", "filter_n",
                  "delay_range", "ms_max"]) {
  $(id).addEventListener("input", changed);
}
$("derivative").addEventListener("change", changed);
$("tune").addEventListener("click", () => {
  clearErrors();
  send({ type: "tune", page: page(), optimizer: $("optimizer").value,
         iterations: $("iterations").value, pop_size: $("pop_size").value,
         seed: $("seed").value, delay_range: $("delay_range").value });
});
$("cancel").addEventListener("click", () => send({ type: "cancel" }));
$("pin").addEventListener("click", () => {
  if (!state.last) return;
  const r = state.last.response;
  state.pins.push({ t: r.t, y: r.y, u: r.u, F: state.last.F });
  drawResponse(state.last);
});
$("unpin").addEventListener("click", () => { state.pins = []; if (state.last) drawResponse(state.last); });
// The chosen CSV record's text, or null (the reason shown under the field).
async function chosenRecord(command) {
  const file = $("csv").files[0];
  if (!file) { showError("csv", "choose a CSV file first"); return null; }
  const limit = state.limits.max_upload_bytes;
  if (limit && file.size > limit) {
    showError("csv", `the file is ${(file.size / 1e6).toFixed(1)} MB; this app reads records ` +
              `up to ${limit / 1e6} MB (deadtime app --max-upload-mb, or deadtime ${command})`);
    return null;
  }
  return file.text();
}
for (const command of ["identify", "design"]) {
  $(command).addEventListener("click", async () => {
    const csv = await chosenRecord(command);
    if (csv === null) return;
    send({ type: command, csv, model: $("id-model").value,
           initial: $("id-transient").checked ? "estimate" : "steady",
           ...(command === "design" ? { ms: $("design_ms").value } : {}) });
  });
}
document.querySelectorAll(".downloads a").forEach((a) => {
  a.addEventListener("click", (event) => {
    if (!state.session) { event.preventDefault(); return; }
    a.href = `/download/${state.session}/${a.dataset.name}`;
    a.download = a.dataset.name;
  });
});

drawConvergence();
connect();
