// The side panels: the plan editor, and one panel per level of the hierarchy with its timeline.

const ROW_HEIGHT = 18; // pixels per timeline row; must match .timeline .row in style.css
const FIELDS = [
  ["percept_below", "percept from below"],
  ["command_above", "command from above"],
  ["command_below", "command sent below"],
  ["percept_up", "percept sent up"],
];

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v);
  }
  for (const c of children) node.append(c);
  return node;
}

function setText(node, text) {
  if (node.textContent !== text) {
    node.textContent = text;
    node.title = text;
  }
}

export class PlanPanel {
  constructor(root, send) {
    this.root = root;
    this.send = send;
    this.list = root.querySelector("ol");
    this.choice = root.querySelector("select");
    this.shown = "";
    root.querySelector("button.add").addEventListener("click", () => {
      if (this.choice.value) this.send({ type: "plan_insert", name: this.choice.value });
    });
  }

  update(plan, started, locations) {
    const key = JSON.stringify([plan, started, locations.map((l) => l.name)]);
    if (key === this.shown) return;
    this.shown = key;
    this.list.replaceChildren(
      ...plan.map((name, i) => {
        const isGoal = started && i === 0;
        const li = el(
          "li",
          { class: isGoal ? "goal" : "", "data-name": name },
          el("span", { class: "name" }, name + (isGoal ? " (goal)" : "")),
          el("button", {
            class: "up",
            title: "earlier",
            onclick: () => i > 0 && this.send({ type: "plan_move", index: i, name, to: i - 1 }),
          }, "↑"),
          el("button", {
            class: "down",
            title: "later",
            onclick: () => i < plan.length - 1 && this.send({ type: "plan_move", index: i, name, to: i + 1 }),
          }, "↓"),
          el("button", {
            class: "remove",
            title: "take out of the plan",
            onclick: () => this.send({ type: "plan_remove", index: i, name }),
          }, "✕"),
        );
        return li;
      }),
    );
    const chosen = this.choice.value;
    this.choice.replaceChildren(...locations.map((l) => el("option", { value: l.name }, l.name)));
    if (locations.some((l) => l.name === chosen)) this.choice.value = chosen;
  }
}

// One level's panel: the latest traffic across its two boundaries, its belief state, and a timeline.
class LevelPanel {
  constructor(level, send) {
    this.name = level.name;
    this.send = send;
    this.values = {};
    const dl = el("dl", { class: "traffic" });
    for (const [key, label] of FIELDS) {
      const dd = el("dd", { "data-field": key });
      this.values[key] = dd;
      dl.append(el("dt", {}, label), dd);
    }
    this.state = el("dl", { class: "state" });
    this.stateShown = "";
    this.timeline = new TimelineView(level.name, send);
    this.root = el(
      "section",
      { class: "level", "data-level": level.name },
      el("h3", {}, `${level.name}`, el("small", {}, level.period > 1 ? ` every ${level.period} ticks` : "")),
      dl,
      el("h4", {}, "belief state"),
      this.state,
      this.timeline.root,
    );
  }

  update(info) {
    for (const [key] of FIELDS) {
      const v = info[key];
      const dd = this.values[key];
      setText(dd, v === null || v === undefined ? "" : v);
      dd.classList.toggle("absent", v === null || v === undefined);
    }
    const key = JSON.stringify(info.state);
    if (key !== this.stateShown) {
      this.stateShown = key;
      this.state.replaceChildren(
        ...Object.entries(info.state).flatMap(([k, v]) => [
          el("dt", {}, k),
          el("dd", { "data-field": k, title: v }, v),
        ]),
      );
    }
  }
}

// A scrollable timeline over every tick the level ran (that the server still keeps).
// Only the visible rows exist in the page; they are fetched from the server as you scroll.
class TimelineView {
  constructor(level, send) {
    this.level = level;
    this.send = send;
    this.total = 0;
    this.follow = true;
    this.rows = new Map(); // row index -> cells
    this.columns = [];
    this.spacer = el("div", { class: "spacer" });
    this.body = el("div", { class: "rows" });
    this.header = el("div", { class: "columns" });
    this.scroller = el("div", { class: "timeline" }, this.header, this.spacer, this.body);
    this.root = el("details", { class: "timeline-box" }, el("summary", {}, "timeline"), this.scroller);
    this.scroller.addEventListener("scroll", () => {
      const s = this.scroller;
      this.follow = s.scrollTop + s.clientHeight >= s.scrollHeight - ROW_HEIGHT;
      this.request();
      this.render();
    });
    this.root.addEventListener("toggle", () => this.request());
    this.lastAsk = 0;
  }

  get open() {
    return this.root.open;
  }

  visible() {
    const s = this.scroller;
    const first = Math.max(0, Math.floor(s.scrollTop / ROW_HEIGHT) - 5);
    const count = Math.ceil(s.clientHeight / ROW_HEIGHT) + 10;
    return [first, count];
  }

  request() {
    if (!this.open) return;
    let [first, count] = this.visible();
    if (this.follow) first = Math.max(0, this.total - count);
    this.lastAsk = performance.now();
    this.send({ type: "timeline", level: this.level, first_row: first, count: Math.min(count, 500) });
  }

  // Called every frame: while open and following, keep asking for the newest rows.
  tick(now) {
    if (this.open && now - this.lastAsk > 250) this.request();
  }

  receive(m) {
    if (m.total_rows < this.total) this.rows.clear(); // the run was reset
    this.total = m.total_rows;
    this.columns = m.columns;
    m.rows.forEach((cells, i) => this.rows.set(m.first_row + i, cells));
    if (this.rows.size > 2000) {
      const [first, count] = this.visible();
      for (const k of this.rows.keys()) if (k < first - 200 || k > first + count + 200) this.rows.delete(k);
    }
    this.spacer.style.height = `${this.total * ROW_HEIGHT}px`;
    if (this.follow) this.scroller.scrollTop = this.scroller.scrollHeight;
    if (this.header.childElementCount === 0) {
      this.header.append(...this.columns.map((c) => el("span", {}, c)));
    }
    this.render();
  }

  render() {
    const [first, count] = this.visible();
    const nodes = [];
    for (let r = first; r < Math.min(this.total, first + count); r++) {
      const cells = this.rows.get(r);
      if (!cells) continue;
      const row = el("div", { class: "row", "data-row": r }, ...cells.map((c) => el("span", { title: String(c) }, String(c))));
      row.style.top = `${(r + 1) * ROW_HEIGHT}px`; // below the column names
      nodes.push(row);
    }
    this.body.replaceChildren(...nodes);
  }
}

export class LevelPanels {
  constructor(root, levels, send) {
    this.root = root;
    this.panels = new Map();
    // Top layer first: the hierarchy reads downwards to the body, as in the book's diagrams.
    for (const level of [...levels].reverse()) {
      const p = new LevelPanel(level, send);
      this.panels.set(level.name, p);
    }
    root.replaceChildren(...[...this.panels.values()].map((p) => p.root));
  }

  update(levels) {
    for (const info of levels) this.panels.get(info.name)?.update(info);
  }

  timeline(m) {
    this.panels.get(m.level)?.timeline.receive(m);
  }

  tick(now) {
    for (const p of this.panels.values()) p.timeline.tick(now);
  }
}
