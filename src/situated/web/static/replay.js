// The timeline: scrub through a run, and step back as well as forward (src/situated/web/rewind.py).
// It adds itself to the page app.js mounted (window.situated) and asks the session to "seek" to a
// tick; every frame says which ticks the timeline reaches (frame.rewind: first, and last, which is
// null in a live run, where the newest tick is now). In a replay (situated serve --replay) the
// world cannot be edited, so the edit tools are turned off.

// How often the timeline looks at the latest frame, and the least time between two seeks while a
// scrub is dragged (each seek simulates up to a snapshot's spacing of ticks on the server).
const LOOK_EVERY_MS = 100;
const SEEK_EVERY_MS = 120;

const MARKUP = `
<legend>timeline</legend>
<button id="back" title="one tick back (←)">◀ back</button>
<input id="scrub" type="range" min="0" max="0" value="0" step="1" aria-label="tick to show" />
<button id="forward" title="one tick forward (→)">forward ▶</button>
<output id="scrub-label"></output>
`;

function whenMounted(then) {
  if (window.situated?.state) then(window.situated);
  else setTimeout(() => whenMounted(then), 20);
}

function timeline(viewer) {
  const { state, send } = viewer;
  const root = document.querySelector("#situated");
  const box = document.createElement("fieldset");
  box.className = "rewind";
  box.innerHTML = MARKUP;
  root.querySelector("#toolbar").append(box);
  const scrub = box.querySelector("#scrub");
  const label = box.querySelector("#scrub-label");
  let dragging = false;
  let lastSeek = 0;
  let pending = null;
  let modeSet = false;

  const exports = root.querySelector("fieldset.exports");
  const recording = document.createElement("a");
  recording.id = "export-recording";
  recording.href = "/export/recording.parquet";
  recording.download = "recording.parquet";
  recording.title = "the trace with what replaying it needs: situated serve --replay recording.parquet";
  recording.textContent = "recording.parquet";
  exports?.insertBefore(recording, exports.querySelector("#fit"));

  function seek(tick) {
    const frame = state.frame;
    if (!frame?.rewind) return;
    const last = frame.rewind.last ?? Number.MAX_SAFE_INTEGER;
    const t = Math.max(frame.rewind.first, Math.min(last, tick));
    pending = null;
    lastSeek = performance.now();
    send({ type: "seek", tick: t });
  }

  function seekSoon(tick) {
    const wait = SEEK_EVERY_MS - (performance.now() - lastSeek);
    if (wait <= 0) seek(tick);
    else {
      if (pending === null) setTimeout(() => pending !== null && seek(pending), wait);
      pending = tick;
    }
  }

  function setMode(hello) {
    if (!hello || modeSet) return;
    modeSet = true;
    if (hello.replay) {
      root.classList.add("replaying");
      const tools = root.querySelector("fieldset.tools");
      if (tools) tools.disabled = true;
      recording.remove();
    }
  }

  function look() {
    setMode(state.hello);
    const frame = state.frame;
    if (!frame?.rewind) return;
    const { first, last } = frame.rewind;
    const max = last ?? frame.tick;
    if (scrub.min !== String(first)) scrub.min = String(first);
    if (scrub.max !== String(max)) scrub.max = String(max);
    if (!dragging && pending === null && scrub.value !== String(frame.tick)) scrub.value = String(frame.tick);
    const text = last === null ? `tick ${frame.tick} (back to ${first})` : `tick ${frame.tick} of ${last}`;
    if (label.textContent !== text) label.textContent = text;
    box.querySelector("#back").disabled = frame.tick <= first;
    box.querySelector("#forward").disabled = last !== null && frame.tick >= last;
  }

  scrub.addEventListener("pointerdown", () => (dragging = true));
  scrub.addEventListener("pointerup", () => (dragging = false));
  scrub.addEventListener("input", () => seekSoon(Number(scrub.value)));
  scrub.addEventListener("change", () => {
    dragging = false;
    seek(Number(scrub.value));
  });
  box.querySelector("#back").addEventListener("click", () => seek((state.frame?.tick ?? 0) - 1));
  box.querySelector("#forward").addEventListener("click", () => seek((state.frame?.tick ?? 0) + 1));
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.target instanceof HTMLTextAreaElement || e.target?.isContentEditable) return;
    if (e.key === "ArrowLeft") seek((state.frame?.tick ?? 0) - 1);
    else if (e.key === "ArrowRight") seek((state.frame?.tick ?? 0) + 1);
  });
  setInterval(look, LOOK_EVERY_MS);
  look();
}

whenMounted(timeline);
