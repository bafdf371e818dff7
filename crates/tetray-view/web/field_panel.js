// @ts-check
// Field and range: which field is shown, its data range, a custom range (two numbers) and the
// automatic range (back to the data range: `transfer.range` null).

import { effectiveRange, fieldMeta, formatScalar } from "./transfer.js";
import { el, numberValue, row, section, setValueQuietly } from "./dom.js";

/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */

/** Six significant digits fit the range boxes; the state keeps the exact values unless the user types new ones.
 * @param {number} v */
const shown = (v) => String(Number(v.toPrecision(6)));

export class FieldPanel {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.fieldSelect = el("select", { class: "tv-wide" });
    this.dataRange = el("span", { class: "tv-note" });
    this.lo = el("input", { type: "number", step: "any", class: "tv-num", title: "lowest scalar of the transfer function" });
    this.hi = el("input", { type: "number", step: "any", class: "tv-num", title: "highest scalar of the transfer function" });
    this.autoButton = el("button", { title: "use the field's data range", onclick: () => this.automatic() }, "Auto");
    this.element = section(
      "Field",
      true,
      row("field", this.fieldSelect),
      row("data", this.dataRange),
      row("range", this.lo, el("span", { class: "tv-dash" }, "–"), this.hi, this.autoButton),
    );
    this.fieldSelect.addEventListener("change", () => {
      const name = this.fieldSelect.value;
      ctx.change((s) => {
        s.field = name;
        // A custom range belongs to the old field.
        if (s.transfer) s.transfer = { ...s.transfer, range: null };
      }, { source: this });
    });
    const onRange = () => this.customRange();
    this.lo.addEventListener("change", onRange);
    this.hi.addEventListener("change", onRange);
  }

  customRange() {
    const current = effectiveRange(this.ctx.state(), this.ctx.meta());
    // A box the user did not touch still shows its value rounded: keep the exact one.
    const read = (/** @type {HTMLInputElement} */ box, /** @type {number | null} */ exact) =>
      exact !== null && box.value === shown(exact) ? exact : numberValue(box, exact);
    const lo = read(this.lo, current ? current[0] : null);
    const hi = read(this.hi, current ? current[1] : null);
    if (lo === null || hi === null) return;
    if (!(lo < hi)) {
      this.ctx.toast(`the range needs low < high (got ${formatScalar(lo)} and ${formatScalar(hi)})`);
      this.refresh();
      return;
    }
    this.ctx.change((s) => {
      s.transfer = { ...(s.transfer ?? {}), range: [lo, hi] };
    }, { source: this });
  }

  automatic() {
    this.ctx.change((s) => {
      s.transfer = { ...(s.transfer ?? {}), range: null };
    }, { source: this });
  }

  refresh() {
    const s = this.ctx.state();
    const meta = this.ctx.meta();
    const fields = meta?.fields ?? [];
    const key = fields.map((f) => f.name).join("\n");
    if (this.fieldSelect.dataset.key !== key) {
      this.fieldSelect.dataset.key = key;
      this.fieldSelect.replaceChildren(
        ...fields.map((f) => el("option", { value: f.name }, `${f.name} (${f.association}${f.constant ? ", constant" : ""})`)),
      );
    }
    const field = fieldMeta(s, meta);
    if (field) setValueQuietly(this.fieldSelect, field.name);
    this.dataRange.textContent = field && field.range ? `${formatScalar(field.range[0])} – ${formatScalar(field.range[1])}` : "no finite values";
    const range = effectiveRange(s, meta);
    setValueQuietly(this.lo, range ? shown(range[0]) : "");
    setValueQuietly(this.hi, range ? shown(range[1]) : "");
    this.lo.title = range ? `lowest scalar of the transfer function: ${range[0]}` : "lowest scalar of the transfer function";
    this.hi.title = range ? `highest scalar of the transfer function: ${range[1]}` : "highest scalar of the transfer function";
    const custom = Array.isArray(s.transfer?.range);
    this.autoButton.disabled = !custom;
    this.element.classList.toggle("tv-custom-range", custom);
  }
}
