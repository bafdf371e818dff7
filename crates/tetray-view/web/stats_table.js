// @ts-check
// The Table 2 figures of the last final frame (`header.stats`): Prep II, ray casting, active pixels,
// cell steps and the walk's robustness counters.

import { el, section } from "./dom.js";
import { formatScalar } from "./transfer.js";

/** The rows shown, in order: key, label, how the value is written. */
const ROWS = /** @type {[string, string, (v: any) => string][]} */ ([
  ["prep2_s", "Prep II", (v) => `${(v * 1000).toFixed(1)} ms`],
  ["ray_casting_s", "ray casting", (v) => `${(v * 1000).toFixed(1)} ms`],
  ["active_pixels", "active pixels", (v) => Number(v).toLocaleString("en")],
  ["cell_steps", "cell steps", (v) => Number(v).toLocaleString("en")],
  ["steps_per_second_per_core", "steps/s/core", (v) => `${(v / 1e6).toFixed(2)} M`],
  ["exact_rays", "exact rays", String],
  ["tie_rays", "ties", String],
  ["planar_rays", "planar", String],
  ["failed_rays", "failed", String],
  ["nan_segments", "NaN segments", String],
  ["visible_boundary_faces", "visible faces", (v) => Number(v).toLocaleString("en")],
  ["frame_bytes", "frame memory", (v) => `${(v / (1 << 20)).toFixed(1)} MiB`],
  ["threads", "threads", String],
  ["range", "range", (v) => (Array.isArray(v) ? v.map(formatScalar).join(" – ") : String(v))],
  ["unit_distance", "unit distance", (v) => formatScalar(Number(v))],
]);

/**
 * The table's rows for a stats object: known keys in order, then any others.
 * @param {Record<string, any>} stats @returns {[string, string][]}
 */
export function statsRows(stats) {
  /** @type {[string, string][]} */
  const rows = [];
  const known = new Set();
  for (const [key, label, format] of ROWS) {
    known.add(key);
    if (stats[key] === undefined || stats[key] === null) continue;
    rows.push([label, format(stats[key])]);
  }
  for (const [key, value] of Object.entries(stats)) {
    if (known.has(key) || value === null || typeof value === "object") continue;
    rows.push([key.replace(/_/g, " "), typeof value === "number" ? formatScalar(value) : String(value)]);
  }
  return rows;
}

export class StatsTable {
  constructor() {
    this.table = el("table", { class: "tv-stats" });
    this.caption = el("div", { class: "tv-note" }, "no final frame yet");
    this.element = section("Statistics (Table 2)", false, this.caption, this.table);
  }

  /**
   * @param {Record<string, any> | undefined} stats @param {import("./protocol.js").FrameHeader} header
   */
  show(stats, header) {
    if (!stats) return;
    this.caption.textContent = `frame ${header.seq}, ${header.width}×${header.height}`;
    this.table.replaceChildren(
      ...statsRows(stats).map(([label, value]) => el("tr", {}, el("th", {}, label), el("td", {}, value))),
    );
  }
}
