// The page: one WebSocket to the server, the controls, and a drawing loop.
// Everything the page shows comes from the server's frames; edits are sent back as messages.

import { Editor } from "./edit.js";
import { LevelPanels, PlanPanel } from "./panels.js";
import { Path, View, worldBox } from "./view.js";

// Speed steps, in ticks per second; null is as fast as the server can.
const SPEEDS = [1, 2, 5, 10, 20, 30, 60, 120, 250, 500, 1000, 2500, 10000, null];

const $ = (selector) => document.querySelector(selector);

const state = {
  world: null,
  frame: null,
  path: new Path(10000),
  connected: false,
  errors: [],
  hello: null,
};
const stats = { frames: 0, drawMs: 0, messages: 0, framesReceived: 0 };

const canvas = $("#world");
const view = new View(canvas);
let socket = null;
let dirty = true;
let levelPanels = null;
let newNames = 0;

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

const editor = new Editor(canvas, view, {
  world: () => state.world,
  send,
  redraw: () => (dirty = true),
  selectionChanged: (s) => {
    $("#delete").disabled = !s;
    $("#selection").textContent = s ? (s.kind === "location" ? `location ${s.name}` : `wall ${s.id}`) : "";
  },
  nameForNewLocation: () => {
    const input = $("#new-name");
    let name = input.value.trim();
    const taken = new Set((state.world?.locations ?? []).map((l) => l.name));
    if (!name) {
      do name = `place${++newNames}`;
      while (taken.has(name));
    }
    if (taken.has(name)) {
      showError(`there is already a location ${JSON.stringify(name)}`);
      return null;
    }
    input.value = "";
    return name;
  },
});
const planPanel = new PlanPanel($("#plan"), send);

function showError(text) {
  state.errors.push(text);
  const item = document.createElement("li");
  item.textContent = text;
  $("#errors").prepend(item);
  while ($("#errors").childElementCount > 5) $("#errors").lastElementChild.remove();
  setTimeout(() => item.remove(), 8000);
}

function onHello(m) {
  state.hello = m;
  state.path.clear();
  $("#source").textContent = `${m.source} — ${m.hierarchy}${m.controller === "rules" ? ", from rules" : ""}`;
  levelPanels = new LevelPanels($("#levels"), m.levels, send);
  planPanel.setEditable(m.plan_editable, m.plan_readonly_reason);
  setSpeedControl(m.speed);
}

function onFrame(m) {
  stats.framesReceived++;
  if (m.world) {
    // A drag in progress keeps this page's own copy of what it is dragging.
    state.world = m.world;
    if (!editor.dragging) view.include(worldBox(m.world));
    if (editor.selection && !selectionExists(editor.selection)) editor.select(null);
  }
  if (m.path.reset) state.path.clear();
  state.path.append(m.path.points);
  state.frame = m;
  if (m.robot) view.include([m.robot.x - 2, m.robot.y - 2, m.robot.x + 2, m.robot.y + 2]);
  levelPanels?.update(m.levels);
  planPanel.update(m.plan, m.plan_started, state.world ? state.world.locations : []);
  $("#tick").textContent = m.tick;
  $("#status").textContent = m.status + (m.message ? ` — ${m.message}` : "");
  $("#status").dataset.status = m.status;
  $("#tps").textContent = m.status === "playing" ? `${m.tps.toLocaleString()} ticks/s` : "";
  $("#play").disabled = m.status === "playing";
  $("#pause").disabled = m.status !== "playing";
  dirty = true;
}

function selectionExists(s) {
  if (!state.world) return false;
  if (s.kind === "location") return state.world.locations.some((l) => l.name === s.name);
  return state.world.walls.some((w) => w.id === s.id);
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${scheme}//${location.host}/ws`);
  socket.addEventListener("open", () => {
    state.connected = true;
    $("#connection").textContent = "";
  });
  socket.addEventListener("message", (event) => {
    stats.messages++;
    const m = JSON.parse(event.data);
    if (m.type === "frame") onFrame(m);
    else if (m.type === "hello") onHello(m);
    else if (m.type === "timeline") levelPanels?.timeline(m);
    else if (m.type === "error") showError(m.message);
  });
  socket.addEventListener("close", () => {
    state.connected = false;
    $("#connection").textContent = "disconnected from the server; retrying…";
    setTimeout(connect, 1000);
  });
}

function setSpeedControl(speed) {
  let index = SPEEDS.indexOf(speed);
  if (index < 0) index = SPEEDS.findIndex((s) => s === null || s >= speed);
  $("#speed").value = index;
  $("#speed-label").textContent = speedText(SPEEDS[index]);
}

function speedText(s) {
  return s === null ? "as fast as possible" : `${s} ticks/s`;
}

function wireControls() {
  $("#play").addEventListener("click", () => send({ type: "play" }));
  $("#pause").addEventListener("click", () => send({ type: "pause" }));
  $("#step").addEventListener("click", () => send({ type: "step", ticks: 1 }));
  $("#reset").addEventListener("click", () => send({ type: "reset" }));
  $("#fit").addEventListener("click", () => {
    if (state.world) view.fit(worldBox(state.world));
    dirty = true;
  });
  const speed = $("#speed");
  speed.max = SPEEDS.length - 1;
  speed.addEventListener("input", () => {
    const s = SPEEDS[Number(speed.value)];
    $("#speed-label").textContent = speedText(s);
    send({ type: "speed", ticks_per_second: s });
  });
  for (const radio of document.querySelectorAll("input[name=tool]")) {
    radio.addEventListener("change", () => {
      editor.setTool(radio.value);
      dirty = true;
    });
  }
  $("#delete").addEventListener("click", () => editor.deleteSelection());
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.key === "Delete" || e.key === "Backspace") editor.deleteSelection();
    else if (e.key === " ") {
      e.preventDefault();
      send({ type: state.frame?.status === "playing" ? "pause" : "play" });
    }
  });
  new ResizeObserver(() => {
    view.resize();
    dirty = true;
  }).observe(canvas);
}

// Draw on every animation frame while the robot moves or something changed.
function loop(now) {
  editor.flush(false);
  levelPanels?.tick(now);
  // At set speeds the page redraws on every animation frame; at full speed only when a frame came,
  // so that drawing does not take the machine's time from the simulation.
  const frame = state.frame;
  const animating = frame?.status === "playing" && frame.speed !== null && frame.speed <= 1000;
  if (dirty || animating) {
    const t0 = performance.now();
    view.draw({
      world: state.world,
      path: state.path,
      robot: state.frame?.robot,
      goal: state.frame?.goal,
      selection: editor.selection,
      preview: editor.preview,
      showHandles: editor.tool === "move",
    });
    stats.drawMs += performance.now() - t0;
    stats.frames++;
    dirty = false;
  }
  requestAnimationFrame(loop);
}

// For tests and the benchmark: the page's state, its drawing figures, the view and a way to send.
window.situated = { state, stats, view, editor, send };

wireControls();
view.resize();
connect();
requestAnimationFrame(loop);
