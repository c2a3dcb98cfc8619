// The page `situated serve` serves: the viewer (viewer.js), talking to the server over one WebSocket.

import { attachRuleEditor } from "./editor.js";
import { mount } from "./viewer.js";

// How long to wait before connecting again after the connection closed, and after the server
// closed it with a reason (it turned the page away).
const RETRY_MS = 1000;
const RETRY_REFUSED_MS = 5000;

function websocketTransport() {
  let socket = null;
  let events = null;
  function connect() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    socket = new WebSocket(`${scheme}//${location.host}/ws`);
    socket.addEventListener("open", () => events.connection(""));
    socket.addEventListener("message", (event) => events.message(JSON.parse(event.data), []));
    socket.addEventListener("close", (event) => {
      // The server says why when it turns a page away (too many pages, too many messages): show
      // it, and wait longer before trying again, since trying at once would be turned away too.
      const why = event.reason ? `the server closed this page: ${event.reason}` : "disconnected from the server";
      events.connection(`${why}; retrying…`, event.reason);
      setTimeout(connect, event.reason ? RETRY_REFUSED_MS : RETRY_MS);
    });
  }
  return {
    keys: document,
    start(e) {
      events = e;
      connect();
    },
    send(message) {
      if (!socket || socket.readyState !== WebSocket.OPEN) return false;
      socket.send(JSON.stringify(message));
      return true;
    },
    exportLink(a, name) {
      a.href = `/export/${name}`;
    },
  };
}

// For tests and the benchmark: the page's state, its drawing figures, the view, a way to send, and
// whether the page is idle (nothing to draw and no animation frame asked for).
// The rule editor (editor.js) wraps the transport: it shows itself when the session runs rule layers.
const root = document.querySelector("#situated");
window.situated = mount(root, attachRuleEditor(root, websocketTransport()));
