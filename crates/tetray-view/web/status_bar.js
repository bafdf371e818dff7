// @ts-check
// What the viewer tells the user about itself: the connection, the quality of the frame on screen
// (coarse, refining, exact) with its render time and latency, and error toasts.

import { el } from "./dom.js";

/** @typedef {import("./protocol.js").ConnectionStatus} ConnectionStatus */
/** @typedef {import("./protocol.js").FrameHeader} FrameHeader */

/** How long a toast stays. */
const TOAST_MS = 7000;

export class StatusBar {
  constructor() {
    this.dot = el("span", { class: "tv-dot", "data-status": "connecting" });
    this.connection = el("span", { class: "tv-connection" }, this.dot, el("span", { class: "tv-conn-text" }, "connecting"));
    this.quality = el("span", { class: "tv-quality", hidden: true });
    this.times = el("span", { class: "tv-times tv-mono" });
    this.element = el("div", { class: "tv-status" }, this.connection, this.quality, this.times);
    this.toasts = el("div", { class: "tv-toasts", role: "status", "aria-live": "polite" });
  }

  /** @param {ConnectionStatus} status @param {string} [detail] */
  setConnection(status, detail) {
    this.dot.dataset.status = status;
    const text = /** @type {HTMLElement} */ (this.connection.querySelector(".tv-conn-text"));
    text.textContent = detail ? `${status}: ${detail}` : status;
    this.connection.title = detail ?? status;
  }

  /** @param {FrameHeader} header */
  showFrame(header) {
    const quality = header.quality ?? (header.final ? "exact" : "refining");
    this.quality.hidden = false;
    this.quality.textContent = quality;
    this.quality.dataset.quality = quality;
    const parts = [];
    if (typeof header.render_ms === "number") parts.push(`render ${header.render_ms.toFixed(0)} ms`);
    if (typeof header.latency_ms === "number") parts.push(`latency ${header.latency_ms.toFixed(0)} ms`);
    parts.push(`${header.width}×${header.height}${header.stride && header.stride > 1 ? ` (1/${header.stride})` : ""}`);
    this.times.textContent = parts.join(" · ");
  }

  /**
   * Shows a message for a while; click to dismiss.
   * @param {string} message @param {"error" | "info"} [kind]
   */
  toast(message, kind = "error") {
    const item = el("div", { class: `tv-toast tv-toast-${kind}`, title: "click to dismiss" }, message);
    const remove = () => item.remove();
    item.addEventListener("click", remove);
    this.toasts.append(item);
    while (this.toasts.children.length > 4) this.toasts.firstElementChild?.remove();
    setTimeout(remove, TOAST_MS);
  }
}
