// @ts-check
// The transfer-function editor: the field's histogram with the opacity polyline over it, and below it
// the colour strip with its stops; built-in colour maps, `tf auto`, import and export.
//
// Opacity is extinction per unit distance (README, "Optical model"), so values above 1 are ordinary;
// the plot's top is a setting ("max opacity", `ui.tf_max_opacity`), automatic when empty.
// Colour and opacity nodes are separate lists, as tetray's JSON keeps them.

import { colorAt, cssColor, effectiveRange, explicitTransfer, fieldMeta, formatScalar, hexToRgb, histogramHeights, insertNode, moveNode, opacityAt, removeNode, rgbToHex, scalarAt } from "./transfer.js";
import { chooseFile, download, el, fitCanvas, readFileText, section } from "./dom.js";

/** @typedef {import("./protocol.js").ViewState} ViewState */
/** @typedef {import("./protocol.js").MeshMeta} MeshMeta */
/** @typedef {import("./protocol.js").TransferState} TransferState */
/** @typedef {import("./viewer.js").ViewerContext} ViewerContext */

/** Histogram bins requested. */
const HISTOGRAM_BINS = 256;
/** Pixels around a node that pick it. */
const PICK_RADIUS = 7;
/** Plot margins, CSS pixels. */
const PLOT_PAD = { left: 8, right: 8, top: 8, bottom: 4 };

/**
 * The top of the opacity axis when the user has not set one: the largest node rounded up to 1, 2 or 5
 * times a power of ten, at least 1.
 * @param {number[][]} opacity
 */
export function automaticOpacityTop(opacity) {
  const top = Math.max(1e-12, ...opacity.map((n) => n[1])) * 1.05;
  const p = Math.pow(10, Math.floor(Math.log10(top)));
  const m = [1, 2, 5, 10].find((k) => k * p >= top) ?? 10;
  return Math.max(1, m * p);
}

export class TransferEditor {
  /** @param {ViewerContext} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    /** @type {{key: string, counts: number[]} | null} */
    this.histogram = null;
    this.histogramKey = "";
    /** Selected node: which list and index. @type {{list: "color" | "opacity", index: number} | null} */
    this.selected = null;
    /** @type {{list: "color" | "opacity", index: number, moved: boolean, pointer: number} | null} */
    this.drag = null;
    /** A click on the empty strip adds a stop at pointerup when the pointer did not move. */
    this.pendingAdd = /** @type {{u: number, pointer: number} | null} */ (null);
    /** The text of the imported file, kept for choosing another preset from it. */
    this.importedText = "";

    this.plot = el("canvas", { class: "tv-tf-plot", tabindex: 0, title: "opacity: drag points, click to add, right-click or Delete to remove" });
    this.strip = el("canvas", { class: "tv-tf-strip", tabindex: 0, title: "colours: drag stops, click to add, double-click to edit, right-click or Delete to remove" });
    this.scaleRow = el("div", { class: "tv-tf-scale" });
    this.readout = el("div", { class: "tv-readout" }, "\u00a0");
    this.colorInput = el("input", { type: "color", class: "tv-hidden-color" });
    /** The colour stop that the colour input edits. */
    this.colorTarget = -1;

    this.mapSelect = el("select", { title: "replace the colours by a built-in colour map (opacity is kept)" });
    this.presetSelect = el("select", { title: "the presets in the imported file", hidden: true });
    this.logCounts = el("input", { type: "checkbox" });
    this.logScale = el("input", { type: "checkbox" });
    this.maxOpacity = el("input", { type: "number", min: 0, step: "any", placeholder: "auto", class: "tv-num" });

    const autoButton = el("button", { onclick: () => this.auto(), title: "tetray tf auto: clear at the dominant values, opaque where values are rare" }, "Auto");
    const importButton = el("button", { onclick: () => this.importFile(), title: "tetray JSON, the paper's text format, or a ParaView preset file" }, "Import…");
    const exportButton = el("button", { onclick: () => this.exportFile(), title: "download the transfer function as tetray JSON" }, "Export");

    this.element = section(
      "Transfer function",
      true,
      el("div", { class: "tv-buttons" }, this.mapSelect, autoButton, importButton, exportButton),
      this.presetSelect,
      el("div", { class: "tv-tf" }, this.plot, this.strip, this.scaleRow),
      this.readout,
      el(
        "div",
        { class: "tv-inline" },
        el("label", { title: "log10 count axis for the histogram" }, this.logCounts, " log counts"),
        el("label", { title: "map scalars logarithmically (transfer.log; the range must be positive)" }, this.logScale, " log scale"),
        el("label", { title: "top of the opacity axis (extinction per unit distance; empty: automatic)" }, "max ", this.maxOpacity),
      ),
      this.colorInput,
    );

    this.bindControls();
    this.bindPlot();
    this.bindStrip();
  }

  /** The transfer function with explicit nodes, or null while a colour map's colours are not known. */
  transfer() {
    const t = this.ctx.state().transfer ?? {};
    return explicitTransfer(t, this.ctx.colormaps);
  }

  /**
   * Applies `edit` to an explicit copy of the transfer function and sends the state.
   * @param {(t: TransferState) => void} edit @param {boolean} interacting
   */
  editTransfer(edit, interacting) {
    const t = this.transfer();
    if (!t) return;
    edit(t);
    this.ctx.change((s) => {
      s.transfer = t;
    }, { interacting, source: this });
  }

  /** The top of the opacity axis. */
  opacityTop() {
    const ui = this.ctx.state().ui ?? {};
    const t = this.transfer();
    const set = Number(ui.tf_max_opacity);
    if (Number.isFinite(set) && set > 0) return set;
    return automaticOpacityTop(t?.opacity ?? [[0, 1]]);
  }

  bindControls() {
    this.mapSelect.addEventListener("change", async () => {
      const name = this.mapSelect.value;
      this.mapSelect.value = "";
      if (!name) return;
      try {
        const reply = await this.ctx.request("colormap", { name });
        const colors = reply.transfer?.color;
        if (!Array.isArray(colors)) throw new Error(`colour map ${name} came without colours`);
        this.ctx.colormaps[name] = { color: colors, opacity: reply.transfer.opacity };
        this.editTransfer((t) => {
          t.color = colors;
          delete t.colormap;
        }, false);
      } catch (e) {
        this.ctx.toast(/** @type {Error} */ (e).message);
      }
    });
    this.presetSelect.addEventListener("change", () => this.parseImported(this.presetSelect.value));
    this.logCounts.addEventListener("change", () => {
      this.ctx.change((s) => {
        s.ui = { ...(s.ui ?? {}), tf_log_counts: this.logCounts.checked };
      }, { source: this });
    });
    this.logScale.addEventListener("change", () => {
      const s = this.ctx.state();
      const range = effectiveRange(s, this.ctx.meta());
      if (this.logScale.checked && range && !(range[0] > 0 && range[1] > 0)) {
        this.ctx.toast(`a log scale needs a positive range; the range is ${formatScalar(range[0])} to ${formatScalar(range[1])}`);
        this.logScale.checked = false;
        return;
      }
      const checked = this.logScale.checked;
      this.editTransfer((t) => {
        t.log = checked;
      }, false);
    });
    this.maxOpacity.addEventListener("change", () => {
      const v = this.maxOpacity.valueAsNumber;
      this.ctx.change((s) => {
        const ui = { ...(s.ui ?? {}) };
        if (Number.isFinite(v) && v > 0) ui.tf_max_opacity = v;
        else delete ui.tf_max_opacity;
        s.ui = ui;
      }, { source: this });
    });
    this.colorInput.addEventListener("input", () => this.applyPickedColor(true));
    this.colorInput.addEventListener("change", () => this.applyPickedColor(false));
  }

  /** @param {boolean} interacting */
  applyPickedColor(interacting) {
    const index = this.colorTarget;
    const t = this.transfer();
    if (!t || !t.color || index < 0 || index >= t.color.length) return;
    const rgb = hexToRgb(this.colorInput.value);
    this.editTransfer((tt) => {
      tt.color = moveNode(/** @type {number[][]} */ (tt.color), index, tt.color?.[index][0] ?? 0, rgb);
    }, interacting);
  }

  /** @param {number} index */
  pickColor(index) {
    const t = this.transfer();
    if (!t || !t.color) return;
    this.colorTarget = index;
    this.colorInput.value = rgbToHex(t.color[index].slice(1));
    try {
      this.colorInput.showPicker();
    } catch {
      this.colorInput.click();
    }
  }

  // ---- the opacity plot ----

  /** Plot geometry in CSS pixels. */
  plotBox() {
    const width = Math.max(1, this.plot.clientWidth);
    const height = Math.max(1, this.plot.clientHeight);
    const x0 = PLOT_PAD.left;
    const x1 = width - PLOT_PAD.right;
    const y0 = PLOT_PAD.top;
    const y1 = height - PLOT_PAD.bottom;
    const top = this.opacityTop();
    return {
      width,
      height,
      x0,
      x1,
      y0,
      y1,
      top,
      /** @param {number} u */ x: (u) => x0 + u * (x1 - x0),
      /** @param {number} o */ y: (o) => y1 - (o / top) * (y1 - y0),
      /** @param {number} x */ u: (x) => Math.min(1, Math.max(0, (x - x0) / (x1 - x0))),
      /** @param {number} y */ o: (y) => Math.min(top, Math.max(0, ((y1 - y) / (y1 - y0)) * top)),
    };
  }

  /** @param {PointerEvent | MouseEvent} e @param {HTMLCanvasElement} canvas */
  local(e, canvas) {
    const r = canvas.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  /** @param {number} x @param {number} y @returns {number} the opacity node under (x, y), or -1 */
  pickOpacity(x, y) {
    const t = this.transfer();
    if (!t || !t.opacity) return -1;
    const box = this.plotBox();
    let best = -1;
    let bestD = PICK_RADIUS;
    t.opacity.forEach((n, i) => {
      const d = Math.hypot(box.x(n[0]) - x, box.y(Math.min(n[1], box.top)) - y);
      if (d <= bestD) {
        best = i;
        bestD = d;
      }
    });
    return best;
  }

  bindPlot() {
    const plot = this.plot;
    plot.addEventListener("contextmenu", (e) => {
      e.preventDefault();
      const { x, y } = this.local(e, plot);
      const i = this.pickOpacity(x, y);
      if (i >= 0) this.removeSelected({ list: "opacity", index: i });
    });
    plot.addEventListener("pointerdown", (e) => {
      if (e.button !== 0) return;
      e.preventDefault();
      plot.focus({ preventScroll: true });
      const t = this.transfer();
      if (!t || !t.opacity) return;
      const { x, y } = this.local(e, plot);
      let index = this.pickOpacity(x, y);
      if (index < 0) {
        const box = this.plotBox();
        const added = insertNode(t.opacity, [box.u(x), box.o(y)]);
        index = added.index;
        this.editTransfer((tt) => {
          tt.opacity = added.nodes;
        }, true);
      }
      this.selected = { list: "opacity", index };
      this.drag = { list: "opacity", index, moved: false, pointer: e.pointerId };
      plot.setPointerCapture(e.pointerId);
      this.draw();
    });
    plot.addEventListener("pointermove", (e) => {
      const { x, y } = this.local(e, plot);
      const box = this.plotBox();
      this.showReadout(box.u(x), box.o(y));
      const drag = this.drag;
      if (!drag || drag.list !== "opacity" || drag.pointer !== e.pointerId) return;
      drag.moved = true;
      this.editTransfer((t) => {
        t.opacity = moveNode(/** @type {number[][]} */ (t.opacity), drag.index, box.u(x), [box.o(y)]);
      }, true);
    });
    const end = (/** @type {PointerEvent} */ e) => {
      const drag = this.drag;
      if (!drag || drag.list !== "opacity" || drag.pointer !== e.pointerId) return;
      this.drag = null;
      this.editTransfer(() => {}, false);
    };
    plot.addEventListener("pointerup", end);
    plot.addEventListener("pointercancel", end);
    plot.addEventListener("pointerleave", () => {
      if (!this.drag) this.readout.textContent = "\u00a0";
    });
    plot.addEventListener("keydown", (e) => this.onKey(e));
  }

  // ---- the colour strip ----

  /** @param {number} x @returns {number} the colour stop under x, or -1 */
  pickColorStop(x) {
    const t = this.transfer();
    if (!t || !t.color) return -1;
    const box = this.plotBox();
    let best = -1;
    let bestD = PICK_RADIUS;
    t.color.forEach((n, i) => {
      const d = Math.abs(box.x(n[0]) - x);
      if (d <= bestD) {
        best = i;
        bestD = d;
      }
    });
    return best;
  }

  bindStrip() {
    const strip = this.strip;
    strip.addEventListener("contextmenu", (e) => {
      e.preventDefault();
      const i = this.pickColorStop(this.local(e, strip).x);
      if (i >= 0) this.removeSelected({ list: "color", index: i });
    });
    strip.addEventListener("pointerdown", (e) => {
      if (e.button !== 0) return;
      e.preventDefault();
      strip.focus({ preventScroll: true });
      const { x } = this.local(e, strip);
      const index = this.pickColorStop(x);
      if (index >= 0) {
        this.selected = { list: "color", index };
        this.drag = { list: "color", index, moved: false, pointer: e.pointerId };
        strip.setPointerCapture(e.pointerId);
      } else {
        this.pendingAdd = { u: this.plotBox().u(x), pointer: e.pointerId };
      }
      this.draw();
    });
    strip.addEventListener("pointermove", (e) => {
      const { x } = this.local(e, strip);
      const u = this.plotBox().u(x);
      const t = this.transfer();
      if (t && t.color) {
        const rgb = colorAt(t.color, u);
        this.readout.textContent = `${this.scalarLabel(u)}   rgb ${rgb.map((c) => c.toFixed(3)).join(" ")}`;
      }
      const drag = this.drag;
      if (!drag || drag.list !== "color" || drag.pointer !== e.pointerId) return;
      drag.moved = true;
      this.editTransfer((tt) => {
        tt.color = moveNode(/** @type {number[][]} */ (tt.color), drag.index, u);
      }, true);
    });
    strip.addEventListener("pointerup", (e) => {
      const drag = this.drag;
      if (drag && drag.list === "color" && drag.pointer === e.pointerId) {
        this.drag = null;
        if (drag.moved) this.editTransfer(() => {}, false);
        return;
      }
      const add = this.pendingAdd;
      this.pendingAdd = null;
      if (!add || add.pointer !== e.pointerId) return;
      const t = this.transfer();
      if (!t || !t.color) return;
      const added = insertNode(t.color, [add.u, ...colorAt(t.color, add.u)]);
      this.editTransfer((tt) => {
        tt.color = added.nodes;
      }, false);
      this.selected = { list: "color", index: added.index };
      this.pickColor(added.index);
    });
    strip.addEventListener("pointercancel", () => {
      this.drag = null;
      this.pendingAdd = null;
    });
    strip.addEventListener("dblclick", (e) => {
      const i = this.pickColorStop(this.local(e, strip).x);
      if (i >= 0) this.pickColor(i);
    });
    strip.addEventListener("keydown", (e) => this.onKey(e));
  }

  /** @param {KeyboardEvent} e */
  onKey(e) {
    if ((e.key === "Delete" || e.key === "Backspace") && this.selected) {
      e.preventDefault();
      this.removeSelected(this.selected);
    }
  }

  /** @param {{list: "color" | "opacity", index: number}} which */
  removeSelected(which) {
    const t = this.transfer();
    if (!t) return;
    const nodes = which.list === "color" ? t.color : t.opacity;
    if (!nodes || nodes.length <= 1) {
      this.ctx.toast(`a transfer function keeps at least one ${which.list} node`);
      return;
    }
    this.editTransfer((tt) => {
      if (which.list === "color") tt.color = removeNode(/** @type {number[][]} */ (tt.color), which.index);
      else tt.opacity = removeNode(/** @type {number[][]} */ (tt.opacity), which.index);
    }, false);
    this.selected = null;
  }

  /** @param {number} u */
  scalarLabel(u) {
    const s = this.ctx.state();
    const range = effectiveRange(s, this.ctx.meta());
    if (!range) return `u ${u.toFixed(3)}`;
    return `${fieldMeta(s, this.ctx.meta())?.name ?? "s"} = ${formatScalar(scalarAt(u, range, !!s.transfer?.log))}`;
  }

  /** @param {number} u @param {number} o */
  showReadout(u, o) {
    const t = this.transfer();
    const at = t && t.opacity ? opacityAt(t.opacity, u) : 0;
    this.readout.textContent = `${this.scalarLabel(u)}   opacity ${formatScalar(at)}   (cursor ${formatScalar(o)})`;
  }

  // ---- requests ----

  async auto() {
    const s = this.ctx.state();
    const field = fieldMeta(s, this.ctx.meta());
    if (!field) return;
    try {
      const reply = await this.ctx.request("tf_auto", { field: field.name });
      this.replaceTransfer(reply.transfer);
    } catch (e) {
      this.ctx.toast(/** @type {Error} */ (e).message);
    }
  }

  async importFile() {
    const file = await chooseFile(".json,.txt,.tf,.dat,text/plain,application/json");
    if (!file) return;
    if (file.size > 1 << 20) {
      this.ctx.toast(`${file.name} is larger than 1 MiB`);
      return;
    }
    try {
      this.importedText = await readFileText(file);
    } catch (e) {
      this.ctx.toast(/** @type {Error} */ (e).message);
      return;
    }
    this.presetSelect.replaceChildren();
    this.presetSelect.hidden = true;
    await this.parseImported(undefined);
  }

  /** @param {string | undefined} preset */
  async parseImported(preset) {
    try {
      const reply = await this.ctx.request("parse_tf", preset ? { text: this.importedText, preset } : { text: this.importedText });
      const presets = Array.isArray(reply.presets) ? reply.presets : [];
      if (presets.length > 1 && !preset) {
        this.presetSelect.replaceChildren(...presets.map((/** @type {string} */ p) => el("option", { value: p }, p)));
        this.presetSelect.hidden = false;
      }
      if (preset) this.presetSelect.value = preset;
      this.replaceTransfer(reply.transfer);
    } catch (e) {
      this.ctx.toast(/** @type {Error} */ (e).message);
    }
  }

  exportFile() {
    const t = this.transfer();
    if (!t) return;
    download(new Blob([JSON.stringify(t, null, 2) + "\n"], { type: "application/json" }), "tetray-tf.json");
  }

  /** @param {TransferState} transfer */
  replaceTransfer(transfer) {
    if (!transfer || typeof transfer !== "object") return;
    this.ctx.change((s) => {
      s.transfer = transfer;
      if (s.ui) delete s.ui.tf_max_opacity;
    }, { source: this });
  }

  /** Asks for the histogram of the shown field and range, unless it is the one we have. */
  requestHistogram() {
    const s = this.ctx.state();
    const meta = this.ctx.meta();
    const field = fieldMeta(s, meta);
    const range = effectiveRange(s, meta);
    if (!field || !range) return;
    const log = !!s.transfer?.log;
    const key = JSON.stringify([field.name, range, log]);
    if (key === this.histogramKey) return;
    this.histogramKey = key;
    this.ctx
      .request("histogram", { field: field.name, bins: HISTOGRAM_BINS, log, range })
      .then((reply) => {
        if (this.histogramKey !== key) return;
        this.histogram = { key, counts: Array.isArray(reply.counts) ? reply.counts : [] };
        this.draw();
      })
      .catch((e) => {
        if (this.histogramKey === key) this.histogramKey = "";
        this.ctx.toast(`histogram: ${/** @type {Error} */ (e).message}`);
      });
  }

  /** Fetches the colours of a named colour map that the state uses without listing them. */
  requestColormapIfNeeded() {
    const t = this.ctx.state().transfer ?? {};
    const name = t.colormap ?? "viridis";
    if ((t.color && t.opacity) || this.ctx.colormaps[name] || this.ctx.colormapsPending.has(name)) return;
    this.ctx.colormapsPending.add(name);
    this.ctx
      .request("colormap", { name })
      .then((reply) => {
        this.ctx.colormaps[name] = { color: reply.transfer.color, opacity: reply.transfer.opacity };
        this.ctx.refresh();
      })
      .catch((e) => this.ctx.toast(`colour map ${name}: ${/** @type {Error} */ (e).message}`))
      .finally(() => this.ctx.colormapsPending.delete(name));
  }

  // ---- refresh and drawing ----

  /** Brings the controls up to date with the state. */
  refresh() {
    const s = this.ctx.state();
    const meta = this.ctx.meta();
    const names = meta?.colormaps ?? [];
    if (this.mapSelect.options.length !== names.length + 1) {
      this.mapSelect.replaceChildren(
        el("option", { value: "" }, "Colour map…"),
        ...names.map((n) => el("option", { value: n }, n)),
      );
    }
    this.logCounts.checked = s.ui?.tf_log_counts !== false;
    this.logScale.checked = !!s.transfer?.log;
    if (document.activeElement !== this.maxOpacity) {
      const set = Number(s.ui?.tf_max_opacity);
      this.maxOpacity.value = Number.isFinite(set) && set > 0 ? String(set) : "";
      this.maxOpacity.placeholder = `auto ${formatScalar(this.opacityTop())}`;
    }
    this.requestColormapIfNeeded();
    this.requestHistogram();
    this.draw();
  }

  draw() {
    this.drawPlot();
    this.drawStrip();
    this.drawScale();
  }

  drawPlot() {
    const { ctx } = fitCanvas(this.plot);
    const box = this.plotBox();
    ctx.clearRect(0, 0, box.width, box.height);
    ctx.fillStyle = "#15171c";
    ctx.fillRect(box.x0, box.y0, box.x1 - box.x0, box.y1 - box.y0);
    // Grid: quarters of the opacity axis.
    ctx.strokeStyle = "rgba(255,255,255,0.06)";
    ctx.lineWidth = 1;
    for (let k = 1; k < 4; k++) {
      const y = Math.round(box.y0 + ((box.y1 - box.y0) * k) / 4) + 0.5;
      ctx.beginPath();
      ctx.moveTo(box.x0, y);
      ctx.lineTo(box.x1, y);
      ctx.stroke();
    }
    const s = this.ctx.state();
    // The histogram.
    if (this.histogram && this.histogram.key === this.histogramKey && this.histogram.counts.length) {
      const heights = histogramHeights(this.histogram.counts, s.ui?.tf_log_counts !== false);
      const n = heights.length;
      ctx.fillStyle = "rgba(140,150,175,0.35)";
      for (let i = 0; i < n; i++) {
        const xa = box.x(i / n);
        const xb = box.x((i + 1) / n);
        const h = heights[i] * (box.y1 - box.y0);
        ctx.fillRect(xa, box.y1 - h, Math.max(1, xb - xa), h);
      }
    }
    const t = this.transfer();
    if (!t || !t.opacity || !t.color) return;
    const opacity = t.opacity;
    const color = t.color;
    // The area under the opacity curve in the transfer function's colours.
    const gradient = ctx.createLinearGradient(box.x0, 0, box.x1, 0);
    for (let k = 0; k <= 32; k++) gradient.addColorStop(k / 32, cssColor(colorAt(color, k / 32)));
    ctx.save();
    ctx.globalAlpha = 0.35;
    ctx.fillStyle = gradient;
    ctx.beginPath();
    ctx.moveTo(box.x0, box.y1);
    ctx.lineTo(box.x0, box.y(Math.min(box.top, opacity[0][1])));
    for (const n of opacity) ctx.lineTo(box.x(n[0]), box.y(Math.min(box.top, n[1])));
    ctx.lineTo(box.x1, box.y(Math.min(box.top, opacity[opacity.length - 1][1])));
    ctx.lineTo(box.x1, box.y1);
    ctx.closePath();
    ctx.fill();
    ctx.restore();
    // The polyline and its points.
    ctx.strokeStyle = "#f2f4f8";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(box.x0, box.y(Math.min(box.top, opacity[0][1])));
    for (const n of opacity) ctx.lineTo(box.x(n[0]), box.y(Math.min(box.top, n[1])));
    ctx.lineTo(box.x1, box.y(Math.min(box.top, opacity[opacity.length - 1][1])));
    ctx.stroke();
    opacity.forEach((n, i) => {
      const selected = this.selected?.list === "opacity" && this.selected.index === i;
      ctx.beginPath();
      ctx.arc(box.x(n[0]), box.y(Math.min(box.top, n[1])), selected ? 5 : 4, 0, 2 * Math.PI);
      ctx.fillStyle = n[1] > box.top ? "#ffb347" : selected ? "#ffd24a" : "#ffffff";
      ctx.fill();
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 1;
      ctx.stroke();
    });
    ctx.fillStyle = "rgba(220,225,235,0.7)";
    ctx.font = "10px system-ui, sans-serif";
    ctx.textBaseline = "top";
    ctx.textAlign = "left";
    ctx.fillText(`opacity ${formatScalar(box.top)}`, box.x0 + 3, box.y0 + 2);
  }

  drawStrip() {
    const { ctx, width, height } = fitCanvas(this.strip);
    ctx.clearRect(0, 0, width, height);
    const t = this.transfer();
    if (!t || !t.color) return;
    const box = this.plotBox();
    // The stops are small markers above the gradient, filled with their colour.
    const markerHeight = 9;
    const stripTop = markerHeight + 1;
    for (let x = Math.floor(box.x0); x < Math.ceil(box.x1); x++) {
      ctx.fillStyle = cssColor(colorAt(t.color, box.u(x + 0.5)));
      ctx.fillRect(x, stripTop, 1, height - stripTop);
    }
    const selected = this.selected?.list === "color" ? this.selected.index : -1;
    const order = t.color.map((_, i) => i).filter((i) => i !== selected);
    if (selected >= 0 && selected < t.color.length) order.push(selected);
    for (const i of order) {
      const n = t.color[i];
      const x = box.x(n[0]);
      ctx.beginPath();
      ctx.moveTo(x - 4.5, 0.5);
      ctx.lineTo(x + 4.5, 0.5);
      ctx.lineTo(x + 4.5, markerHeight - 4);
      ctx.lineTo(x, markerHeight + 0.5);
      ctx.lineTo(x - 4.5, markerHeight - 4);
      ctx.closePath();
      ctx.fillStyle = cssColor(n.slice(1));
      ctx.fill();
      ctx.strokeStyle = i === selected ? "#ffd24a" : "rgba(255,255,255,0.8)";
      ctx.lineWidth = i === selected ? 1.5 : 1;
      ctx.stroke();
    }
  }

  drawScale() {
    const s = this.ctx.state();
    const range = effectiveRange(s, this.ctx.meta());
    if (!range) {
      this.scaleRow.replaceChildren();
      return;
    }
    const log = !!s.transfer?.log;
    this.scaleRow.replaceChildren(
      el("span", {}, formatScalar(range[0])),
      el("span", {}, formatScalar(scalarAt(0.5, range, log))),
      el("span", {}, formatScalar(range[1])),
    );
  }
}
