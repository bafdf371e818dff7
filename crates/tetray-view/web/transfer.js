// @ts-check
// Transfer functions as the page edits them: tetray's JSON nodes ([u, r, g, b] colour nodes and [u, o]
// opacity nodes, u in [0, 1] over the scalar range), interpolated linearly as the engine does
// (crates/tetray/src/transfer.rs: outside the first and last node the end values hold), the scalar
// mapping (linear or log10, crates/tetray/src/histogram.rs LogScale), and node edits that keep the lists
// sorted. Pure functions, no DOM.

/** @typedef {import("./protocol.js").TransferState} TransferState */
/** @typedef {import("./protocol.js").ViewState} ViewState */
/** @typedef {import("./protocol.js").MeshMeta} MeshMeta */

/**
 * Linear interpolation of node lists `[[u, v0, v1, ...], ...]` sorted by u, end values held outside.
 * At a step (two nodes at one u) the value above is taken, as the engine's `sample(u, from_above)`.
 * @param {number[][]} nodes @param {number} u @returns {number[]}
 */
export function interpolateNodes(nodes, u) {
  if (nodes.length === 0) return [];
  if (u <= nodes[0][0]) return nodes[0].slice(1);
  const last = nodes[nodes.length - 1];
  if (u >= last[0]) return last.slice(1);
  let k = 1;
  while (k < nodes.length && nodes[k][0] <= u) k++;
  const a = nodes[k - 1];
  const b = nodes[k];
  const w = b[0] > a[0] ? (u - a[0]) / (b[0] - a[0]) : 1;
  return a.slice(1).map((v, i) => v + w * (b[i + 1] - v));
}

/** @param {number[][]} colorNodes @param {number} u @returns {number[]} RGB in [0, 1] */
export function colorAt(colorNodes, u) {
  return interpolateNodes(colorNodes, u);
}

/** @param {number[][]} opacityNodes @param {number} u */
export function opacityAt(opacityNodes, u) {
  const v = interpolateNodes(opacityNodes, u);
  return v.length ? v[0] : 0;
}

/**
 * The index at which a node at `u` goes to keep the list sorted (after nodes at the same u).
 * @param {number[][]} nodes @param {number} u
 */
export function insertionIndex(nodes, u) {
  let i = 0;
  while (i < nodes.length && nodes[i][0] <= u) i++;
  return i;
}

/**
 * A copy of `nodes` with `node` inserted in order; returns the list and the new node's index.
 * @param {number[][]} nodes @param {number[]} node @returns {{nodes: number[][], index: number}}
 */
export function insertNode(nodes, node) {
  const index = insertionIndex(nodes, node[0]);
  const out = nodes.map((n) => [...n]);
  out.splice(index, 0, [...node]);
  return { nodes: out, index };
}

/**
 * A copy of `nodes` with node `index` moved to `u` (clamped between its neighbours, so the order and
 * so the node's index never change) and, when given, its values replaced.
 * @param {number[][]} nodes @param {number} index @param {number} u @param {number[]} [values]
 * @returns {number[][]}
 */
export function moveNode(nodes, index, u, values) {
  const lo = index > 0 ? nodes[index - 1][0] : 0;
  const hi = index < nodes.length - 1 ? nodes[index + 1][0] : 1;
  const out = nodes.map((n) => [...n]);
  const clamped = Math.min(Math.max(u, Math.min(lo, hi)), Math.max(lo, hi));
  out[index] = [clamped, ...(values ?? nodes[index].slice(1))];
  return out;
}

/**
 * A copy of `nodes` without node `index`; the last node is kept (a list must not be empty).
 * @param {number[][]} nodes @param {number} index @returns {number[][]}
 */
export function removeNode(nodes, index) {
  if (nodes.length <= 1) return nodes.map((n) => [...n]);
  return nodes.filter((_, i) => i !== index).map((n) => [...n]);
}

/**
 * The scalar range that u in [0, 1] spans: the transfer function's own, else the field's data range.
 * @param {ViewState} state @param {MeshMeta | null} meta @returns {[number, number] | null}
 */
export function effectiveRange(state, meta) {
  const range = state.transfer?.range;
  if (Array.isArray(range) && range.length === 2) return [range[0], range[1]];
  const field = fieldMeta(state, meta);
  return field && field.range ? [field.range[0], field.range[1]] : null;
}

/**
 * The field a state shows: its `field`, else the mesh's default, else the first.
 * @param {ViewState} state @param {MeshMeta | null} meta
 */
export function fieldMeta(state, meta) {
  if (!meta || !meta.fields || meta.fields.length === 0) return null;
  const name = state.field ?? meta.default_field ?? meta.fields[0].name;
  return meta.fields.find((f) => f.name === name) ?? null;
}

/**
 * The scalar value at `u` (the inverse of the engine's `normalise`).
 * @param {number} u @param {number[]} range @param {boolean} [log]
 */
export function scalarAt(u, range, log = false) {
  const [lo, hi] = range;
  if (log && lo > 0 && hi > 0) return Math.pow(10, Math.log10(lo) + u * (Math.log10(hi) - Math.log10(lo)));
  return lo + u * (hi - lo);
}

/**
 * u of the scalar `s`: `(s - lo) / (hi - lo)`, or in log10 when `log`.
 * @param {number} s @param {number[]} range @param {boolean} [log]
 */
export function uOf(s, range, log = false) {
  const [lo, hi] = range;
  if (log && lo > 0 && hi > 0 && s > 0) return (Math.log10(s) - Math.log10(lo)) / (Math.log10(hi) - Math.log10(lo));
  return hi !== lo ? (s - lo) / (hi - lo) : 0;
}

/**
 * Bar heights in [0, 1] for histogram counts, on a linear axis or a log10 axis (log10(1 + c), which
 * keeps empty bins at 0 and single counts visible).
 * @param {number[]} counts @param {boolean} logAxis @returns {number[]}
 */
export function histogramHeights(counts, logAxis) {
  const f = logAxis ? (/** @type {number} */ c) => Math.log10(1 + Math.max(0, c)) : (/** @type {number} */ c) => Math.max(0, c);
  const values = counts.map(f);
  const top = Math.max(0, ...values);
  return values.map((v) => (top > 0 ? v / top : 0));
}

/** @param {number[]} rgb in [0, 1] @returns {string} #rrggbb */
export function rgbToHex(rgb) {
  return (
    "#" +
    rgb
      .slice(0, 3)
      .map((c) => Math.round(Math.min(1, Math.max(0, c)) * 255).toString(16).padStart(2, "0"))
      .join("")
  );
}

/** @param {string} hex #rrggbb @returns {number[]} RGB in [0, 1] */
export function hexToRgb(hex) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex.trim());
  if (!m) return [1, 1, 1];
  return [m[1], m[2], m[3]].map((h) => parseInt(h, 16) / 255);
}

/** @param {number[]} rgb @returns {string} a CSS colour */
export function cssColor(rgb) {
  const c = rgb.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255));
  return `rgb(${c[0]}, ${c[1]}, ${c[2]})`;
}

/**
 * A compact label for a scalar: up to 4 significant digits, exponent form for very large or small.
 * @param {number} x
 */
export function formatScalar(x) {
  if (!Number.isFinite(x)) return String(x);
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e5 || a < 1e-3) return x.toExponential(2).replace("e+", "e");
  return String(Number(x.toPrecision(4)));
}

/**
 * The transfer function with explicit colour and opacity nodes: a `colormap` name is replaced by the
 * map's nodes (`mapNodes`, from the server's `colormap` reply) and missing opacity by `defaultOpacity`.
 * Returns null when the colours are not known yet.
 * @param {TransferState} transfer
 * @param {Record<string, {color: number[][], opacity?: number[][]}>} colormaps  replies cached by name
 * @returns {TransferState | null}
 */
export function explicitTransfer(transfer, colormaps) {
  const out = { ...transfer };
  const mapName = transfer.colormap ?? "viridis";
  const map = colormaps[mapName];
  if (!out.color) {
    if (!map) return null;
    out.color = map.color.map((n) => [...n]);
    delete out.colormap;
  }
  if (!out.opacity) {
    const fallback = map ?? colormaps.viridis;
    if (!fallback || !fallback.opacity) return null;
    out.opacity = fallback.opacity.map((n) => [...n]);
  }
  return out;
}
