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
  closeReason: "",
};
const stats = { frames: 0, drawMs: 0, messages: 0, framesReceived: 0, sent: 0 };

const canvas = $("#world");
const view = new View(canvas);
const ui = { tick: $("#tick"), status: $("#status"), tps: $("#tps"), play: $("#play"), pause: $("#pause") };
let socket = null;
let dirty = true;
let scheduled = false;
// Speeds (ticks per second) up to which the panels show every frame; see showPanels.
const PANELS_EVERY_FRAME_UP_TO = 60;
const PANEL_INTERVAL_MS = 250;
let panelsShown = 0;
let panelTimer = null;
let levelPanels = null;
let newNames = 0;
// How long to wait before connecting again after the connection closed, and after the server
// closed it with a reason (it turned the page away).
const RETRY_MS = 1000;
const RETRY_REFUSED_MS = 5000;

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify(message));
    stats.sent++;
  }
}

const editor = new Editor(canvas, view, {
  world: () => state.world,
  send,
  redraw: () => redraw(),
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
  levelPanels = new LevelPanels($("#levels"), m.levels, send, m.limits.max_timeline_rows);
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
  setText(ui.status, m.status + (m.message ? ` — ${m.message}` : ""));
  if (ui.status.dataset.status !== m.status) ui.status.dataset.status = m.status;
  ui.play.disabled = m.status === "playing";
  ui.pause.disabled = m.status !== "playing";
  const now = performance.now();
  levelPanels?.tick(now);
  const fast = m.status === "playing" && (m.speed === null || m.speed > PANELS_EVERY_FRAME_UP_TO);
  if (!fast || now - panelsShown >= PANEL_INTERVAL_MS) showPanels();
  else if (panelTimer === null) panelTimer = setTimeout(showPanels, 2 * PANEL_INTERVAL_MS);
  redraw();
}

// The panels, the plan and the tick counter show the latest frame. When frames come fast their
// values change with each, faster than anyone can read, and laying out and painting that text
// cost the browser more than drawing the world; so they are then shown with the first frame
// PANEL_INTERVAL_MS after they were last, which the browser renders along with that frame's
// drawing. Should frames stop coming meanwhile, a timer shows the last one.
function showPanels() {
  clearTimeout(panelTimer);
  panelTimer = null;
  panelsShown = performance.now();
  const m = state.frame;
  if (!m) return;
  levelPanels?.update(m.levels);
  planPanel.update(m.plan, m.plan_started, state.world ? state.world.locations : []);
  setText(ui.tick, String(m.tick));
  setText(ui.tps, m.status === "playing" ? `${m.tps.toLocaleString()} ticks/s` : "");
}

// Writing the same text again still makes the browser lay the page out again.
function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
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
  socket.addEventListener("close", (event) => {
    state.connected = false;
    // The server says why when it turns a page away (too many pages, too many messages): show
    // it, and wait longer before trying again, since trying at once would be turned away too.
    const why = event.reason ? `the server closed this page: ${event.reason}` : "disconnected from the server";
    state.closeReason = event.reason;
    $("#connection").textContent = `${why}; retrying…`;
    setTimeout(connect, event.reason ? RETRY_REFUSED_MS : RETRY_MS);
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
    redraw();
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
      redraw();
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
    redraw();
  }).observe(canvas);
}

// Draw when something changed: a frame came, or the user did something. The browser is asked
// for an animation frame only then, so a page with nothing new to show costs nothing; at set
// speeds it draws on every animation frame while the robot moves.
function redraw() {
  dirty = true;
  schedule();
}

function schedule() {
  if (!scheduled) {
    scheduled = true;
    requestAnimationFrame(loop);
  }
}

function loop() {
  scheduled = false;
  editor.flush(false);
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
  // A drag's last move may still wait to be sent.
  if (animating || editor.pending) schedule();
}

// For tests and the benchmark: the page's state, its drawing figures, the view, a way to send, and
// whether the page is idle (nothing to draw and no animation frame asked for).
window.situated = { state, stats, view, editor, send, idle: () => !dirty && !scheduled };

wireControls();
view.resize();
connect();
redraw();
