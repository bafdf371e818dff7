// @ts-check
// The camera buttons over the image: reset, the six axis views (ParaView's: +X looks along +X with +Z
// up; ±Z with +Y up), and the parallel-projection toggle, which keeps what is seen at the focal point.

import { DEFAULT_VIEW_ANGLE, toOrthographic, toPerspective } from "./camera.js";
import { el } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */

const PRESETS = [
  ["reset", "⟲", "reset the camera (the initial orbit)"],
  ["+x", "+X", "look along +X"],
  ["-x", "−X", "look along −X"],
  ["+y", "+Y", "look along +Y"],
  ["-y", "−Y", "look along −Y"],
  ["+z", "+Z", "look along +Z"],
  ["-z", "−Z", "look along −Z"],
];

export class CameraToolbar {
  /** @param {ViewerContext} ctx @param {HTMLElement} container */
  constructor(ctx, container) {
    this.ctx = ctx;
    this.parallel = el("button", { class: "tv-toggle", title: "parallel projection", onclick: () => this.toggleParallel() }, "Parallel");
    container.append(
      ...PRESETS.map(([preset, label, title]) => el("button", { title, onclick: () => this.preset(preset), "data-preset": preset }, label)),
      this.parallel,
    );
  }

  /** @param {string} preset */
  async preset(preset) {
    const orthographic = this.ctx.state().camera.projection === "orthographic";
    try {
      const reply = await this.ctx.request("camera", { preset, orthographic });
      this.ctx.change((s) => {
        s.camera = reply.camera;
      }, { source: this });
    } catch (e) {
      this.ctx.toast(`camera: ${/** @type {Error} */ (e).message}`);
    }
  }

  toggleParallel() {
    this.ctx.change((s) => {
      const camera = s.camera;
      const ui = { ...(s.ui ?? {}) };
      if (camera.projection === "orthographic") {
        s.camera = toPerspective(camera, Number(ui.view_angle) > 0 ? Number(ui.view_angle) : DEFAULT_VIEW_ANGLE);
      } else {
        ui.view_angle = camera.view_angle ?? DEFAULT_VIEW_ANGLE;
        s.camera = toOrthographic(camera);
      }
      s.ui = ui;
    }, { source: this });
  }

  refresh() {
    const on = this.ctx.state().camera?.projection === "orthographic";
    this.parallel.classList.toggle("tv-on", on);
    this.parallel.setAttribute("aria-pressed", String(on));
  }
}
