// @ts-check
// Time series: a slider over `meta.times` when the mesh has time steps (nothing otherwise). The step
// is kept in `ui.time_index`; the engine does not read time steps yet, so this is the hook for it.

import { el, section } from "./dom.js";
import { formatScalar } from "./transfer.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */

export class TimeSlider {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.slider = el("input", { type: "range", min: 0, max: 0, step: 1, class: "tv-slider tv-wide" });
    this.label = el("span", { class: "tv-note tv-mono" });
    this.element = section("Time", true, el("div", { class: "tv-inline" }, this.slider, this.label));
    this.element.hidden = true;
    const move = (/** @type {boolean} */ interacting) =>
      ctx.change((s) => {
        s.ui = { ...(s.ui ?? {}), time_index: this.slider.valueAsNumber };
      }, { interacting, source: this });
    this.slider.addEventListener("input", () => move(true));
    this.slider.addEventListener("change", () => move(false));
  }

  refresh() {
    const times = this.ctx.meta()?.times;
    if (!Array.isArray(times) || times.length === 0) {
      this.element.hidden = true;
      return;
    }
    this.element.hidden = false;
    this.slider.max = String(times.length - 1);
    const index = Math.min(times.length - 1, Math.max(0, Number(this.ctx.state().ui?.time_index ?? 0) || 0));
    if (document.activeElement !== this.slider) this.slider.value = String(index);
    this.label.textContent = `t = ${formatScalar(Number(times[index]))} (${index + 1}/${times.length})`;
  }
}
