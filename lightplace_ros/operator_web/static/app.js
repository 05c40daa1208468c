// The operator page: follows the server's state (server-sent events) and answers requests.
// Plain JS, no build step. Coordinates: metres in the grid frame; the SVG is in centimetres,
// y flipped so that the map's top row is the largest y, as the terminal prompt draws it.
"use strict";
const TOKEN = document.querySelector('meta[name="lightplace-token"]').content;
const S = 100;                     // SVG units per metre
const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
let world = null, state = null, received = 0, placing = 0, events = null;

function el(name, attrs, parent) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}
const sx = (x) => (x - world.origin[0]) * S;
const sy = (y) => (world.origin[1] + world.ny * world.spacing - y) * S;
const centre = (cell) => [world.origin[0] + ((cell % world.nx) + 0.5) * world.spacing,
                          world.origin[1] + (Math.floor(cell / world.nx) + 0.5) * world.spacing];

// the fixed light scale of the maps (conversions.grid_to_msg): 0..98 dark blue to pale yellow
function shade(v) {
  const t = Math.max(0, Math.min(1, v / 98));
  const a = [32, 48, 90], b = [255, 240, 150];
  return `rgb(${a.map((c, i) => Math.round(c + t * (b[i] - c))).join(",")})`;
}

function drawMap() {
  const svg = $("map");
  svg.innerHTML = "";
  const w = world.nx * world.spacing * S, h = world.ny * world.spacing * S;
  svg.setAttribute("viewBox", `-4 -4 ${w + 8} ${h + 8}`);
  const layer = document.querySelector('input[name="layer"]:checked').value;
  const values = state && state.mission.maps[layer];
  const d = world.spacing * S;
  for (let cell = 0; cell < world.nx * world.ny; cell++) {
    const [x, y] = centre(cell);
    const free = world.free[cell];
    let fill = free ? "#eee" : "#555";
    if (free && values && values[cell] >= 0 && values[cell] <= 98) fill = shade(values[cell]);
    el("rect", {x: sx(x) - d / 2, y: sy(y) - d / 2, width: d, height: d, fill,
                stroke: "#fff", "stroke-width": 1}, svg);
  }
  for (const ob of world.obstacles) {
    if (ob.box) {
      const [cx, cy, bw, bh] = ob.box;
      el("rect", {x: sx(cx - bw / 2), y: sy(cy + bh / 2), width: bw * S, height: bh * S,
                  fill: "#444", opacity: 0.85, class: "obstacle"}, svg);
    } else {
      const [cx, cy, r] = ob.circle;
      el("circle", {cx: sx(cx), cy: sy(cy), r: r * S, fill: "#444", opacity: 0.85,
                    class: "obstacle"}, svg);
    }
  }
  if (!state) return;
  const m = state.mission;
  for (const cell of m.measured) {
    const [x, y] = centre(cell);
    el("circle", {cx: sx(x), cy: sy(y), r: 3, fill: "#06c", class: "measured"}, svg);
  }
  if (m.route.length > 1) {
    el("polyline", {points: m.route.map((c) => centre(c)).map(([x, y]) => `${sx(x)},${sy(y)}`)
                      .join(" "), fill: "none", stroke: "#06c", "stroke-width": 3,
                    opacity: 0.6, class: "route"}, svg);
  }
  if (m.robot_cell !== null) {
    const [x, y] = centre(m.robot_cell);
    el("circle", {cx: sx(x), cy: sy(y), r: d * 0.33, fill: "#06c", stroke: "#fff",
                  "stroke-width": 3, id: "robot"}, svg);
    el("text", {x: sx(x), y: sy(y) + 5, "text-anchor": "middle", "font-size": 14,
                fill: "#fff"}, svg).textContent = "R";
  }
  const req = state.request;
  if (!req) return;
  for (const light of req.lights) {
    const g = el("g", {class: "light", "data-number": light.number}, svg);
    el("circle", {cx: sx(light.x), cy: sy(light.y), r: d * 0.36, fill: "#ffd21a",
                  stroke: light.number === placing ? "#06c" : "#333",
                  "stroke-width": light.number === placing ? 6 : 2}, g);
    el("text", {x: sx(light.x), y: sy(light.y) + 7, "text-anchor": "middle",
                "font-size": 20, "font-weight": "bold", fill: "#000"}, g)
      .textContent = light.number;
  }
}

function missionLine(m) {
  const names = Object.keys(m.paused);
  if (names.length)
    return ["paused: " + names.map((n) => `${n}: ${m.paused[n]}`).join("; "), true];
  const left = m.reconfigurations_left === null ? "unlimited"
    : `${m.reconfigurations_left}`;
  let what;
  if (m.survey_stop > 0) what = `survey: stop ${m.survey_stop} measured`;
  else if (m.step >= m.steps) what = `mission done: step ${m.step} of ${m.steps}`;
  else what = `step ${m.step} of ${m.steps}`;
  if (state.request) what = `waiting for the operator (${what})`;
  else if (m.survey_stop === 0 && m.step < m.steps) what = `running: ${what}`;
  return [`${what}; re-placements left: ${left}`, false];
}

function render() {
  const [line, paused] = missionLine(state.mission);
  $("mission").textContent = line;
  $("mission").className = paused ? "paused" : "";
  const req = state.request;
  $("request").hidden = !req;
  $("idle").hidden = !!req;
  $("last").textContent = state.last || "no request open: the lights stay as they are";
  if (!req) placing = 0;
  $("hint").hidden = !placing;
  if (placing) $("hint").textContent = `tap the map where light ${placing} really stands`;
  if (req) {
    $("request-title").textContent =
      `Configuration ${req.config_id} (step ${req.step}): place ${req.lights.length} lights`;
    $("confirm").textContent = `Confirm configuration ${req.config_id}: all lights stand as shown`;
    $("confirm").dataset.config = req.config_id;
    $("confirm").dataset.step = req.step;
    const list = $("lights");
    list.innerHTML = "";
    for (const light of req.lights) {
      const li = document.createElement("li");
      const bad = req.problems.some((p) => p.startsWith(`light ${light.number} `));
      li.className = bad ? "bad" : (light.moved ? "moved" : "");
      const span = document.createElement("span");
      span.textContent = `${light.number}: x = ${light.x.toFixed(2)} m, y = ${light.y.toFixed(2)} m`
        + (light.brightness === null ? "" : `, ${Math.round(100 * light.brightness)} %`)
        + (bad ? " CANNOT STAND THERE" : (light.moved ? " (reported)" : ""));
      const b = document.createElement("button");
      b.className = "small";
      b.id = `move-${light.number}`;
      b.textContent = "placed elsewhere";
      b.onclick = () => { placing = light.number; render(); };
      li.append(span, b);
      list.appendChild(li);
    }
    $("problems").textContent = req.problems.length
      ? "cannot confirm: " + req.problems.join("; ") + ". Tap where it really stands, or abort" : "";
  }
  tick();
  drawMap();
}

function tick() {
  if (!state || !state.request) return;
  const waited = state.request.waited + (performance.now() - received) / 1000;
  $("waited").textContent = `waiting ${Math.floor(waited)} s (aborts by itself in ` +
    `${Math.max(0, Math.ceil(state.request.left - waited + state.request.waited))} s)`;
}

async function send(body) {
  const shown = state && state.request;
  const response = await fetch(`answer?token=${encodeURIComponent(TOKEN)}`, {
    method: "POST", headers: {"Content-Type": "application/json", "X-Lightplace-Token": TOKEN},
    body: JSON.stringify(Object.assign({config_id: -1, step: -1}, shown ? {
      config_id: Number($("confirm").dataset.config), step: Number($("confirm").dataset.step)}
      : {}, body))});
  let text;
  try { text = (await response.json()).message; } catch (e) { text = await response.text(); }
  $("message").textContent = text;
  $("message").className = response.ok ? "" : "refused";
}

$("confirm").onclick = () => send({action: "confirm"});
$("abort").onclick = () => send({action: "abort"});
$("map").addEventListener("click", (event) => {
  if (!placing || !state || !state.request) return;
  const svg = $("map");
  const p = new DOMPoint(event.clientX, event.clientY).matrixTransform(svg.getScreenCTM().inverse());
  const x = world.origin[0] + p.x / S;
  const y = world.origin[1] + world.ny * world.spacing - p.y / S;
  const light = placing;
  placing = 0;
  send({action: "move", light, x: Math.round(x * 100) / 100, y: Math.round(y * 100) / 100});
});
for (const radio of document.querySelectorAll('input[name="layer"]')) radio.onchange = drawMap;

async function start() {
  const q = `?token=${encodeURIComponent(TOKEN)}`;
  world = await (await fetch("world" + q)).json();
  drawMap();
  events = new EventSource("events" + q);
  events.onmessage = (event) => {
    state = JSON.parse(event.data);
    received = performance.now();
    render();
  };
  events.onerror = () => { $("mission").textContent = "connection lost: reconnecting..."; };
  setInterval(tick, 1000);
}
start();
