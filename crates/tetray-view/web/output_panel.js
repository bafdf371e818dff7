// @ts-check
// Saving and loading: a PNG of the view at any size (the `screenshot` request), the state as
// `tetray-state.json` (which `tetray render --state FILE` renders to the same pixels), and loading a
// state file back.

import { chooseFile, download, el, numberValue, readFileText, row, section } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */
/** @typedef {import("./protocol.js").ViewState} ViewState */

/**
 * Checks that a parsed file looks like a state before sending it; the server checks the rest.
 * @param {any} value @returns {string | null} what is wrong, or null
 */
export function stateFileProblem(value) {
  if (value === null || typeof value !== "object" || Array.isArray(value)) return "a state file holds one JSON object";
  if (!("tetray_state" in value)) return 'not a tetray state: no "tetray_state" key';
  if (!value.camera || typeof value.camera !== "object") return 'not a tetray state: no "camera" object';
  return null;
}

export class OutputPanel {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.width = el("input", { type: "number", min: 1, max: 16384, step: 1, class: "tv-num", title: "width in pixels (empty: the view's)" });
    this.height = el("input", { type: "number", min: 1, max: 16384, step: 1, class: "tv-num", title: "height in pixels (empty: the view's)" });
    this.shotButton = el("button", { onclick: () => this.screenshot() }, "Save PNG");
    this.element = section(
      "Save and load",
      false,
      row("image size", this.width, el("span", { class: "tv-dash" }, "×"), this.height, this.shotButton),
      el(
        "div",
        { class: "tv-buttons" },
        el("button", { onclick: () => this.saveState(), title: "download the state: tetray render --state tetray-state.json renders it" }, "Save state"),
        el("button", { onclick: () => this.loadState(), title: "load a state file saved here or written by hand" }, "Load state…"),
      ),
    );
  }

  async screenshot() {
    const s = this.ctx.state();
    const size = s.size ?? [512, 512];
    const width = Math.round(numberValue(this.width, size[0]) ?? size[0]);
    const height = Math.round(numberValue(this.height, size[1]) ?? size[1]);
    const limit = this.ctx.limits()?.max_screenshot_pixels;
    if (!(width >= 1 && height >= 1 && width <= 16384 && height <= 16384)) {
      this.ctx.toast("image sides must be between 1 and 16384 pixels");
      return;
    }
    if (typeof limit === "number" && width * height > limit) {
      this.ctx.toast(`${width}×${height} is more than the server's ${limit} pixels`);
      return;
    }
    this.shotButton.disabled = true;
    this.shotButton.textContent = "Rendering…";
    try {
      // The server renders its current state: the last one sent, which is what the view shows.
      const frame = await this.ctx.request("screenshot", { width, height });
      download(new Blob([frame.payload], { type: "image/png" }), `tetray-${width}x${height}.png`);
    } catch (e) {
      this.ctx.toast(`screenshot: ${/** @type {Error} */ (e).message}`);
    } finally {
      this.shotButton.disabled = false;
      this.shotButton.textContent = "Save PNG";
    }
  }

  saveState() {
    const text = JSON.stringify(this.ctx.state(), null, 2) + "\n";
    download(new Blob([text], { type: "application/json" }), "tetray-state.json");
  }

  async loadState() {
    const file = await chooseFile(".json,application/json");
    if (!file) return;
    let value;
    try {
      value = JSON.parse(await readFileText(file));
    } catch (e) {
      this.ctx.toast(`${file.name}: ${/** @type {Error} */ (e).message}`);
      return;
    }
    const problem = stateFileProblem(value);
    if (problem) {
      this.ctx.toast(`${file.name}: ${problem}`);
      return;
    }
    this.ctx.load(value);
  }

  refresh() {
    const size = this.ctx.state().size;
    if (size) {
      this.width.placeholder = String(size[0]);
      this.height.placeholder = String(size[1]);
    }
  }
}
