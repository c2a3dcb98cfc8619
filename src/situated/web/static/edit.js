// Editing the world with the mouse: drag locations, walls and wall ends; draw walls; add locations.
// Edits are shown at once on this page and sent to the server, which passes them to every page.

const GRAB_PIXELS = 9;
const SEND_EVERY_MS = 30; // while dragging, at most one move message per this many milliseconds

function distanceToSegment(px, py, ax, ay, bx, by) {
  const vx = bx - ax;
  const vy = by - ay;
  const len2 = vx * vx + vy * vy;
  const u = len2 === 0 ? 0 : Math.max(0, Math.min(1, ((px - ax) * vx + (py - ay) * vy) / len2));
  return Math.hypot(px - (ax + u * vx), py - (ay + u * vy));
}

export class Editor {
  constructor(canvas, view, app) {
    this.canvas = canvas;
    this.view = view;
    this.app = app; // { world(), send(message), redraw(), nameForNewLocation() }
    this.tool = "move";
    this.selection = null;
    this.drag = null;
    this.preview = null;
    this.pending = null;
    this.lastSent = 0;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("pointercancel", (e) => this.up(e));
  }

  get dragging() {
    return this.drag !== null;
  }

  at(e) {
    const rect = this.canvas.getBoundingClientRect();
    return this.view.toWorld(e.clientX - rect.left, e.clientY - rect.top);
  }

  // What is under the pointer: a location, a wall's end, or a wall.
  hit(x, y) {
    const world = this.app.world();
    if (!world) return null;
    const tol = GRAB_PIXELS / this.view.scale;
    let best = null;
    let bestD = tol;
    for (const loc of world.locations) {
      const d = Math.hypot(loc.at[0] - x, loc.at[1] - y);
      if (d <= bestD) (best = { kind: "location", name: loc.name }), (bestD = d);
    }
    if (best) return best;
    for (const w of world.walls) {
      for (const which of ["start", "end"]) {
        const d = Math.hypot(w[which][0] - x, w[which][1] - y);
        if (d <= bestD) (best = { kind: "end", id: w.id, which }), (bestD = d);
      }
    }
    if (best) return best;
    for (const w of world.walls) {
      const d = distanceToSegment(x, y, w.start[0], w.start[1], w.end[0], w.end[1]);
      if (d <= bestD) (best = { kind: "wall", id: w.id }), (bestD = d);
    }
    return best;
  }

  down(e) {
    if (e.button !== 0) return;
    const [x, y] = this.at(e);
    this.canvas.setPointerCapture(e.pointerId);
    if (this.tool === "wall") {
      this.drag = { kind: "new-wall", start: [x, y] };
      this.preview = { start: [x, y], end: [x, y] };
    } else if (this.tool === "location") {
      const name = this.app.nameForNewLocation();
      if (name) this.app.send({ type: "add_location", name, at: [round(x), round(y)] });
    } else {
      const h = this.hit(x, y);
      this.select(h && (h.kind === "location" ? h : { kind: "wall", id: h.id }));
      if (h) {
        const world = this.app.world();
        if (h.kind === "location") {
          const loc = world.locations.find((l) => l.name === h.name);
          this.drag = { ...h, dx: loc.at[0] - x, dy: loc.at[1] - y };
        } else {
          const w = world.walls.find((v) => v.id === h.id);
          this.drag = { ...h, from: [x, y], start0: w.start.slice(), end0: w.end.slice() };
        }
      }
    }
    this.app.redraw();
  }

  move(e) {
    const [x, y] = this.at(e);
    if (!this.drag) {
      if (this.tool === "move") this.canvas.classList.toggle("grab", this.hit(x, y) !== null);
      return;
    }
    const d = this.drag;
    const world = this.app.world();
    if (d.kind === "new-wall") {
      this.preview.end = [x, y];
    } else if (d.kind === "location") {
      const loc = world.locations.find((l) => l.name === d.name);
      if (!loc) return this.cancel();
      loc.at = [round(x + d.dx), round(y + d.dy)];
      this.queue({ type: "move_location", name: d.name, at: loc.at });
    } else {
      const w = world.walls.find((v) => v.id === d.id);
      if (!w) return this.cancel();
      const ox = x - d.from[0];
      const oy = y - d.from[1];
      if (d.kind === "end") {
        w[d.which] = [round(x), round(y)];
      } else {
        w.start = [round(d.start0[0] + ox), round(d.start0[1] + oy)];
        w.end = [round(d.end0[0] + ox), round(d.end0[1] + oy)];
      }
      this.queue({ type: "move_wall", id: d.id, start: w.start, end: w.end });
    }
    this.app.redraw();
  }

  up(e) {
    if (!this.drag) return;
    const d = this.drag;
    this.drag = null;
    if (d.kind === "new-wall") {
      const p = this.preview;
      this.preview = null;
      const length = Math.hypot(p.end[0] - p.start[0], p.end[1] - p.start[1]) * this.view.scale;
      if (length >= 3) {
        this.app.send({ type: "add_wall", start: p.start.map(round), end: p.end.map(round) });
      }
    }
    this.flush(true);
    if (this.canvas.hasPointerCapture(e.pointerId)) this.canvas.releasePointerCapture(e.pointerId);
    this.app.redraw();
  }

  cancel() {
    this.drag = null;
    this.pending = null;
    this.preview = null;
  }

  queue(message) {
    this.pending = message;
    this.flush(false);
  }

  // Send the latest queued move, at most every SEND_EVERY_MS unless forced.
  flush(force) {
    if (!this.pending) return;
    const now = performance.now();
    if (!force && now - this.lastSent < SEND_EVERY_MS) return;
    this.app.send(this.pending);
    this.pending = null;
    this.lastSent = now;
  }

  select(selection) {
    this.selection = selection;
    this.app.selectionChanged(selection);
  }

  deleteSelection() {
    const s = this.selection;
    if (!s) return;
    if (s.kind === "location") this.app.send({ type: "remove_location", name: s.name });
    else this.app.send({ type: "remove_wall", id: s.id });
    this.select(null);
  }

  setTool(tool) {
    this.tool = tool;
    this.cancel();
    this.canvas.dataset.tool = tool;
  }
}

function round(v) {
  return Math.round(v * 100) / 100;
}
