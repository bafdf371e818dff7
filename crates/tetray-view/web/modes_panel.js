// @ts-check
// Rendering modes: the integrator (exact, bunyk, MIP), shading, early termination, the unit distance,
// the background, and what saved images and the overlay carry.

import { hexToRgb, rgbToHex } from "./transfer.js";
import { el, numberValue, row, section, setValueQuietly } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */

/** The threshold `--early-termination` takes when given without one. */
const DEFAULT_EARLY_TERMINATION = 0.999;

export class ModesPanel {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.integrator = el(
      "select",
      { title: "exact: closed-form emission-absorption; bunyk: the paper's section 2.5 formula; mip: maximum intensity" },
      el("option", { value: "exact" }, "exact"),
      el("option", { value: "bunyk" }, "bunyk (paper)"),
      el("option", { value: "mip" }, "MIP"),
    );
    this.shade = el("input", { type: "checkbox", title: "gradient lighting with a headlight" });
    this.early = el("input", { type: "checkbox", title: "stop a ray once its opacity reaches the threshold (the image is then not exact)" });
    this.earlyValue = el("input", { type: "number", min: 0, max: 1, step: 0.001, class: "tv-num", value: String(DEFAULT_EARLY_TERMINATION) });
    this.unitDistance = el("input", { type: "number", min: 0, step: "any", class: "tv-num", placeholder: "auto", title: "opacity is extinction per this distance; empty: bounding-box diagonal / 100" });
    this.background = el("input", { type: "color", title: "background colour" });
    this.transparent = el("input", { type: "checkbox", title: "keep the opacity in the image's alpha" });
    this.colorbar = el("input", { type: "checkbox", title: "draw the colour bar into saved images and screenshots" });
    this.outline = el("input", { type: "checkbox", title: "draw the bounding box into saved images and screenshots" });
    this.legend = el("input", { type: "checkbox", title: "show the colour legend over the image (page only)" });
    this.axes = el("input", { type: "checkbox", title: "show the orientation axes over the image (page only)" });

    this.element = section(
      "Rendering",
      true,
      row("integrator", this.integrator),
      row("shading", this.shade),
      row("early stop", this.early, this.earlyValue),
      row("unit distance", this.unitDistance),
      row("background", this.background, el("label", { class: "tv-inline" }, this.transparent, " transparent")),
      row("on screen", el("label", {}, this.legend, " legend"), el("label", {}, this.axes, " axes")),
      row("in saved images", el("label", {}, this.colorbar, " colour bar"), el("label", {}, this.outline, " outline")),
    );

    this.integrator.addEventListener("change", () => {
      const value = /** @type {"exact" | "bunyk" | "mip"} */ (this.integrator.value);
      if (value === "mip" && (ctx.state().isosurfaces ?? []).length > 0) {
        ctx.toast("isosurfaces do not combine with MIP; remove them first");
        this.refresh();
        return;
      }
      this.set((s) => (s.integrator = value));
    });
    this.shade.addEventListener("change", () => this.set((s) => (s.shade = this.shade.checked)));
    const onEarly = () => {
      const v = numberValue(this.earlyValue, DEFAULT_EARLY_TERMINATION);
      const t = v !== null && v > 0 && v <= 1 ? v : DEFAULT_EARLY_TERMINATION;
      this.set((s) => (s.early_termination = this.early.checked ? t : null));
    };
    this.early.addEventListener("change", onEarly);
    this.earlyValue.addEventListener("change", () => {
      this.early.checked = true;
      onEarly();
    });
    this.unitDistance.addEventListener("change", () => {
      const v = numberValue(this.unitDistance, null);
      this.set((s) => (s.unit_distance = v !== null && v > 0 ? v : null));
    });
    this.background.addEventListener("input", () => this.set((s) => (s.background = hexToRgb(this.background.value)), true));
    this.background.addEventListener("change", () => this.set((s) => (s.background = hexToRgb(this.background.value))));
    this.transparent.addEventListener("change", () =>
      this.set((s) => (s.background = this.transparent.checked ? "transparent" : hexToRgb(this.background.value))),
    );
    this.colorbar.addEventListener("change", () => this.set((s) => (s.colorbar = this.colorbar.checked)));
    this.outline.addEventListener("change", () => this.set((s) => (s.outline = this.outline.checked)));
    this.legend.addEventListener("change", () => this.set((s) => (s.ui = { ...(s.ui ?? {}), legend: this.legend.checked })));
    this.axes.addEventListener("change", () => this.set((s) => (s.ui = { ...(s.ui ?? {}), axes: this.axes.checked })));
  }

  /**
   * @param {(s: import("./protocol.js").ViewState) => void} edit @param {boolean} [interacting]
   */
  set(edit, interacting = false) {
    this.ctx.change(edit, { interacting, source: this });
  }

  refresh() {
    const s = this.ctx.state();
    setValueQuietly(this.integrator, s.integrator ?? "exact");
    this.shade.checked = !!s.shade;
    const early = s.early_termination;
    this.early.checked = typeof early === "number";
    if (typeof early === "number") setValueQuietly(this.earlyValue, String(early));
    setValueQuietly(this.unitDistance, typeof s.unit_distance === "number" ? String(s.unit_distance) : "");
    const bg = s.background ?? [0, 0, 0];
    this.transparent.checked = bg === "transparent";
    if (Array.isArray(bg)) setValueQuietly(this.background, rgbToHex(bg));
    this.colorbar.checked = !!s.colorbar;
    this.outline.checked = !!s.outline;
    this.legend.checked = s.ui?.legend !== false;
    this.axes.checked = s.ui?.axes !== false;
  }
}
