// The viewer: the controls, the side panels and a drawing loop, mounted in a root element.
// Everything it shows comes from the frames of a Session (src/situated/web/session.py); edits go
// back to it as messages. How the messages travel is the transport's business: a WebSocket for the
// page `situated serve` serves (app.js), the widget's comm in a notebook (widget.js).
//
// A transport is an object with
//   start(events)      begin; call events.message(m, buffers) for each message from the session and
//                      events.connection(text) with what to say about the connection ("" when fine);
//   send(message)      send a message object now (it may be dropped while disconnected);
//   exportLink(a, name) make the link `a` download the export `name` (world.yaml, trace.csv,
//                      snapshot.png, run.gif), as a URL or by asking for it;
//   keys               the element whose key presses are the viewer's shortcuts;
//   stop()             (optional) the viewer is going away.

import { Editor } from "./edit.js";
import { LevelPanels, PlanPanel } from "./panels.js";
import { Path, View, worldBox } from "./view.js";

// Speed steps, in ticks per second; null is as fast as the session can.
const SPEEDS = [1, 2, 5, 10, 20, 30, 60, 120, 250, 500, 1000, 2500, 10000, null];
// Speeds (ticks per second) up to which the panels show every frame; see showPanels.
const PANELS_EVERY_FRAME_UP_TO = 60;
const PANEL_INTERVAL_MS = 250;

export const MARKUP = `
<header>
  <h1>situated</h1>
  <span id="source"></span>
  <span class="clock">tick <b id="tick">0</b></span>
  <span id="status" data-status="paused">connecting…</span>
  <span id="tps"></span>
  <span id="connection"></span>
</header>
<nav id="toolbar">
  <fieldset class="run">
    <legend>run</legend>
    <button id="play" title="play (space)">▶ play</button>
    <button id="pause" title="pause (space)" disabled>❚❚ pause</button>
    <button id="step" title="one tick">step</button>
    <button id="reset" title="back to the start, with the starting plan">reset</button>
    <label>speed <input id="speed" type="range" min="0" value="5" step="1" /></label>
    <output id="speed-label"></output>
  </fieldset>
  <!-- In a form of its own: radio buttons group by name within their form, so each viewer in a
       notebook has its own. -->
  <form class="tools">
    <fieldset class="tools">
      <legend>edit</legend>
      <label><input type="radio" name="tool" value="move" checked /> move</label>
      <label><input type="radio" name="tool" value="wall" /> draw wall</label>
      <label><input type="radio" name="tool" value="location" /> add location</label>
      <input id="new-name" type="text" placeholder="new location's name" maxlength="64" />
      <button id="delete" disabled title="delete the selected wall or location (Delete)">delete</button>
      <span id="selection"></span>
    </fieldset>
  </form>
  <fieldset class="exports">
    <legend>export</legend>
    <a id="export-world" data-export="world.yaml" download="world.yaml">world.yaml</a>
    <a id="export-trace" data-export="trace.csv" download="trace.csv">trace.csv</a>
    <a id="export-png" data-export="snapshot.png" download="snapshot.png">snapshot.png</a>
    <a id="export-gif" data-export="run.gif" download="run.gif" title="the run as situated run --animate draws it">run.gif</a>
    <button id="fit" title="fit the view to the world">fit view</button>
  </fieldset>
</nav>
<main>
  <div id="stage"><canvas id="world" data-tool="move"></canvas></div>
  <aside>
    <section id="plan">
      <h2>plan <small>(the top layer's goal and to_do)</small></h2>
      <ol></ol>
      <div class="add-row">
        <select aria-label="location to add"></select>
        <button class="add">add to plan</button>
      </div>
    </section>
    <h2>layers</h2>
    <div id="levels"></div>
  </aside>
</main>
<ul id="errors" aria-live="polite"></ul>
  
`;

// Build the viewer inside `root` (its contents are replaced) and start `transport`. Returns the
// viewer's state, its drawing figures, the view and a way to send, for tests and the benchmark, and
// destroy() to take it down.
export function mount(root, transport) {
  root.innerHTML = MARKUP;
  const $ = (selector) => root.querySelector(selector);

  const state = {
    world: null,
    frame: null,
    path: new Path(10000),
    connected: false,
    errors: [],
    hello: null,
    closeReason: "",
    files: [],
  };
  const stats = { frames: 0, drawMs: 0, messages: 0, framesReceived: 0, sent: 0 };

  const canvas = $("#world");
  const view = new View(canvas);
  const ui = { tick: $("#tick"), status: $("#status"), tps: $("#tps"), play: $("#play"), pause: $("#pause") };
  let dirty = true;
  let scheduled = false;
  let live = true;
  let panelsShown = 0;
  let panelTimer = null;
  let levelPanels = null;
  let newNames = 0;

  function send(message) {
    if (transport.send(message) !== false) stats.sent++;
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

  // A file the session sent (the widget's exports): saved through a link to its bytes.
  function onFile(m, buffers) {
    state.files.push({ name: m.name, bytes: buffers?.[0]?.byteLength ?? 0 });
    const url = URL.createObjectURL(new Blob(buffers ?? [], { type: m.media }));
    const a = document.createElement("a");
    a.href = url;
    a.download = m.name;
    root.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 60_000);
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
    if (!m || !live) return;
    levelPanels?.update(m.levels);
    planPanel.update(m.plan, m.plan_started, state.world ? state.world.locations : []);
    setText(ui.tick, String(m.tick));
    setText(ui.tps, m.status === "playing" ? `${m.tps.toLocaleString()} ticks/s` : "");
  }

  function selectionExists(s) {
    if (!state.world) return false;
    if (s.kind === "location") return state.world.locations.some((l) => l.name === s.name);
    return state.world.walls.some((w) => w.id === s.id);
  }

  function setSpeedControl(speed) {
    let index = SPEEDS.indexOf(speed);
    if (index < 0) index = SPEEDS.findIndex((s) => s === null || s >= speed);
    $("#speed").value = index;
    $("#speed-label").textContent = speedText(SPEEDS[index]);
  }

  function onKey(e) {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.key === "Delete" || e.key === "Backspace") editor.deleteSelection();
    else if (e.key === " ") {
      e.preventDefault();
      send({ type: state.frame?.status === "playing" ? "pause" : "play" });
    } else return;
    // In a notebook the front end's own shortcuts must not see the viewer's.
    e.stopPropagation();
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
    for (const radio of root.querySelectorAll("input[name=tool]")) {
      radio.addEventListener("change", () => {
        editor.setTool(radio.value);
        redraw();
      });
    }
    for (const a of root.querySelectorAll("a[data-export]")) transport.exportLink(a, a.dataset.export);
    $("#delete").addEventListener("click", () => editor.deleteSelection());
    // Enter in the name box would submit the form and leave the page.
    $("form.tools").addEventListener("submit", (e) => e.preventDefault());
    transport.keys.addEventListener("keydown", onKey);
  }

  // Draw when something changed: a frame came, or the user did something. The browser is asked
  // for an animation frame only then, so a viewer with nothing new to show costs nothing; at set
  // speeds it draws on every animation frame while the robot moves.
  function redraw() {
    dirty = true;
    schedule();
  }

  function schedule() {
    if (!scheduled && live) {
      scheduled = true;
      requestAnimationFrame(loop);
    }
  }

  function loop() {
    scheduled = false;
    if (!live) return;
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

  const resizes = new ResizeObserver(() => {
    view.resize();
    redraw();
  });

  wireControls();
  resizes.observe(canvas);
  view.resize();
  transport.start({
    message(m, buffers) {
      if (!live) return;
      stats.messages++;
      if (m.type === "frame") onFrame(m);
      else if (m.type === "hello") onHello(m);
      else if (m.type === "timeline") levelPanels?.timeline(m);
      else if (m.type === "error") showError(m.message);
      else if (m.type === "file") onFile(m, buffers);
    },
    connection(text, reason = "") {
      state.connected = text === "";
      state.closeReason = reason;
      $("#connection").textContent = text;
    },
  });
  redraw();

  function destroy() {
    live = false;
    resizes.disconnect();
    transport.keys.removeEventListener("keydown", onKey);
    clearTimeout(panelTimer);
    transport.stop?.();
  }

  return { state, stats, view, editor, send, idle: () => !dirty && !scheduled, destroy };
}

// Writing the same text again still makes the browser lay the page out again.
function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

function speedText(s) {
  return s === null ? "as fast as possible" : `${s} ticks/s`;
}
