// @ts-check
// Clip planes: add a plane along X, Y or Z through the centre of the bounds, flip it, and drag its
// offset with a slider across the bounds. The engine keeps the side the normal points to.

import { vdot, vlength, vadd, vscale } from "./camera.js";
import { formatScalar } from "./transfer.js";
import { el, section } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */
/** @typedef {{point: number[], normal: number[]}} ClipPlane */
/** @typedef {{min: number[], max: number[]}} Bounds */

/** Slider steps across the bounds. */
const SLIDER_STEPS = 1000;

/**
 * The offsets `n · p / |n|` that a plane of normal `normal` takes over the corners of `bounds`.
 * @param {number[]} normal @param {Bounds} bounds @returns {[number, number]}
 */
export function offsetRange(normal, bounds) {
  const n = vlength(normal) || 1;
  let lo = Infinity;
  let hi = -Infinity;
  for (let c = 0; c < 8; c++) {
    const corner = [0, 1, 2].map((k) => ((c >> k) & 1 ? bounds.max[k] : bounds.min[k]));
    const t = vdot(corner, normal) / n;
    lo = Math.min(lo, t);
    hi = Math.max(hi, t);
  }
  return [lo, hi];
}

/** @param {ClipPlane} plane */
export function planeOffset(plane) {
  return vdot(plane.point, plane.normal) / (vlength(plane.normal) || 1);
}

/**
 * The plane moved along its normal to offset `t` (its point moves along the normal only).
 * @param {ClipPlane} plane @param {number} t @returns {ClipPlane}
 */
export function withOffset(plane, t) {
  const n = vlength(plane.normal) || 1;
  const unit = vscale(plane.normal, 1 / n);
  const point = vadd(plane.point, vscale(unit, t - planeOffset(plane)));
  return { point, normal: [...plane.normal] };
}

/** @param {Bounds} bounds @param {number} axis @returns {ClipPlane} */
export function axisPlane(bounds, axis) {
  const center = [0, 1, 2].map((k) => 0.5 * (bounds.min[k] + bounds.max[k]));
  const normal = [0, 0, 0];
  normal[axis] = 1;
  return { point: center, normal };
}

/** @param {number[]} n */
function normalLabel(n) {
  const axes = ["X", "Y", "Z"];
  const nonzero = n.map((v, k) => [v, k]).filter(([v]) => v !== 0);
  if (nonzero.length === 1) return `${nonzero[0][0] > 0 ? "+" : "−"}${axes[nonzero[0][1]]}`;
  return `(${n.map((v) => formatScalar(v)).join(", ")})`;
}

export class ClipPanel {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.list = el("div", { class: "tv-list" });
    const add = (/** @type {number} */ axis) => () => {
      const bounds = ctx.meta()?.bounds;
      if (!bounds) return;
      this.edit((list) => list.push(axisPlane(bounds, axis)));
      this.refresh(null);
    };
    this.element = section(
      "Clip planes",
      false,
      this.list,
      el(
        "div",
        { class: "tv-buttons" },
        el("span", { class: "tv-label" }, "add"),
        el("button", { onclick: add(0), title: "a plane normal to X through the centre" }, "X"),
        el("button", { onclick: add(1), title: "a plane normal to Y through the centre" }, "Y"),
        el("button", { onclick: add(2), title: "a plane normal to Z through the centre" }, "Z"),
      ),
    );
    /** @type {{slider: HTMLInputElement, label: HTMLElement, offset: HTMLElement}[]} */
    this.rows = [];
  }

  /** @returns {ClipPlane[]} */
  planes() {
    return (this.ctx.state().clip_planes ?? []).map((p) => ({ point: [...p.point], normal: [...p.normal] }));
  }

  /** @param {(list: ClipPlane[]) => void} edit @param {boolean} [interacting] */
  edit(edit, interacting = false) {
    const list = this.planes();
    edit(list);
    this.ctx.change((s) => {
      s.clip_planes = list;
    }, { interacting, source: this });
  }

  /** @param {object | null} [source] */
  refresh(source) {
    const planes = this.ctx.state().clip_planes ?? [];
    if (source !== this || this.rows.length !== planes.length) this.build(planes.length);
    const bounds = this.ctx.meta()?.bounds;
    planes.forEach((p, i) => {
      const r = this.rows[i];
      r.label.textContent = normalLabel(p.normal);
      const t = planeOffset(p);
      r.offset.textContent = formatScalar(t);
      if (bounds && document.activeElement !== r.slider) {
        const [lo, hi] = offsetRange(p.normal, bounds);
        r.slider.value = String(hi > lo ? Math.round(((t - lo) / (hi - lo)) * SLIDER_STEPS) : SLIDER_STEPS / 2);
      }
    });
  }

  /** @param {number} count */
  build(count) {
    this.rows = [];
    const items = [];
    for (let i = 0; i < count; i++) {
      const slider = el("input", { type: "range", min: 0, max: SLIDER_STEPS, step: 1, class: "tv-slider", title: "offset along the normal, across the bounds" });
      const label = el("span", { class: "tv-label tv-mono" });
      const offset = el("span", { class: "tv-note tv-mono" });
      const move = (/** @type {boolean} */ interacting) => {
        const bounds = this.ctx.meta()?.bounds;
        if (!bounds) return;
        this.edit((list) => {
          const [lo, hi] = offsetRange(list[i].normal, bounds);
          list[i] = withOffset(list[i], lo + (slider.valueAsNumber / SLIDER_STEPS) * (hi - lo));
        }, interacting);
      };
      slider.addEventListener("input", () => move(true));
      slider.addEventListener("change", () => move(false));
      const flip = el(
        "button",
        { class: "tv-icon", title: "flip: keep the other side", onclick: () => this.edit((list) => (list[i].normal = list[i].normal.map((v) => (v === 0 ? 0 : -v)))) },
        "⇅",
      );
      const remove = el("button", { class: "tv-icon", title: "remove", onclick: () => this.edit((list) => list.splice(i, 1)) }, "×");
      this.rows.push({ slider, label, offset });
      items.push(el("div", { class: "tv-list-row" }, label, slider, offset, flip, remove));
    }
    this.list.replaceChildren(...items);
  }
}
