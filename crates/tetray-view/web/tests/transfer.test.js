// Transfer-function nodes, the scalar mapping, the legend's ticks, clip planes, the stats table.
import { test } from "node:test";
import assert from "node:assert/strict";
import * as tf from "../transfer.js";
import { legendTicks } from "../legend.js";
import { axisPlane, offsetRange, planeOffset, withOffset } from "../clip_panel.js";
import { statsRows } from "../stats_table.js";
import { automaticOpacityTop } from "../tf_editor.js";
import { stateFileProblem } from "../output_panel.js";

test("interpolation is linear between nodes and holds the end values outside", () => {
  const color = [[0.2, 0, 0, 0], [0.6, 1, 0.5, 0]];
  assert.deepEqual(tf.colorAt(color, 0), [0, 0, 0]);
  assert.deepEqual(tf.colorAt(color, 1), [1, 0.5, 0]);
  assert.deepEqual(tf.colorAt(color, 0.4).map((c) => Math.round(c * 1e12) / 1e12), [0.5, 0.25, 0]);
  assert.equal(tf.opacityAt([[0, 0], [1, 4]], 0.25), 1);
  // A step (two nodes at one u) takes the value above, as the engine's sample(u, from_above).
  assert.equal(tf.opacityAt([[0, 0], [0.5, 0], [0.5, 2], [1, 2]], 0.5), 2);
  assert.equal(tf.opacityAt([], 0.5), 0);
});

test("node edits keep the list sorted and never empty", () => {
  const nodes = [[0, 0], [0.5, 1], [1, 0]];
  const { nodes: added, index } = tf.insertNode(nodes, [0.75, 2]);
  assert.equal(index, 2);
  assert.deepEqual(added.map((n) => n[0]), [0, 0.5, 0.75, 1]);
  assert.deepEqual(nodes.length, 3, "the input is not changed");
  const moved = tf.moveNode(added, 2, 0.1, [3]);
  assert.deepEqual(moved[2], [0.5, 3], "clamped at the left neighbour");
  assert.deepEqual(tf.moveNode(added, 3, 2)[3], [1, 0], "clamped at 1");
  assert.deepEqual(tf.moveNode(added, 0, -1)[0], [0, 0], "clamped at 0");
  assert.deepEqual(tf.removeNode(added, 1).map((n) => n[0]), [0, 0.75, 1]);
  assert.deepEqual(tf.removeNode([[0.3, 1]], 0), [[0.3, 1]]);
});

test("scalar mapping: linear and log10, inverse of each other", () => {
  assert.equal(tf.scalarAt(0.25, [2, 10]), 4);
  assert.equal(tf.uOf(4, [2, 10]), 0.25);
  assert.ok(Math.abs(tf.scalarAt(0.5, [1, 100], true) - 10) < 1e-12);
  assert.ok(Math.abs(tf.uOf(10, [1, 100], true) - 0.5) < 1e-12);
  for (const u of [0, 0.1, 0.77, 1]) assert.ok(Math.abs(tf.uOf(tf.scalarAt(u, [0.5, 3e4], true), [0.5, 3e4], true) - u) < 1e-12);
});

test("effective range: the transfer function's own, else the field's", () => {
  const meta = { name: "m", points: 1, tets: 1, bounds: { min: [0, 0, 0], max: [1, 1, 1] }, colormaps: [],
    default_field: "density", fields: [{ name: "energy", association: "point", range: [5, 6] }, { name: "density", association: "point", range: [0.2, 1.4] }] };
  const state = { tetray_state: 1, camera: /** @type {any} */ ({}), transfer: { range: null } };
  assert.deepEqual(tf.effectiveRange(state, /** @type {any} */ (meta)), [0.2, 1.4], "field null: the default field");
  assert.deepEqual(tf.effectiveRange({ ...state, field: "energy" }, /** @type {any} */ (meta)), [5, 6]);
  assert.deepEqual(tf.effectiveRange({ ...state, transfer: { range: [1, 2] } }, /** @type {any} */ (meta)), [1, 2]);
});

test("histogram heights: linear and log axes scale to the largest bin", () => {
  assert.deepEqual(tf.histogramHeights([0, 5, 10], false), [0, 0.5, 1]);
  const log = tf.histogramHeights([0, 9, 99], true);
  assert.equal(log[0], 0);
  assert.ok(Math.abs(log[1] - 0.5) < 1e-12);
  assert.equal(log[2], 1);
  assert.deepEqual(tf.histogramHeights([0, 0], true), [0, 0]);
});

test("colour conversions round-trip 8-bit colours", () => {
  assert.equal(tf.rgbToHex([1, 0.5, 0]), "#ff8000");
  assert.deepEqual(tf.hexToRgb("#ff8000").map((c) => Math.round(c * 255)), [255, 128, 0]);
  assert.equal(tf.rgbToHex(tf.hexToRgb("#12abef")), "#12abef");
});

test("explicitTransfer fills a colormap name and missing opacity from the server's replies", () => {
  const maps = { magma: { color: [[0, 0, 0, 0], [1, 1, 1, 1]], opacity: [[0, 0], [1, 1]] } };
  assert.equal(tf.explicitTransfer({ colormap: "viridis" }, maps), null, "not fetched yet");
  const t = tf.explicitTransfer({ colormap: "magma", opacity: [[0, 3]], range: [0, 1] }, maps);
  assert.deepEqual(t, { color: [[0, 0, 0, 0], [1, 1, 1, 1]], opacity: [[0, 3]], range: [0, 1] });
  assert.ok(!("colormap" in /** @type {object} */ (t)));
});

test("formatScalar is short and keeps magnitude", () => {
  assert.equal(tf.formatScalar(0.123456), "0.1235");
  assert.equal(tf.formatScalar(123456), "1.23e5");
  assert.equal(tf.formatScalar(0), "0");
  assert.equal(tf.formatScalar(-2.5e-7), "-2.50e-7");
});

test("legend ticks span the range, logarithmically with log", () => {
  assert.deepEqual(legendTicks([0, 1], false, 50).map((t) => t.label), ["0", "1"]);
  assert.deepEqual(legendTicks([1, 100], true, 100).map((t) => t.label), ["1", "10", "100"]);
});

test("clip planes move along their normal across the bounds", () => {
  const bounds = { min: [0, 0, 0], max: [2, 4, 6] };
  const p = axisPlane(bounds, 1);
  assert.deepEqual(p, { point: [1, 2, 3], normal: [0, 1, 0] });
  assert.deepEqual(offsetRange(p.normal, bounds), [0, 4]);
  const q = withOffset(p, 3.5);
  assert.deepEqual(q.point, [1, 3.5, 3]);
  assert.equal(planeOffset(q), 3.5);
  assert.deepEqual(offsetRange([0, -1, 0], bounds).map((t) => t + 0), [-4, 0]);
  const diagonal = { point: [0, 0, 0], normal: [1, 1, 0] };
  const [lo, hi] = offsetRange(diagonal.normal, bounds);
  assert.ok(Math.abs(lo) < 1e-12 && Math.abs(hi - 6 / Math.SQRT2) < 1e-12);
  assert.ok(Math.abs(planeOffset(withOffset(diagonal, 2)) - 2) < 1e-12);
});

test("stats rows: known figures first, formatted; unknown numbers after", () => {
  const rows = statsRows({ prep2_s: 0.0123, ray_casting_s: 0.25, active_pixels: 123456, failed_rays: 0, extra_count: 3, range: [0, 1], nested: { a: 1 } });
  assert.deepEqual(rows[0], ["Prep II", "12.3 ms"]);
  assert.deepEqual(rows[1], ["ray casting", "250.0 ms"]);
  assert.deepEqual(rows[2], ["active pixels", "123,456"]);
  assert.ok(rows.some(([k, v]) => k === "failed" && v === "0"));
  assert.deepEqual(rows[rows.length - 1], ["extra count", "3"]);
  assert.ok(!rows.some(([k]) => k === "nested"));
});

test("the opacity axis's automatic top rounds up to 1, 2 or 5 times a power of ten, at least 1", () => {
  assert.equal(automaticOpacityTop([[0, 0], [1, 0.3]]), 1);
  assert.equal(automaticOpacityTop([[0, 0], [1, 4]]), 5);
  assert.equal(automaticOpacityTop([[0, 0], [1, 17]]), 20);
  assert.equal(automaticOpacityTop([[0, 120]]), 200);
});

test("a loaded state file must be an object with tetray_state and camera", () => {
  assert.match(/** @type {string} */ (stateFileProblem([])), /one JSON object/);
  assert.match(/** @type {string} */ (stateFileProblem({ camera: {} })), /tetray_state/);
  assert.equal(stateFileProblem({ tetray_state: 1, camera: {} }), null);
});
