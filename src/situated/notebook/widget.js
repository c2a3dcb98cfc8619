// The notebook widget (situated.notebook): the viewer of `situated serve` (web/static/viewer.js),
// its messages carried by the widget's comm (anywidget's model.send and "msg:custom") instead of a
// WebSocket. The kernel drives the same Session the server does.

import { mount } from "./viewer.js";

function commTransport(model, root) {
  let handler = null;
  return {
    keys: root,
    start(events) {
      handler = (message, buffers) => events.message(message, buffers);
      model.on("msg:custom", handler);
      events.connection("");
      // The kernel answers with the hello and a frame carrying the whole world and path.
      model.send({ type: "connect" });
    },
    send(message) {
      model.send(message);
      return true;
    },
    exportLink(a, name) {
      // The kernel sends the file's bytes back (a "file" message), which the viewer saves.
      a.href = "#";
      a.addEventListener("click", (e) => {
        e.preventDefault();
        model.send({ type: "export", name });
      });
    },
    stop() {
      if (handler) model.off("msg:custom", handler);
    },
  };
}

export default {
  render({ model, el }) {
    const root = document.createElement("div");
    root.className = "situated widget";
    root.tabIndex = 0; // so that its keyboard shortcuts (space, Delete) work once it is clicked
    el.append(root);
    const viewer = mount(root, commTransport(model, root));
    root.situated = viewer; // for tests and the benchmark, as window.situated is on the page
    return () => viewer.destroy();
  },
};
