// @ts-check
// The standalone page of `tetray view`: the viewer over a WebSocket to the same origin (`/ws`; the
// auth cookie was set when the page loaded), reconnecting with a growing delay when the connection
// drops, and the test hook `window.tetrayViewer`.

import { createViewer } from "./viewer.js";

/** @typedef {import("./protocol.js").Transport} Transport */
/** @typedef {import("./protocol.js").ConnectionStatus} ConnectionStatus */

/** Reconnection delays, ms: doubling from the first to the last. */
const RETRY_FIRST_MS = 500;
const RETRY_LAST_MS = 8000;

/**
 * The WebSocket URL of the page's own server.
 * @param {Location} location @returns {string}
 */
export function socketUrl(location) {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${location.host}/ws`;
}

/**
 * A transport over a WebSocket that reconnects; messages sent while disconnected are dropped (the
 * viewer sends its whole state again when the new session says hello).
 * @param {string} url @returns {Transport}
 */
export function webSocketTransport(url) {
  /** @type {((m: any) => void)[]} */
  const texts = [];
  /** @type {((d: ArrayBuffer) => void)[]} */
  const binaries = [];
  /** @type {((s: ConnectionStatus, detail?: string) => void)[]} */
  const statuses = [];
  /** @type {WebSocket | null} */
  let socket = null;
  let delay = RETRY_FIRST_MS;
  let closed = false;
  /** @type {ReturnType<typeof setTimeout> | undefined} */
  let timer;
  /** @param {ConnectionStatus} s @param {string} [detail] */
  const report = (s, detail) => {
    for (const cb of statuses) cb(s, detail);
  };
  const connect = () => {
    report("connecting");
    const ws = new WebSocket(url);
    ws.binaryType = "arraybuffer";
    socket = ws;
    ws.onopen = () => {
      delay = RETRY_FIRST_MS;
      report("open");
    };
    ws.onmessage = (event) => {
      if (typeof event.data === "string") {
        let message;
        try {
          message = JSON.parse(event.data);
        } catch {
          console.warn("tetray: a text message that is not JSON", event.data.slice(0, 200));
          return;
        }
        for (const cb of texts) cb(message);
      } else {
        for (const cb of binaries) cb(/** @type {ArrayBuffer} */ (event.data));
      }
    };
    ws.onclose = (event) => {
      socket = null;
      if (closed) return;
      const why = event.code === 1000 || !event.code ? "" : `code ${event.code}${event.reason ? `, ${event.reason}` : ""}`;
      report("closed", `${why ? why + "; " : ""}retrying in ${(delay / 1000).toFixed(1)} s`);
      timer = setTimeout(connect, delay);
      delay = Math.min(RETRY_LAST_MS, delay * 2);
    };
  };
  // Connect once the viewer has registered its handlers.
  queueMicrotask(connect);
  return {
    send: (m) => {
      if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(m));
    },
    onText: (cb) => texts.push(cb),
    onBinary: (cb) => binaries.push(cb),
    onStatus: (cb) => statuses.push(cb),
    close: () => {
      closed = true;
      clearTimeout(timer);
      if (socket) socket.close();
    },
  };
}

const host = document.getElementById("tetray");
if (host) {
  const viewer = createViewer(host, webSocketTransport(socketUrl(window.location)), { imageId: "tetray-image" });
  /** @type {any} */ (window).tetrayViewer = viewer;
}
