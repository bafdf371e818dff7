// Binary frames, the drawing rule, request ids.
import { test } from "node:test";
import assert from "node:assert/strict";
import { Requests, encodeFrame, parseFrame, shouldDraw, toArrayBuffer } from "../protocol.js";

const header = (extra = {}) => ({ kind: "frame", seq: 1, state_seq: 1, stride: 1, final: true, quality: "exact", format: "png", width: 4, height: 3, ...extra });

test("parseFrame splits [u32 LE N][N bytes JSON][payload]", () => {
  const payload = new Uint8Array([137, 80, 78, 71, 1, 2, 3]);
  const h = header({ field: "dénsité ✓" }); // multi-byte UTF-8 in the header
  const frame = parseFrame(encodeFrame(h, payload));
  assert.deepEqual(frame.header, h);
  assert.deepEqual([...frame.payload], [...payload]);
});

test("parseFrame reads the length little-endian, by hand", () => {
  const json = new TextEncoder().encode('{"seq":7,"width":1,"height":1}');
  const bytes = new Uint8Array(4 + json.length + 2);
  bytes[0] = json.length & 0xff;
  bytes[1] = (json.length >> 8) & 0xff;
  bytes.set(json, 4);
  bytes.set([9, 8], 4 + json.length);
  const frame = parseFrame(bytes.buffer);
  assert.equal(frame.header.seq, 7);
  assert.deepEqual([...frame.payload], [9, 8]);
});

test("parseFrame takes a DataView window into a larger buffer (Jupyter's buffers)", () => {
  const inner = new Uint8Array(encodeFrame(header({ seq: 5 }), new Uint8Array([1, 2])));
  const big = new Uint8Array(inner.length + 20).fill(0xee);
  big.set(inner, 7);
  const view = new DataView(big.buffer, 7, inner.length);
  const frame = parseFrame(view);
  assert.equal(frame.header.seq, 5);
  assert.deepEqual([...frame.payload], [1, 2]);
  assert.equal(toArrayBuffer(view).byteLength, inner.length);
});

test("parseFrame says what is wrong with a malformed frame", () => {
  assert.throws(() => parseFrame(new ArrayBuffer(2)), /shorter than its 4-byte header length/);
  const bad = new Uint8Array(8);
  new DataView(bad.buffer).setUint32(0, 100, true);
  assert.throws(() => parseFrame(bad.buffer), /header length 100 exceeds the 4 bytes/);
  const notJson = new Uint8Array([3, 0, 0, 0, 0x7b, 0x7b, 0x7b]);
  assert.throws(() => parseFrame(notJson.buffer), /not JSON/);
  const list = encodeFrame([1, 2], new Uint8Array());
  assert.throws(() => parseFrame(list), /not a JSON object/);
  const noSeq = encodeFrame({ width: 1, height: 1 }, new Uint8Array());
  assert.throws(() => parseFrame(noSeq), /no number "seq"/);
});

test("shouldDraw: newer states replace, a final frame is kept against coarser ones of its state", () => {
  const final5 = header({ seq: 10, state_seq: 5, final: true });
  const coarse5 = header({ seq: 11, state_seq: 5, final: false, quality: "coarse", stride: 8 });
  const refining5 = header({ seq: 9, state_seq: 5, final: false, quality: "refining", stride: 2 });
  const coarse6 = header({ seq: 12, state_seq: 6, final: false, quality: "coarse", stride: 8 });
  const coarse4 = header({ seq: 8, state_seq: 4, final: false, quality: "coarse" });
  assert.ok(shouldDraw(null, coarse4));
  assert.ok(shouldDraw(refining5, final5));
  assert.ok(!shouldDraw(final5, coarse5), "coarse never replaces a final frame of the same state");
  assert.ok(!shouldDraw(final5, refining5));
  assert.ok(!shouldDraw(final5, coarse4), "an older state never replaces a newer one");
  assert.ok(shouldDraw(final5, coarse6), "a newer state's coarse frame replaces a final frame");
  assert.ok(!shouldDraw(coarse6, final5), "decoded late: the older state's final frame is not drawn");
  assert.ok(!shouldDraw(coarse5, refining5), "within a state, a frame decoded late is not drawn over a later one");
  assert.ok(!shouldDraw(null, header({ kind: "screenshot" })), "screenshots are not drawn");
});

test("Requests: ids increase, replies settle by id, errors reject", async () => {
  const sent = [];
  const r = new Requests((m) => sent.push(m));
  const a = r.request("histogram", { field: "density", bins: 8 });
  const b = r.request("colormap", { name: "viridis" });
  assert.deepEqual(sent[0], { type: "histogram", id: 1, field: "density", bins: 8 });
  assert.equal(sent[1].id, 2);
  assert.ok(!r.dispatch({ type: "histogram", id: 99 }), "an unknown id answers nothing");
  assert.ok(r.dispatch({ type: "error", id: 2, message: "no colour map zz" }));
  await assert.rejects(b, /no colour map zz/);
  assert.ok(r.dispatch({ type: "histogram", id: 1, counts: [1, 2] }));
  assert.deepEqual((await a).counts, [1, 2]);
  const c = r.request("camera", { preset: "+x" });
  r.failAll("closed");
  await assert.rejects(c, /closed/);
});
