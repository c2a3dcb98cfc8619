// The side panels: the plan editor, and one panel per level of the hierarchy with its timeline.

const ROW_HEIGHT = 18; // pixels per timeline row; must match .timeline .row in style.css
// While a timeline follows the run, how often it asks for the newest rows. Each request costs the
// server time, charged to this page's allowance (docs/web.md), so the page asks no more than needed.
const FOLLOW_EVERY_MS = 500;
// A request not answered in this long (refused, or lost to a reconnection) no longer holds the next back.
const GIVE_UP_MS = 3000;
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
    this.shownPlan = "";
    this.shownLocations = "";
    this.editable = true;
    root.querySelector("button.add").addEventListener("click", () => {
      if (this.choice.value) this.send({ type: "plan_insert", name: this.choice.value });
    });
    // One listener for every row's buttons: a row reads its index and name when clicked, so rows
    // can be reused as the plan changes instead of being rebuilt.
    this.list.addEventListener("click", (e) => {
      const button = e.target.closest("button");
      const li = button?.closest("li");
      if (!li) return;
      const i = Number(li.dataset.index);
      const name = li.dataset.name;
      const n = this.list.childElementCount;
      if (button.classList.contains("up") && i > 0) this.send({ type: "plan_move", index: i, name, to: i - 1 });
      else if (button.classList.contains("down") && i < n - 1) {
        this.send({ type: "plan_move", index: i, name, to: i + 1 });
      } else if (button.classList.contains("remove")) this.send({ type: "plan_remove", index: i, name });
    });
  }

  // Whether the plan may be edited (not with the rules controller: its plan lives in the rule engine).
  setEditable(editable, why) {
    this.editable = editable;
    this.root.classList.toggle("readonly", !editable);
    for (const control of this.root.querySelectorAll("select, button.add")) control.disabled = !editable;
    this.root.querySelector(".readonly-why")?.remove();
    if (!editable) this.root.append(el("p", { class: "readonly-why" }, why));
  }

  row() {
    return el(
      "li",
      {},
      el("span", { class: "name" }),
      el("button", { class: "up", title: "earlier" }, "↑"),
      el("button", { class: "down", title: "later" }, "↓"),
      el("button", { class: "remove", title: "take out of the plan" }, "✕"),
    );
  }

  // At full speed the plan changes with nearly every frame: rows are patched in place, not rebuilt.
  update(plan, started, locations) {
    const planKey = JSON.stringify([plan, started]);
    if (planKey !== this.shownPlan) {
      this.shownPlan = planKey;
      const rows = this.list.children;
      while (rows.length > plan.length) this.list.lastElementChild.remove();
      while (rows.length < plan.length) this.list.append(this.row());
      plan.forEach((name, i) => {
        const li = rows[i];
        const isGoal = started && i === 0;
        if (li.dataset.name !== name) li.dataset.name = name;
        li.dataset.index = i;
        li.classList.toggle("goal", isGoal);
        const text = name + (isGoal ? " (goal)" : "");
        const span = li.firstElementChild;
        if (span.textContent !== text) span.textContent = text;
        for (const b of li.querySelectorAll("button")) b.disabled = !this.editable;
      });
    }
    const locationsKey = JSON.stringify(locations.map((l) => l.name));
    if (locationsKey !== this.shownLocations) {
      this.shownLocations = locationsKey;
      const chosen = this.choice.value;
      this.choice.replaceChildren(...locations.map((l) => el("option", { value: l.name }, l.name)));
      if (locations.some((l) => l.name === chosen)) this.choice.value = chosen;
    }
  }
}

// One level's panel: the latest traffic across its two boundaries, its belief state, and a timeline.
class LevelPanel {
  constructor(level, send, maxRows) {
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
    this.stateValues = {};
    this.timeline = new TimelineView(level.name, send, maxRows);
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
    // The fields rarely change, their values with every frame: only new fields rebuild the list.
    const keys = JSON.stringify(Object.keys(info.state));
    if (keys !== this.stateShown) {
      this.stateShown = keys;
      this.stateValues = {};
      this.state.replaceChildren(
        ...Object.keys(info.state).flatMap((k) => {
          const dd = el("dd", { "data-field": k });
          this.stateValues[k] = dd;
          return [el("dt", {}, k), dd];
        }),
      );
    }
    for (const [k, v] of Object.entries(info.state)) setText(this.stateValues[k], v);
  }
}

// A scrollable timeline over every tick the level ran (that the server still keeps).
// Only the visible rows exist in the page; they are fetched from the server as you scroll, one
// request at a time: scrolling asks again only once the last answer came, for the rows then in view.
class TimelineView {
  constructor(level, send, maxRows) {
    this.level = level;
    this.send = send;
    this.maxRows = maxRows;
    this.asking = false; // a request is on its way
    this.wanted = false; // and another is wanted once it is answered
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
      if (this.scrolledByPage) {
        // The page's own scroll to the newest rows, after a reply: asking again now would make
        // every reply a new request, as fast as the server answers.
        this.scrolledByPage = false;
        this.render();
        return;
      }
      this.follow = s.scrollTop + s.clientHeight >= s.scrollHeight - ROW_HEIGHT;
      this.request();
      this.render();
    });
    this.scrolledByPage = false;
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
    const now = performance.now();
    if (this.asking && now - this.lastAsk < GIVE_UP_MS) {
      this.wanted = true;
      return;
    }
    const [first, count] = this.visible();
    this.lastAsk = now;
    this.asking = true;
    this.wanted = false;
    // Following, it asks for the newest rows there are when the server answers: rows counted from
    // what the page knew when it asked would be old by then at full speed, and out of view.
    const from = this.follow ? null : first;
    this.send({ type: "timeline", level: this.level, first_row: from, count: Math.min(count, this.maxRows) });
  }

  // Called every frame: while open, keep asking for the newest rows (and how many there are).
  tick(now) {
    if (this.open && now - this.lastAsk > FOLLOW_EVERY_MS) this.request();
  }

  receive(m) {
    this.asking = false;
    if (m.total_rows < this.total) this.rows.clear(); // the run was reset
    this.total = m.total_rows;
    this.columns = m.columns;
    m.rows.forEach((cells, i) => this.rows.set(m.first_row + i, cells));
    if (this.rows.size > 2000) {
      const [first, count] = this.visible();
      for (const k of this.rows.keys()) if (k < first - 200 || k > first + count + 200) this.rows.delete(k);
    }
    this.spacer.style.height = `${this.total * ROW_HEIGHT}px`;
    if (this.follow) {
      const s = this.scroller;
      const bottom = Math.max(0, s.scrollHeight - s.clientHeight);
      if (Math.abs(s.scrollTop - bottom) >= 1) {
        this.scrolledByPage = true;
        s.scrollTop = bottom;
      }
    }
    if (this.header.childElementCount === 0) {
      this.header.append(...this.columns.map((c) => el("span", {}, c)));
    }
    this.render();
    if (this.wanted) this.request(); // the rows in view now, after a scroll meanwhile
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
  constructor(root, levels, send, maxRows) {
    this.root = root;
    this.panels = new Map();
    // Top layer first: the hierarchy reads downwards to the body, as in the book's diagrams.
    for (const level of [...levels].reverse()) {
      const p = new LevelPanel(level, send, maxRows);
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
