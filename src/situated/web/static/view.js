// Drawing the world, the path and the robot on a canvas.
// World coordinates: x east, y north (up); the view maps them to canvas pixels.

const COLOURS = {
  wall: "#222",
  wallSelected: "#d97706",
  location: "#15803d",
  goal: "#7c3aed",
  pathOff: "#2563eb",
  pathOn: "#dc2626",
  crash: "#b91c1c",
  robot: "#0f172a",
  whiskerOff: "#64748b",
  whiskerOn: "#dc2626",
  preview: "#d97706",
  grid: "#e5e7eb",
  background: "#fff",
};

// The path is one pixel wide: Chromium's software renderer draws such lines as hairlines, some
// thirty times faster than lines 1.6 or 2 pixels wide when, as at full speed, thousands of
// segments lie on top of one another (4,000 points of a real run: 6 ms against 190-250 ms).
const PATH_WIDTH = 1;

// The path so far, as growable typed arrays; thinned by half when it gets too long to keep.
// `layered` counts the leading points already drawn on the view's cached path layer: drawing a
// frame strokes only the points after it. `version` changes when the path starts again.
export class Path {
  constructor(limit = 50000) {
    this.limit = limit;
    this.version = 0;
    this.clear();
  }

  clear() {
    this.n = 0;
    this.layered = 0;
    this.version++;
    this.xs = new Float64Array(4096);
    this.ys = new Float64Array(4096);
    this.flags = new Uint8Array(4096);
  }

  // flat: [x, y, flags, x, y, flags, ...]; flags 1 = whisker on, 2 = crashed.
  append(flat) {
    const k = flat.length / 3;
    if (this.n + k > this.xs.length) this.grow(this.n + k);
    for (let i = 0; i < k; i++) {
      this.xs[this.n] = flat[3 * i] / 100;
      this.ys[this.n] = flat[3 * i + 1] / 100;
      this.flags[this.n] = flat[3 * i + 2];
      this.n++;
    }
    if (this.n > this.limit) this.thin();
  }

  grow(need) {
    let size = this.xs.length;
    while (size < need) size *= 2;
    for (const key of ["xs", "ys", "flags"]) {
      const bigger = new this[key].constructor(size);
      bigger.set(this[key].subarray(0, this.n));
      this[key] = bigger;
    }
  }

  // Keep every other point; a kept point carries the whisker flag of the one dropped before it.
  // Kept point j was point 2j + 1, so the first layered / 2 kept points are still on the layer:
  // the picture already drawn stays right and is not redrawn.
  thin() {
    let j = 0;
    for (let i = 0; i < this.n; i += 2) {
      const drop = i + 1 < this.n ? i + 1 : i;
      this.xs[j] = this.xs[drop];
      this.ys[j] = this.ys[drop];
      this.flags[j] = this.flags[i] | this.flags[drop];
      j++;
    }
    this.n = j;
    this.layered = Math.floor(this.layered / 2);
  }
}

export class View {
  constructor(canvas) {
    this.canvas = canvas;
    // Opaque canvases: the compositor copies them instead of blending them over the page.
    this.ctx = canvas.getContext("2d", { alpha: false });
    this.scale = 4;
    this.cx = 50;
    this.cy = 20;
    this.bounds = null; // world box the view keeps in sight; only grows until fit()
    this.width = 0;
    this.height = 0;
    this.dpr = 1;
    // The grid and the path are drawn on a canvas of their own and copied onto the view, so a
    // frame strokes only the path points that are new: stroking all of a path of thousands of
    // points that lie on top of one another cost Chromium's software renderer up to half a
    // second a frame, copying the layer costs a few milliseconds. The layer is drawn again in
    // full only when the camera, the canvas size or the path's version changes.
    this.layer = document.createElement("canvas");
    this.layerCtx = this.layer.getContext("2d", { alpha: false });
    this.layerKey = "";
  }

  resize() {
    const rect = this.canvas.getBoundingClientRect();
    this.dpr = window.devicePixelRatio || 1;
    this.width = Math.max(1, rect.width);
    this.height = Math.max(1, rect.height);
    this.canvas.width = Math.round(this.width * this.dpr);
    this.canvas.height = Math.round(this.height * this.dpr);
    this.applyBounds();
  }

  // Grow the kept box to include the box [x0, y0, x1, y1]; refit if it grew.
  include(box) {
    const b = this.bounds;
    if (b && box[0] >= b[0] && box[1] >= b[1] && box[2] <= b[2] && box[3] <= b[3]) return;
    this.bounds = b
      ? [Math.min(b[0], box[0]), Math.min(b[1], box[1]), Math.max(b[2], box[2]), Math.max(b[3], box[3])]
      : box.slice();
    this.applyBounds();
  }

  fit(box) {
    this.bounds = box.slice();
    this.applyBounds();
  }

  applyBounds() {
    const b = this.bounds;
    if (!b) return;
    const w = Math.max(b[2] - b[0], 40); // a world in a line still gets room around it
    const h = Math.max(b[3] - b[1], 40);
    const margin = 1.15;
    this.scale = Math.min(this.width / (w * margin), this.height / (h * margin));
    this.cx = (b[0] + b[2]) / 2;
    this.cy = (b[1] + b[3]) / 2;
  }

  // World to canvas pixels (CSS pixels, relative to the canvas's top-left corner).
  toScreen(x, y) {
    return [(x - this.cx) * this.scale + this.width / 2, this.height / 2 - (y - this.cy) * this.scale];
  }

  toWorld(sx, sy) {
    return [(sx - this.width / 2) / this.scale + this.cx, (this.height / 2 - sy) / this.scale + this.cy];
  }

  draw(scene) {
    const ctx = this.ctx;
    const world = scene.world;
    this.updateLayer(world ? scene.path : null);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.layer, 0, 0); // it covers the whole canvas, so nothing needs clearing
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    if (!world) return;
    this.drawPathTail(scene.path, scene.robot);
    this.drawWalls(world.walls, scene.selection, scene.showHandles);
    this.drawLocations(world.locations, scene.goal, scene.selection);
    if (scene.robot) this.drawRobot(scene.robot, scene.goal);
    if (scene.preview) this.drawPreview(scene.preview);
  }

  // Bring the cached layer up to date: in full after a change of camera, size or path, else
  // only the path points that arrived since.
  updateLayer(path) {
    const layer = this.layer;
    const key = [this.canvas.width, this.canvas.height, this.dpr, this.scale, this.cx, this.cy, path?.version];
    const keyText = key.join(",");
    if (keyText !== this.layerKey) {
      this.layerKey = keyText;
      if (layer.width !== this.canvas.width || layer.height !== this.canvas.height) {
        layer.width = this.canvas.width;
        layer.height = this.canvas.height;
      }
      const ctx = this.layerCtx;
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.fillStyle = COLOURS.background;
      ctx.fillRect(0, 0, layer.width, layer.height);
      ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
      this.drawGrid(ctx);
      if (path) path.layered = 0;
    }
    if (path && path.layered < path.n) {
      this.layerCtx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
      this.drawPath(this.layerCtx, path, path.layered);
      path.layered = path.n;
    }
  }

  drawGrid(ctx) {
    const [x0, y1] = this.toWorld(0, 0);
    const [x1, y0] = this.toWorld(this.width, this.height);
    const step = 10 ** Math.ceil(Math.log10(40 / this.scale));
    ctx.strokeStyle = COLOURS.grid;
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
      const [sx] = this.toScreen(x, 0);
      ctx.moveTo(sx, 0);
      ctx.lineTo(sx, this.height);
    }
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
      const [, sy] = this.toScreen(0, y);
      ctx.moveTo(0, sy);
      ctx.lineTo(this.width, sy);
    }
    ctx.stroke();
  }

  // The segments ending at points from..n-1 (segment i ends at point i and takes its whisker flag),
  // one stroke per colour, and a cross where the crashed flag first appears.
  drawPath(ctx, path, from) {
    const n = path.n;
    const { xs, ys, flags } = path;
    const s = this.scale;
    const ox = this.width / 2 - this.cx * s;
    const oy = this.height / 2 + this.cy * s;
    ctx.lineWidth = PATH_WIDTH;
    ctx.lineJoin = "round";
    ctx.lineCap = "round"; // strokes drawn frame by frame meet without a notch
    for (const on of [0, 1]) {
      ctx.strokeStyle = on ? COLOURS.pathOn : COLOURS.pathOff;
      ctx.beginPath();
      let open = false;
      for (let i = Math.max(1, from); i < n; i++) {
        if ((flags[i] & 1) === on) {
          if (!open) ctx.moveTo(xs[i - 1] * s + ox, oy - ys[i - 1] * s);
          ctx.lineTo(xs[i] * s + ox, oy - ys[i] * s);
          open = true;
        } else {
          open = false;
        }
      }
      ctx.stroke();
    }
    ctx.strokeStyle = COLOURS.crash;
    ctx.lineWidth = 3;
    for (let i = from; i < n; i++) {
      if (flags[i] & 2 && (i === 0 || !(flags[i - 1] & 2))) this.cross(xs[i] * s + ox, oy - ys[i] * s, 8, ctx);
    }
  }

  // From the last path point to where the robot is now; it moves with every frame, so it is not cached.
  drawPathTail(path, robot) {
    const n = path.n;
    if (n === 0 || !robot) return;
    const ctx = this.ctx;
    const [ax, ay] = this.toScreen(path.xs[n - 1], path.ys[n - 1]);
    const [bx, by] = this.toScreen(robot.x, robot.y);
    ctx.lineWidth = PATH_WIDTH;
    ctx.lineCap = "round";
    ctx.strokeStyle = COLOURS.pathOff;
    ctx.beginPath();
    ctx.moveTo(ax, ay);
    ctx.lineTo(bx, by);
    ctx.stroke();
    ctx.lineCap = "butt";
  }

  cross(sx, sy, r, ctx = this.ctx) {
    ctx.beginPath();
    ctx.moveTo(sx - r, sy - r);
    ctx.lineTo(sx + r, sy + r);
    ctx.moveTo(sx + r, sy - r);
    ctx.lineTo(sx - r, sy + r);
    ctx.stroke();
  }

  drawWalls(walls, selection, showHandles) {
    const ctx = this.ctx;
    ctx.lineCap = "round";
    for (const w of walls) {
      const selected = selection && selection.kind === "wall" && selection.id === w.id;
      const [ax, ay] = this.toScreen(w.start[0], w.start[1]);
      const [bx, by] = this.toScreen(w.end[0], w.end[1]);
      ctx.strokeStyle = selected ? COLOURS.wallSelected : COLOURS.wall;
      ctx.lineWidth = selected ? 5 : 3.5;
      ctx.beginPath();
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx, by);
      ctx.stroke();
      if (showHandles || selected) {
        ctx.fillStyle = selected ? COLOURS.wallSelected : "#fff";
        ctx.strokeStyle = COLOURS.wall;
        ctx.lineWidth = 1.5;
        for (const [hx, hy] of [
          [ax, ay],
          [bx, by],
        ]) {
          ctx.beginPath();
          ctx.arc(hx, hy, 4, 0, 2 * Math.PI);
          ctx.fill();
          ctx.stroke();
        }
      }
    }
  }

  drawLocations(locations, goal, selection) {
    const ctx = this.ctx;
    ctx.font = "12px system-ui, sans-serif";
    ctx.textBaseline = "bottom";
    for (const loc of locations) {
      const [sx, sy] = this.toScreen(loc.at[0], loc.at[1]);
      const isGoal = goal && goal.name === loc.name;
      const selected = selection && selection.kind === "location" && selection.name === loc.name;
      if (isGoal) {
        ctx.strokeStyle = COLOURS.goal;
        ctx.lineWidth = 2.5;
        ctx.beginPath();
        ctx.arc(sx, sy, 11, 0, 2 * Math.PI);
        ctx.stroke();
      }
      ctx.fillStyle = selected ? COLOURS.wallSelected : COLOURS.location;
      ctx.beginPath();
      ctx.arc(sx, sy, selected ? 7 : 5.5, 0, 2 * Math.PI);
      ctx.fill();
      ctx.fillStyle = isGoal ? COLOURS.goal : "#111";
      ctx.fillText(loc.name, sx + 8, sy - 5);
    }
  }

  drawRobot(robot, goal) {
    const ctx = this.ctx;
    const [sx, sy] = this.toScreen(robot.x, robot.y);
    if (goal) {
      const [gx, gy] = this.toScreen(goal.at[0], goal.at[1]);
      ctx.strokeStyle = COLOURS.goal;
      ctx.lineWidth = 1;
      ctx.setLineDash([4, 4]);
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(gx, gy);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    const [wx, wy] = this.toScreen(robot.whisker_end[0], robot.whisker_end[1]);
    ctx.strokeStyle = robot.whisker ? COLOURS.whiskerOn : COLOURS.whiskerOff;
    ctx.lineWidth = robot.whisker ? 2.5 : 1.5;
    ctx.beginPath();
    ctx.moveTo(sx, sy);
    ctx.lineTo(wx, wy);
    ctx.stroke();
    const r = Math.max(6, 1.2 * this.scale);
    const h = (robot.heading * Math.PI) / 180;
    ctx.fillStyle = robot.crashed ? COLOURS.crash : COLOURS.robot;
    ctx.beginPath(); // a triangle pointing along the heading
    ctx.moveTo(sx + r * Math.cos(h), sy - r * Math.sin(h));
    ctx.lineTo(sx + r * 0.7 * Math.cos(h + 2.4), sy - r * 0.7 * Math.sin(h + 2.4));
    ctx.lineTo(sx + r * 0.7 * Math.cos(h - 2.4), sy - r * 0.7 * Math.sin(h - 2.4));
    ctx.closePath();
    ctx.fill();
    if (robot.crashed) {
      ctx.strokeStyle = COLOURS.crash;
      ctx.lineWidth = 3;
      this.cross(sx, sy, 12);
    }
  }

  drawPreview(p) {
    const ctx = this.ctx;
    const [ax, ay] = this.toScreen(p.start[0], p.start[1]);
    const [bx, by] = this.toScreen(p.end[0], p.end[1]);
    ctx.strokeStyle = COLOURS.preview;
    ctx.lineWidth = 3;
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    ctx.moveTo(ax, ay);
    ctx.lineTo(bx, by);
    ctx.stroke();
    ctx.setLineDash([]);
  }
}

// The box around everything in the world: walls, locations and the start.
export function worldBox(world) {
  const xs = [world.start.x];
  const ys = [world.start.y];
  for (const w of world.walls) xs.push(w.start[0], w.end[0]), ys.push(w.start[1], w.end[1]);
  for (const l of world.locations) xs.push(l.at[0]), ys.push(l.at[1]);
  return [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
}
