// The notebook widget's bundle (bundle.md): the rule, the module list, and that the joined module
// loads and exports what anywidget needs.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync, readdirSync, writeFileSync, mkdtempSync } from "node:fs";
import { join, dirname } from "node:path";
import { tmpdir } from "node:os";
import { fileURLToPath, pathToFileURL } from "node:url";
import { HEADER, bundle, bundleWebFolder, importedModule, moduleList } from "../tools/bundle.mjs";

const web = join(dirname(fileURLToPath(import.meta.url)), "..");
const listed = moduleList(readFileSync(join(web, "bundle.list"), "utf8"));
const read = (/** @type {string} */ name) => readFileSync(join(web, name), "utf8");

test("bundle.list holds every page module but app.js, each after what it imports, viewer.js last", () => {
  const modules = readdirSync(web).filter((f) => f.endsWith(".js") && f !== "app.js").sort();
  assert.deepEqual([...listed].sort(), modules);
  assert.equal(listed[listed.length - 1], "viewer.js");
  const seen = new Set();
  for (const name of listed) {
    for (const line of read(name).split("\n")) {
      if (!line.startsWith("import")) continue;
      const from = importedModule(line);
      assert.ok(from, `${name}: ${line}`);
      assert.ok(seen.has(from), `${name} imports ${from} before it is listed`);
    }
    seen.add(name);
  }
});

test("the rule drops sibling imports and the export keyword of all but the last module", () => {
  const files = {
    "a.js": '// @ts-check\nexport const A = 1;\nexport function f() {\n  return "import x";\n}\n',
    "b.js": 'import { A, f } from "./a.js";\nexport class B {}\nconst local = A;\n',
    "main.js": 'import { B } from "./b.js";\nexport function createViewer() { return new B(); }\nexport default { render() {} };\n',
  };
  const out = bundle(Object.keys(files), (n) => files[/** @type {keyof typeof files} */ (n)]);
  assert.equal(
    out,
    HEADER +
      '// ---- a.js ----\n// @ts-check\nconst A = 1;\nfunction f() {\n  return "import x";\n}\n' +
      "// ---- b.js ----\nclass B {}\nconst local = A;\n" +
      "// ---- main.js ----\nexport function createViewer() { return new B(); }\nexport default { render() {} };\n",
  );
  assert.equal(bundle(["a.js"], () => "x\r\ny\r\n"), HEADER + "// ---- a.js ----\nx\ny\n", "CRLF is read as LF");
});

test("the rule refuses what it cannot join safely, naming the file and line", () => {
  const one = (/** @type {string} */ text, last = "main.js") => bundle(["a.js", last], (n) => (n === "a.js" ? "export const a = 1;\n" : text));
  assert.throws(() => one('import {\n  a } from "./a.js";\n'), /main\.js:1: an import must be one line/);
  assert.throws(() => one('import * as x from "./a.js";\n'), /main\.js:1/);
  assert.throws(() => one('import { a as b } from "./a.js";\n'), /main\.js:1/);
  assert.throws(() => one('import { a } from "https://cdn.example/a.js";\n'), /main\.js:1/);
  assert.throws(() => one('import { z } from "./z.js";\n'), /imports z\.js, which is not listed before main\.js/);
  assert.throws(() => bundle(["a.js", "m.js"], (n) => (n === "a.js" ? "export default 1;\n" : "")), /a\.js:1: only the last module/);
  assert.throws(() => bundle(["a.js", "m.js"], (n) => (n === "a.js" ? "export { x };\n" : "")), /a\.js:1/);
});

test("the page's bundle has no imports, and loads as one module exporting render and createViewer", async () => {
  const text = bundleWebFolder();
  assert.ok(text.startsWith(HEADER));
  const lines = text.split("\n");
  assert.equal(lines.filter((l) => l.startsWith("import")).length, 0);
  assert.deepEqual(
    lines.filter((l) => l.startsWith("export")).map((l) => l.split("(")[0].trim()),
    ["export function createViewer", "export function widgetTransport", "export default {"],
  );
  for (const name of listed) assert.ok(text.includes(`// ---- ${name} ----\n`), name);
  // Loading it also proves that top-level names do not clash across modules and that no module
  // touches the DOM when it loads (node has none).
  const dir = mkdtempSync(join(tmpdir(), "tetray-bundle-"));
  const file = join(dir, "widget.mjs");
  writeFileSync(file, text);
  const mod = await import(pathToFileURL(file).href);
  assert.equal(typeof mod.default.render, "function");
  assert.equal(typeof mod.createViewer, "function");
  assert.equal(typeof mod.widgetTransport, "function");
});

test("the widget transport passes text messages and frame_bin buffers as exact ArrayBuffers", async () => {
  const { widgetTransport } = await import("../viewer.js");
  /** @type {Record<string, Function>} */
  const handlers = {};
  const sent = [];
  const model = {
    send: (/** @type {any} */ m) => sent.push(m),
    on: (/** @type {string} */ e, /** @type {Function} */ cb) => (handlers[e] = cb),
    off: (/** @type {string} */ e) => delete handlers[e],
  };
  const t = widgetTransport(model);
  const texts = [];
  /** @type {ArrayBuffer[]} */
  const bins = [];
  t.onText((m) => texts.push(m));
  t.onBinary((b) => bins.push(b));
  t.send({ type: "ack", seq: 3 });
  assert.deepEqual(sent, [{ type: "ack", seq: 3 }]);
  handlers["msg:custom"]({ type: "hello", session: "s" }, []);
  const big = new Uint8Array([0, 0, 1, 2, 3, 4, 0]);
  handlers["msg:custom"]({ type: "frame_bin" }, [new DataView(big.buffer, 2, 4)]);
  assert.deepEqual(texts, [{ type: "hello", session: "s" }]);
  assert.equal(bins.length, 1);
  assert.ok(bins[0] instanceof ArrayBuffer);
  assert.deepEqual([...new Uint8Array(bins[0])], [1, 2, 3, 4]);
  t.close?.();
  assert.ok(!("msg:custom" in handlers));
});
