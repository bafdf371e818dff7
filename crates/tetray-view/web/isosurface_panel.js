// @ts-check
// Isosurfaces: a list of (value, colour, opacity) rows, added and removed here. Point data only: the
// engine finds them inside each cell, where a cell field is constant.

import { effectiveRange, fieldMeta, hexToRgb, rgbToHex, scalarAt } from "./transfer.js";
import { el, numberValue, section, setValueQuietly } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */
/** @typedef {{value: number, color: number[], opacity: number}} Isosurface */

export class IsosurfacePanel {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.list = el("div", { class: "tv-list" });
    this.note = el("div", { class: "tv-note" });
    this.element = section(
      "Isosurfaces",
      false,
      this.list,
      this.note,
      el("div", { class: "tv-buttons" }, el("button", { onclick: () => this.add() }, "Add isosurface")),
    );
    /** @type {{value: HTMLInputElement, color: HTMLInputElement, opacity: HTMLInputElement}[]} */
    this.rows = [];
  }

  /** @returns {Isosurface[]} */
  isosurfaces() {
    return (this.ctx.state().isosurfaces ?? []).map((i) => ({ value: i.value, color: [...i.color], opacity: i.opacity }));
  }

  /**
   * @param {(list: Isosurface[]) => void} edit @param {boolean} [interacting]
   */
  edit(edit, interacting = false) {
    const list = this.isosurfaces();
    edit(list);
    this.ctx.change((s) => {
      s.isosurfaces = list;
    }, { interacting, source: this });
  }

  add() {
    const s = this.ctx.state();
    if (s.integrator === "mip") {
      this.ctx.toast("isosurfaces do not combine with the MIP integrator");
      return;
    }
    const range = effectiveRange(s, this.ctx.meta());
    const value = range ? scalarAt(0.5, range, !!s.transfer?.log) : 0;
    this.edit((list) => list.push({ value, color: [1, 1, 1], opacity: 0.5 }));
    this.refresh(null);
  }

  /** @param {object | null} [source] */
  refresh(source) {
    const s = this.ctx.state();
    const list = s.isosurfaces ?? [];
    const field = fieldMeta(s, this.ctx.meta());
    this.note.textContent = field && field.association === "cell" ? "cell data has no isosurfaces inside cells: choose a point field" : "";
    if (source !== this || this.rows.length !== list.length) this.build(list.length);
    list.forEach((iso, i) => {
      const r = this.rows[i];
      setValueQuietly(r.value, String(iso.value));
      setValueQuietly(r.color, rgbToHex(iso.color));
      setValueQuietly(r.opacity, String(iso.opacity));
    });
  }

  /** @param {number} count */
  build(count) {
    this.rows = [];
    const items = [];
    for (let i = 0; i < count; i++) {
      const value = el("input", { type: "number", step: "any", class: "tv-num", title: "scalar value" });
      const color = el("input", { type: "color", title: "colour" });
      const opacity = el("input", { type: "number", min: 0, max: 1, step: 0.05, class: "tv-num tv-short", title: "opacity of the surface (0..1)" });
      const remove = el("button", { class: "tv-icon", title: "remove", onclick: () => this.edit((list) => list.splice(i, 1)) }, "×");
      value.addEventListener("change", () => {
        const v = numberValue(value, null);
        if (v !== null) this.edit((list) => (list[i].value = v));
      });
      color.addEventListener("input", () => this.edit((list) => (list[i].color = hexToRgb(color.value)), true));
      color.addEventListener("change", () => this.edit((list) => (list[i].color = hexToRgb(color.value))));
      opacity.addEventListener("change", () => {
        const v = numberValue(opacity, null);
        if (v !== null) this.edit((list) => (list[i].opacity = Math.min(1, Math.max(0, v))));
      });
      this.rows.push({ value, color, opacity });
      items.push(el("div", { class: "tv-list-row" }, el("span", { class: "tv-label" }, `#${i + 1}`), value, color, opacity, remove));
    }
    this.list.replaceChildren(...items);
  }
}
