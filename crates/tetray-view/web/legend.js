// @ts-check
// The colour legend: a vertical bar of the transfer function's colours over the scalar range, with
// ticks at the ends (and between, for a tall bar) and the field's name, drawn on the image's overlay
// canvas. The bar is linear in u, so with a log mapping the ticks are spaced logarithmically.

import { colorAt, cssColor, formatScalar, scalarAt } from "./transfer.js";

/**
 * @typedef {object} LegendSpec
 * @property {number[][]} color  the transfer function's colour nodes
 * @property {number[]} range  the scalar range [lo, hi]
 * @property {boolean} log  log10 scalar mapping
 * @property {string} title  the field's name
 */

/**
 * Tick positions (u) and labels for a legend of `barHeight` CSS pixels.
 * @param {number[]} range @param {boolean} log @param {number} barHeight
 * @returns {{u: number, label: string}[]}
 */
export function legendTicks(range, log, barHeight) {
  const count = barHeight >= 160 ? 5 : barHeight >= 80 ? 3 : 2;
  const ticks = [];
  for (let i = 0; i < count; i++) {
    const u = i / (count - 1);
    ticks.push({ u, label: formatScalar(scalarAt(u, range, log)) });
  }
  return ticks;
}

/**
 * Draws the legend at the right edge of the overlay, vertically centred.
 * @param {CanvasRenderingContext2D} ctx  scaled to CSS pixels
 * @param {number} width @param {number} height  of the overlay, CSS pixels
 * @param {LegendSpec} spec
 */
export function drawLegend(ctx, width, height, spec) {
  if (!spec.color.length || height < 60) return;
  const barWidth = 14;
  const barHeight = Math.min(260, Math.max(40, height * 0.45));
  const font = "11px system-ui, sans-serif";
  ctx.save();
  ctx.font = font;
  const ticks = legendTicks(spec.range, spec.log, barHeight);
  const labelWidth = Math.max(...ticks.map((t) => ctx.measureText(t.label).width));
  const x = width - 16 - labelWidth - 6 - barWidth;
  const y = (height - barHeight) / 2;

  // The bar, one line of pixels per step of u, top = hi.
  const steps = Math.ceil(barHeight);
  for (let i = 0; i < steps; i++) {
    const u = 1 - (i + 0.5) / steps;
    ctx.fillStyle = cssColor(colorAt(spec.color, u));
    ctx.fillRect(x, y + (i * barHeight) / steps, barWidth, barHeight / steps + 0.5);
  }
  ctx.strokeStyle = "rgba(255,255,255,0.55)";
  ctx.lineWidth = 1;
  ctx.strokeRect(x - 0.5, y - 0.5, barWidth + 1, barHeight + 1);

  ctx.fillStyle = "rgba(235,238,245,0.95)";
  ctx.shadowColor = "rgba(0,0,0,0.8)";
  ctx.shadowBlur = 3;
  ctx.textBaseline = "middle";
  ctx.textAlign = "left";
  for (const t of ticks) {
    const ty = y + (1 - t.u) * barHeight;
    ctx.fillRect(x + barWidth, Math.round(ty) - 0.5, 4, 1);
    ctx.fillText(t.label, x + barWidth + 6, ty);
  }
  ctx.textAlign = "center";
  ctx.textBaseline = "bottom";
  const title = spec.log ? `${spec.title} (log)` : spec.title;
  const titleX = Math.min(width - 8 - ctx.measureText(title).width / 2, x + barWidth / 2);
  ctx.fillText(title, titleX, y - 8);
  ctx.restore();
}
