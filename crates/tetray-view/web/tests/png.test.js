// The test PNG decoder against a PNG built here with each filter type.
import { test } from "node:test";
import assert from "node:assert/strict";
import { deflateSync, crc32 } from "node:zlib";
import { decodePng } from "./png.mjs";

/** @param {string} type @param {Buffer} data */
function chunk(type, data) {
  const head = Buffer.alloc(8);
  head.writeUInt32BE(data.length, 0);
  head.write(type, 4, "latin1");
  const crc = Buffer.alloc(4);
  crc.writeUInt32BE(typeof crc32 === "function" ? crc32(Buffer.concat([head.subarray(4), data])) : 0, 0);
  return Buffer.concat([head, data, crc]);
}

test("decodePng undoes every filter type (RGB, 8-bit)", () => {
  const width = 3, height = 5;
  const rgb = Buffer.from(Array.from({ length: width * height * 3 }, (_, i) => (i * 37 + 11) % 256));
  const lines = [];
  for (let y = 0; y < height; y++) {
    const filter = y; // 0 none, 1 sub, 2 up, 3 average, 4 Paeth
    const row = rgb.subarray(y * width * 3, (y + 1) * width * 3);
    const prev = y > 0 ? rgb.subarray((y - 1) * width * 3, y * width * 3) : Buffer.alloc(width * 3);
    const out = Buffer.alloc(width * 3);
    for (let x = 0; x < width * 3; x++) {
      const a = x >= 3 ? row[x - 3] : 0, b = prev[x], c = x >= 3 ? prev[x - 3] : 0;
      const p = a + b - c;
      const pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
      const pred = [0, a, b, (a + b) >> 1, pa <= pb && pa <= pc ? a : pb <= pc ? b : c][filter];
      out[x] = (row[x] - pred) & 0xff;
    }
    lines.push(Buffer.from([filter]), out);
  }
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(width, 0);
  ihdr.writeUInt32BE(height, 4);
  ihdr[8] = 8;
  ihdr[9] = 2;
  const file = Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk("IHDR", ihdr), chunk("IDAT", deflateSync(Buffer.concat(lines))), chunk("IEND", Buffer.alloc(0))]);
  const png = decodePng(file);
  assert.equal(png.width, 3);
  assert.equal(png.height, 5);
  for (let i = 0; i < width * height; i++) {
    assert.deepEqual([...png.rgba.subarray(i * 4, i * 4 + 4)], [rgb[i * 3], rgb[i * 3 + 1], rgb[i * 3 + 2], 255], `pixel ${i}`);
  }
  assert.throws(() => decodePng(Buffer.from("nope")), /not a PNG/);
});
