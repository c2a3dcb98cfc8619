// The rule editor: each rule layer's program in an editor, with Apply, Download and Load, and
// "Export scenario" (src/situated/web/axioms.py is the server's side).
//
// The editor is CodeMirror 5.65.19 (codemirror.js, codemirror.css), with its simple-mode addon
// (codemirror-simple.js) for the highlighting and its lint addon (codemirror-lint.js and .css) for
// the errors at their line and column: the files of the npm package codemirror@5.65.19 (obtained
// with `npm pack codemirror@5.65.19`), unchanged but for a first comment line, under the MIT licence
// (CODEMIRROR-LICENSE). They are plain scripts, no bundler, served by the server like the page's
// own files, so the editor works offline. A well-kept editor rather than a textarea of our own:
// line numbers, highlighting, undo and marks at a line and column are what it is made for.
//
// attachRuleEditor(root, transport) wraps the page's transport: every message still reaches the
// viewer; a hello that says the session runs rule layers adds the editor under the viewer.

const VENDOR_SCRIPTS = ["codemirror.js", "codemirror-simple.js", "codemirror-lint.js"];
const VENDOR_STYLES = ["codemirror.css", "codemirror-lint.css"];
let vendorLoaded = null;

function loadVendor() {
  // The scripts in order: each addon needs the CodeMirror global the first one defines.
  if (vendorLoaded) return vendorLoaded;
  for (const name of VENDOR_STYLES) {
    const link = document.createElement("link");
    link.rel = "stylesheet";
    link.href = `/static/${name}`;
    document.head.append(link);
  }
  vendorLoaded = VENDOR_SCRIPTS.reduce(
    (ready, name) =>
      ready.then(
        () =>
          new Promise((resolve, reject) => {
            const script = document.createElement("script");
            script.src = `/static/${name}`;
            script.onload = resolve;
            script.onerror = () => reject(new Error(`cannot load ${name}`));
            document.head.append(script);
          }),
      ),
    Promise.resolve(),
  ).then(defineMode);
  return vendorLoaded;
}

function defineMode() {
  // The rule language of docs/rules.md: % comments, :- declarations, <- and ∧, variables in capitals.
  window.CodeMirror.defineSimpleMode("situated-rules", {
    start: [
      { regex: /%.*/, token: "comment" },
      { regex: /'(?:[^'\\]|\\.)*'?/, token: "string" },
      { regex: /"(?:[^"\\]|\\.)*"?/, token: "string" },
      { regex: /:-/, token: "meta" },
      { regex: /\b(?:input|output|external)\b/, token: "keyword" },
      { regex: /\b(?:val|was|assign|is|mod|rem|not|true|fail|false)\b/, token: "builtin" },
      { regex: /\d+(?:\.\d+)?(?:[eE][+-]?\d+)?/, token: "number" },
      { regex: /[A-Z_][A-Za-z0-9_]*/, token: "variable-2" },
      { regex: /[a-z][A-Za-z0-9_]*/, token: "atom" },
      { regex: /<-|∧|∨|¬|\\\+|=<|>=|=:=|=\\=|\\=|[-+*/^<>=;&|]/, token: "operator" },
    ],
    meta: { lineComment: "%" },
  });
}

const PANEL = `
<h2>rules <small>(each rule layer's program; Apply runs it from the next tick)</small></h2>
<div class="rules-layers"></div>
`;

const LAYER = `
<h3><span class="name"></span> layer <small class="from"></small></h3>
<div class="rules-editor"></div>
<div class="rules-buttons">
  <button class="apply" title="check the program on the server and, with no errors, run it from the next tick">apply</button>
  <button class="download" title="save this program as a file">download</button>
  <label class="load">load file <input type="file" accept=".pl,.txt,text/plain" /></label>
  <span class="rules-status" aria-live="polite"></span>
</div>
<ul class="diagnostics"></ul>
`;

export function attachRuleEditor(root, transport) {
  let events = null;
  let panel = null;
  let maxBytes = 128 * 1024;
  let refs = 1_000_000;
  const layers = {}; // name -> { cm, received, annotations, block }
  const pending = new Map(); // ref -> layer name
  const exposed = { layers, ready: null, checked: [] };
  window.situatedRules = exposed; // for the tests: the editors and the server's last answers

  function send(message) {
    return transport.send(message);
  }

  function status(layer, text, kind) {
    const el = layer.block.querySelector(".rules-status");
    el.textContent = text;
    el.dataset.kind = kind || "";
  }

  function showDiagnostics(layer, diagnostics) {
    const cm = layer.cm;
    const CM = window.CodeMirror;
    layer.annotations = diagnostics.map((d) => {
      const line = Math.max(0, Math.min(cm.lineCount() - 1, d.line - 1));
      const ch = Math.max(0, d.column - 1);
      const token = cm.getTokenAt(CM.Pos(line, ch + 1), true);
      const end = token && token.end > ch ? token.end : ch + 1;
      return { from: CM.Pos(line, ch), to: CM.Pos(line, end), message: d.message, severity: d.severity };
    });
    cm.performLint();
    const list = layer.block.querySelector(".diagnostics");
    list.replaceChildren(
      ...diagnostics.map((d) => {
        const item = document.createElement("li");
        item.dataset.severity = d.severity;
        item.dataset.line = String(d.line);
        item.textContent = `${d.line}:${d.column}: ${d.severity}: ${d.message}`;
        item.addEventListener("click", () => {
          cm.focus();
          cm.setCursor(CM.Pos(d.line - 1, Math.max(0, d.column - 1)));
        });
        return item;
      }),
    );
  }

  function apply(name) {
    const layer = layers[name];
    const text = layer.cm.getValue();
    const bytes = new TextEncoder().encode(text).length;
    if (bytes > maxBytes) {
      status(layer, `the program has ${bytes} bytes; at most ${maxBytes} may be sent`, "error");
      return;
    }
    const ref = ++refs;
    pending.set(ref, name);
    if (send({ type: "rules_apply", layer: name, text, ref }) === false) {
      status(layer, "not connected: not sent", "error");
      return;
    }
    status(layer, "checking…", "");
  }

  function download(name) {
    const blob = new Blob([layers[name].cm.getValue()], { type: "text/plain" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `${name}.pl`;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  async function load(name, input) {
    const file = input.files && input.files[0];
    input.value = "";
    if (!file) return;
    const layer = layers[name];
    if (file.size > maxBytes) {
      status(layer, `${file.name}: ${file.size} bytes; a program may have at most ${maxBytes}`, "error");
      return;
    }
    layer.cm.setValue(await file.text());
    status(layer, `loaded ${file.name}: apply to run it`, "");
  }

  function makeLayer(name) {
    const block = document.createElement("section");
    block.className = "rules-layer";
    block.dataset.layer = name;
    block.innerHTML = LAYER;
    block.querySelector(".name").textContent = name;
    panel.querySelector(".rules-layers").append(block);
    const layer = { block, received: "", annotations: [], cm: null };
    layer.cm = window.CodeMirror(block.querySelector(".rules-editor"), {
      value: "",
      mode: "situated-rules",
      lineNumbers: true,
      gutters: ["CodeMirror-lint-markers"],
      lint: { getAnnotations: () => layer.annotations, lintOnChange: false },
      indentUnit: 4,
      viewportMargin: 20,
    });
    block.querySelector(".apply").addEventListener("click", () => apply(name));
    block.querySelector(".download").addEventListener("click", () => download(name));
    const input = block.querySelector("input[type=file]");
    input.addEventListener("change", () => load(name, input));
    layers[name] = layer;
    return layer;
  }

  function onRules(m) {
    if (typeof m.max_program_bytes === "number") maxBytes = m.max_program_bytes;
    for (const l of m.layers) {
      const layer = layers[l.name] || makeLayer(l.name);
      // A program another page applied replaces this one's only if it has no edits of its own.
      if (layer.cm.getValue() === layer.received || layer.received === "") layer.cm.setValue(l.text);
      layer.received = l.text;
      layer.block.querySelector(".from").textContent = l.from_tick > 1 ? `(running since tick ${l.from_tick})` : "";
    }
  }

  function onChecked(m) {
    exposed.checked.push(m);
    const layer = layers[m.layer];
    if (!layer) return;
    pending.delete(m.ref);
    showDiagnostics(layer, m.diagnostics);
    const errors = m.diagnostics.filter((d) => d.severity === "error").length;
    const warnings = m.diagnostics.length - errors;
    if (m.ok) {
      layer.received = layer.cm.getValue();
      status(layer, `applied: runs from tick ${m.from_tick}` + (warnings ? ` (${warnings} warnings)` : ""), "ok");
    } else {
      status(layer, `not applied: ${errors} error(s), ${warnings} warning(s); the robot runs on unchanged`, "error");
    }
  }

  function onError(m) {
    const name = pending.get(m.ref);
    if (name === undefined) return;
    pending.delete(m.ref);
    status(layers[name], `not applied: ${m.message}`, "error");
  }

  function addExportLink() {
    const exports = root.querySelector(".exports");
    if (!exports || exports.querySelector("#export-scenario")) return;
    const a = document.createElement("a");
    a.id = "export-scenario";
    a.dataset.export = "scenario.zip";
    a.download = "scenario.zip";
    a.title = "the world (with its events), the plan and the rule programs: situated run scenario.zip runs it again";
    a.textContent = "scenario.zip";
    transport.exportLink(a, "scenario.zip");
    exports.querySelector("#fit")?.before(a);
  }

  function onHello(m) {
    addExportLink();
    if (!m.rules_editor) return;
    if (!panel) {
      panel = document.createElement("section");
      panel.id = "rules";
      panel.innerHTML = PANEL;
      const errors = root.querySelector("#errors");
      if (errors) errors.before(panel);
      else root.append(panel);
    }
    exposed.ready = loadVendor().then(() => send({ type: "rules_get", ref: ++refs }));
  }

  function onMessage(m) {
    if (m.type === "hello") onHello(m);
    else if (m.type === "rules") exposed.ready.then(() => onRules(m));
    else if (m.type === "rules_checked") onChecked(m);
    else if (m.type === "error" && m.ref != null) onError(m);
  }

  // The viewer's shortcuts (space plays, Delete deletes) are not for key presses in the editor, whose
  // input is a textarea the viewer does not know of.
  const wrapped = new Map();
  const keys = {
    addEventListener(type, fn, options) {
      const w = (e) => {
        if (panel && e.target instanceof Node && panel.contains(e.target)) return;
        fn(e);
      };
      wrapped.set(fn, w);
      transport.keys.addEventListener(type, w, options);
    },
    removeEventListener(type, fn, options) {
      transport.keys.removeEventListener(type, wrapped.get(fn) || fn, options);
      wrapped.delete(fn);
    },
  };

  return {
    ...transport,
    keys,
    start(e) {
      events = e;
      transport.start({
        ...e,
        message(m, buffers) {
          events.message(m, buffers);
          onMessage(m);
        },
      });
    },
    send: (message) => transport.send(message),
    exportLink: (a, name) => transport.exportLink(a, name),
  };
}
