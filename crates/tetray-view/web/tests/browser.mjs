// @ts-check
// Drives the real page in headless Chromium over the DevTools protocol (no npm packages): opens the
// viewer, waits for the final frame, reads the canvas's pixels, drags the mouse, and saves screenshots
// and the state. Not run by `node --test` (its name does not end in .test.js): it needs a running
// `tetray view` and Chromium.
//
//   node --experimental-websocket tests/browser.mjs URL OUT_DIR [--size 1400x900] [--dpr 1]
//       [--compare REF.png | --render 'tetray render MESH [--q Q]']
//
// URL is the page with its token (`tetray view` prints it). OUT_DIR receives page.png (the whole
// page), canvas.rgba (the canvas's RGBA bytes as getImageData returns them), canvas.json (its size and
// the last frame's header), state.json (the state the final frame shows: `tetray render --state` it and
// compare with canvas.rgba; --compare REF.png does it, and --render CMD runs
// `CMD --state OUT_DIR/state.json -o OUT_DIR/reference.png` first), screenshots of each step (after-drag.png,
// parallel.png, colormap.png, ...) and report.json. It then exercises the controls: drags, camera
// presets, the transfer-function editor, colour maps, tf auto, fields, an isosurface, a clip plane,
// a refused state and a screenshot download. Exit status 0 when every check passed.

import { execSync, spawn } from "node:child_process";
import { mkdirSync, writeFileSync, mkdtempSync, readFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { decodePng } from "./png.mjs";
import { bundleWebFolder } from "../tools/bundle.mjs";

const [url, out = "/tmp/tetray-browser"] = process.argv.slice(2);
const sizeArg = process.argv.indexOf("--size");
const compareArg = process.argv.indexOf("--compare");
const dprArg = process.argv.indexOf("--dpr");
const dpr = dprArg > 0 ? Number(process.argv[dprArg + 1]) : 1;
let compareWith = compareArg > 0 ? process.argv[compareArg + 1] : null;
const renderArg = process.argv.indexOf("--render");
const renderCommand = renderArg > 0 ? process.argv[renderArg + 1] : null;
const [winW, winH] = (sizeArg > 0 ? process.argv[sizeArg + 1] : "1400x900").split("x").map(Number);
if (!url) {
  console.error("usage: node --experimental-websocket tests/browser.mjs URL OUT_DIR [--size WxH]");
  process.exit(2);
}
mkdirSync(out, { recursive: true });

const port = 9300 + Math.floor(Math.random() * 500);
const chrome = spawn(
  process.env.CHROMIUM ?? "chromium",
  [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--hide-scrollbars",
    `--force-device-scale-factor=${dpr}`,
    "--force-color-profile=srgb",
    `--remote-debugging-port=${port}`,
    `--user-data-dir=${mkdtempSync(join(tmpdir(), "tetray-chrome-"))}`,
    `--window-size=${winW},${winH}`,
    "about:blank",
  ],
  { stdio: ["ignore", "ignore", "pipe"] },
);
let chromeLog = "";
chrome.stderr.on("data", (d) => (chromeLog += d));

/** @param {number[]} a @param {number[]} b */
const sub = (a, b) => a.map((v, i) => v - b[i]);
/** @param {number[]} a */
const unit = (a) => a.map((v) => v / Math.hypot(...a));
/** @param {any} c */
const dist = (c) => Math.hypot(...sub(c.position, c.focal_point));
/** @param {number} ms */
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/** The page target's DevTools WebSocket URL, once Chromium listens. */
async function pageTarget() {
  for (let i = 0; i < 100; i++) {
    try {
      const list = await (await fetch(`http://127.0.0.1:${port}/json/list`)).json();
      const page = list.find((/** @type {any} */ t) => t.type === "page");
      if (page) return page.webSocketDebuggerUrl;
    } catch {
      // not up yet
    }
    await sleep(100);
  }
  throw new Error(`Chromium did not start:\n${chromeLog}`);
}

/** A minimal DevTools protocol client. */
async function connect() {
  const ws = new WebSocket(await pageTarget());
  await new Promise((resolve, reject) => {
    ws.onopen = resolve;
    ws.onerror = reject;
  });
  let next = 1;
  /** @type {Map<number, {resolve: (v: any) => void, reject: (e: Error) => void}>} */
  const pending = new Map();
  /** @type {string[]} */
  const consoleLines = [];
  /** @type {Map<string, ((params: any) => void)[]>} */
  const waiters = new Map();
  ws.onmessage = (event) => {
    const m = JSON.parse(String(event.data));
    if (m.id && pending.has(m.id)) {
      const p = pending.get(m.id);
      pending.delete(m.id);
      if (m.error) p?.reject(new Error(JSON.stringify(m.error)));
      else p?.resolve(m.result);
    } else if (m.method && waiters.has(m.method)) {
      const list = waiters.get(m.method) ?? [];
      waiters.delete(m.method);
      for (const w of list) w(m.params);
    } else if (m.method === "Runtime.consoleAPICalled") {
      consoleLines.push(`${m.params.type}: ${m.params.args.map((/** @type {any} */ a) => a.value ?? a.description).join(" ")}`);
    } else if (m.method === "Runtime.exceptionThrown") {
      consoleLines.push(`exception: ${m.params.exceptionDetails.exception?.description ?? m.params.exceptionDetails.text}`);
    }
  };
  /** @param {string} method @param {object} [params] @returns {Promise<any>} */
  const send = (method, params = {}) =>
    new Promise((resolve, reject) => {
      const id = next++;
      pending.set(id, { resolve, reject });
      ws.send(JSON.stringify({ id, method, params }));
    });
  /** @param {string} expression @returns {Promise<any>} */
  const evaluate = async (expression) => {
    const r = await send("Runtime.evaluate", { expression, awaitPromise: true, returnByValue: true, userGesture: true });
    if (r.exceptionDetails) throw new Error(`${expression}: ${r.exceptionDetails.exception?.description ?? r.exceptionDetails.text}`);
    return r.result.value;
  };
  /** The next event `method`'s params. @param {string} method @returns {Promise<any>} */
  const once = (method) => new Promise((resolve) => waiters.set(method, [...(waiters.get(method) ?? []), resolve]));
  return { send, evaluate, once, consoleLines, close: () => ws.close() };
}

/** @param {any} cdp @param {string} name */
async function screenshot(cdp, name) {
  const { data } = await cdp.send("Page.captureScreenshot", { format: "png" });
  writeFileSync(join(out, name), Buffer.from(data, "base64"));
}

/**
 * A mouse drag on the image through real input events.
 * @param {any} cdp @param {number} x0 @param {number} y0 @param {number} x1 @param {number} y1
 * @param {{button?: "left" | "right" | "middle", modifiers?: number, steps?: number}} [o]
 */
async function drag(cdp, x0, y0, x1, y1, o = {}) {
  const button = o.button ?? "left";
  const modifiers = o.modifiers ?? 0;
  const buttons = button === "left" ? 1 : button === "right" ? 2 : 4;
  await cdp.send("Input.dispatchMouseEvent", { type: "mousePressed", x: x0, y: y0, button, buttons, clickCount: 1, modifiers });
  const steps = o.steps ?? 10;
  for (let i = 1; i <= steps; i++) {
    const x = x0 + ((x1 - x0) * i) / steps;
    const y = y0 + ((y1 - y0) * i) / steps;
    await cdp.send("Input.dispatchMouseEvent", { type: "mouseMoved", x, y, button, buttons, modifiers });
    await sleep(20);
  }
  await cdp.send("Input.dispatchMouseEvent", { type: "mouseReleased", x: x1, y: y1, button, buttons: 0, clickCount: 1, modifiers });
}

const report = { checks: /** @type {{name: string, ok: boolean, detail?: any}[]} */ ([]) };
/** @param {string} name @param {boolean} ok @param {any} [detail] */
const check = (name, ok, detail) => {
  report.checks.push({ name, ok, detail });
  console.log(`${ok ? "ok" : "FAIL"} - ${name}${detail !== undefined ? ` ${JSON.stringify(detail)}` : ""}`);
};

const cdp = await connect();
try {
  await cdp.send("Runtime.enable");
  await cdp.send("Page.enable");
  await cdp.send("Page.navigate", { url });
  for (let i = 0; i < 100; i++) {
    if (await cdp.evaluate("!!(window.tetrayViewer && window.tetrayViewer.meta())")) break;
    await sleep(100);
  }
  check("the page connected and got hello", await cdp.evaluate("!!window.tetrayViewer.meta()"));
  const first = await cdp.evaluate("window.tetrayViewer.whenFinal(60000)");
  check("a final frame arrived", !!first && first.final === true, { seq: first?.seq, state_seq: first?.state_seq });
  const pixels = await cdp.evaluate(`(() => {
    const v = window.tetrayViewer, c = v.canvas, s = v.state();
    window.__pixels = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    return { width: c.width, height: c.height, size: s.size, state: s, header: v.lastFrame(),
             received: v.framesReceived(), drawn: v.framesDrawn(), errors: v.errors() };
  })()`);
  // The pixels come over in pieces: one DevTools message of several MB stalls.
  const pieces = [];
  const total = pixels.width * pixels.height * 4;
  for (let at = 0; at < total; at += 1 << 20) {
    pieces.push(Buffer.from(await cdp.evaluate(`(() => { const d = window.__pixels.subarray(${at}, ${at + (1 << 20)});
      let b = ""; for (let i = 0; i < d.length; i += 8192) b += String.fromCharCode.apply(null, d.subarray(i, i + 8192)); return btoa(b); })()`), "base64"));
  }
  pixels.rgba = Buffer.concat(pieces).toString("base64");
  writeFileSync(join(out, "canvas.rgba"), Buffer.from(pixels.rgba, "base64"));
  writeFileSync(join(out, "canvas.json"), JSON.stringify({ width: pixels.width, height: pixels.height, header: pixels.header }, null, 2));
  writeFileSync(join(out, "state.json"), JSON.stringify(pixels.state, null, 2) + "\n");
  check("the canvas is the state's size", pixels.width === pixels.size[0] && pixels.height === pixels.size[1], { canvas: [pixels.width, pixels.height], size: pixels.size });
  const pane = await cdp.evaluate(`(() => { const r = document.querySelector(".tv-pane"); return [r.clientWidth, r.clientHeight, window.devicePixelRatio]; })()`);
  check("the state's size is the image pane's CSS size times devicePixelRatio", pixels.size[0] === Math.round(pane[0] * pane[2]) && pixels.size[1] === Math.round(pane[1] * pane[2]), { pane });
  check("the final frame shown is the state's", pixels.header.final && pixels.header.state_seq === (await cdp.evaluate("window.tetrayViewer.seq()")));
  check("no error messages", pixels.errors.length === 0, pixels.errors);
  await screenshot(cdp, "page.png");
  if (renderCommand) {
    // `tetray render MESH ... --state OUT/state.json -o OUT/reference.png`: the reference to compare with.
    compareWith = join(out, "reference.png");
    execSync(`${renderCommand} --state ${JSON.stringify(join(out, "state.json"))} -o ${JSON.stringify(compareWith)}`, { stdio: "inherit" });
  }
  if (compareWith) {
    const ref = decodePng(readFileSync(compareWith));
    const canvas = Buffer.from(pixels.rgba, "base64");
    let differing = 0;
    let maxDiff = 0;
    if (ref.width === pixels.width && ref.height === pixels.height) {
      for (let i = 0; i < canvas.length; i += 4) {
        let d = 0;
        for (let k = 0; k < 4; k++) d = Math.max(d, Math.abs(canvas[i + k] - ref.rgba[i + k]));
        if (d > 0) differing++;
        maxDiff = Math.max(maxDiff, d);
      }
    }
    check("the canvas equals the reference PNG pixel for pixel", ref.width === pixels.width && ref.height === pixels.height && differing === 0,
      { ref: [ref.width, ref.height], differing, maxDiff });
  }

  /** @param {string} js */
  const final = (js = "null") =>
    cdp.evaluate(`(async () => { const r = (${js}); const h = await window.tetrayViewer.whenFinal(60000); return { h, s: window.tetrayViewer.state(), r, errors: window.tetrayViewer.errors() }; })()`);
  /** @param {string} selector */
  const rect = (selector) =>
    cdp.evaluate(`(() => { const r = document.querySelector(${JSON.stringify(selector)}).getBoundingClientRect(); return {x: r.x, y: r.y, w: r.width, h: r.height}; })()`);

  // A left drag across the image rotates: the camera changes and a new final frame comes.
  const before = pixels.state.camera;
  const box = await rect(".tv-pane");
  await drag(cdp, box.x + box.w * 0.5, box.y + box.h * 0.5, box.x + box.w * 0.62, box.y + box.h * 0.55);
  const afterDrag = await cdp.evaluate("window.tetrayViewer.whenFinal(60000).then(h => ({h, s: window.tetrayViewer.state(), n: window.tetrayViewer.framesDrawn()}))");
  check("a drag moved the camera", JSON.stringify(afterDrag.s.camera.position) !== JSON.stringify(before.position));
  check("frames were drawn while dragging", afterDrag.n > pixels.drawn + 1, { before: pixels.drawn, after: afterDrag.n });
  await screenshot(cdp, "after-drag.png");

  // Right drag zooms (dolly toward the focal point).
  const d0 = dist(afterDrag.s.camera);
  await drag(cdp, box.x + box.w * 0.5, box.y + box.h * 0.6, box.x + box.w * 0.5, box.y + box.h * 0.45, { button: "right" });
  const zoomed = await final();
  check("a right drag upward moves the camera closer", dist(zoomed.s.camera) < d0, { before: d0, after: dist(zoomed.s.camera) });

  // Camera presets from the server, then the parallel toggle keeps the view.
  const px = await final(`document.querySelector('[data-preset="+x"]').click()`);
  await sleep(300);
  const px2 = await final();
  const fwd = unit(sub(px2.s.camera.focal_point, px2.s.camera.position));
  check("+X looks along +X with +Z up", Math.abs(fwd[0] - 1) < 1e-9 && Math.abs(px2.s.camera.view_up[2] - 1) < 1e-9, { fwd, up: px2.s.camera.view_up, first: px.s.camera.position });
  const par = await final(`document.querySelector(".tv-toolbar .tv-toggle").click()`);
  const c = px2.s.camera;
  const expect = dist(c) * Math.tan((c.view_angle * Math.PI) / 360);
  check("parallel projection keeps the view at the focal point", par.s.camera.projection === "orthographic" && Math.abs(par.s.camera.parallel_scale - expect) < 1e-9 * expect,
    { parallel_scale: par.s.camera.parallel_scale, expect });
  await screenshot(cdp, "parallel.png");
  const reset = await final(`document.querySelector('[data-preset="reset"]').click()`);
  await sleep(300);
  await final();

  // The transfer-function editor: drag an opacity node up; the state follows.
  const plot = await rect(".tv-tf-plot");
  const op0 = JSON.stringify((await cdp.evaluate("window.tetrayViewer.state()")).transfer.opacity);
  await drag(cdp, plot.x + plot.w * 0.5, plot.y + plot.h - 10, plot.x + plot.w * 0.5, plot.y + plot.h * 0.3);
  const tfDrag = await final();
  check("a click-and-drag on the opacity plot adds and moves a node", JSON.stringify(tfDrag.s.transfer.opacity) !== op0 && tfDrag.s.transfer.opacity.length === JSON.parse(op0).length + 1,
    { before: JSON.parse(op0).length, after: tfDrag.s.transfer.opacity.length });
  // Right-click on the new node deletes it.
  await cdp.send("Input.dispatchMouseEvent", { type: "mousePressed", x: plot.x + plot.w * 0.5, y: plot.y + plot.h * 0.3, button: "right", buttons: 2, clickCount: 1 });
  await cdp.send("Input.dispatchMouseEvent", { type: "mouseReleased", x: plot.x + plot.w * 0.5, y: plot.y + plot.h * 0.3, button: "right", buttons: 0, clickCount: 1 });
  const tfDel = await final();
  check("a right click on an opacity node removes it", tfDel.s.transfer.opacity.length === JSON.parse(op0).length, { after: tfDel.s.transfer.opacity.length });

  // A built-in colour map replaces the colours and keeps the opacity.
  const names = (await cdp.evaluate("window.tetrayViewer.meta().colormaps")) ?? [];
  const mapName = names.find((/** @type {string} */ n) => n !== "viridis") ?? names[0];
  const mapped = await cdp.evaluate(`(async () => { const sel = document.querySelector(".tv-section select[title^='replace']"); sel.value = ${JSON.stringify(mapName)}; sel.dispatchEvent(new Event("change")); await new Promise(r => setTimeout(r, 1500)); await window.tetrayViewer.whenFinal(60000); return window.tetrayViewer.state(); })()`);
  check(`colour map ${mapName} replaces the colours and keeps the opacity`, JSON.stringify(mapped.transfer.opacity) === JSON.stringify(tfDel.s.transfer.opacity) && JSON.stringify(mapped.transfer.color) !== JSON.stringify(tfDel.s.transfer.color));
  await screenshot(cdp, "colormap.png");

  // tf auto.
  const auto = await cdp.evaluate(`(async () => { [...document.querySelectorAll("button")].find(b => b.textContent === "Auto" && b.title.startsWith("tetray tf auto")).click(); await new Promise(r => setTimeout(r, 2000)); await window.tetrayViewer.whenFinal(60000); return window.tetrayViewer.state(); })()`);
  check("tf auto replaces the transfer function", JSON.stringify(auto.transfer) !== JSON.stringify(mapped.transfer));
  await screenshot(cdp, "tf-auto.png");

  // Another field: the range goes back to the field's.
  const fields = (await cdp.evaluate("window.tetrayViewer.meta().fields")).map((/** @type {any} */ f) => f.name);
  if (fields.length > 1) {
    const other = fields.find((/** @type {string} */ f) => f !== auto.field && f !== "density") ?? fields[1];
    const f = await final(`(() => { const sel = document.querySelector(".tv-section select.tv-wide"); sel.value = ${JSON.stringify(other)}; sel.dispatchEvent(new Event("change")); })()`);
    check(`choosing field ${other} sends it`, f.s.field === other && (f.s.transfer.range ?? null) === null, { field: f.s.field, range: f.s.transfer.range });
    await screenshot(cdp, "field.png");
  }

  // Isosurface and clip plane.
  const iso = await final(`(() => { [...document.querySelectorAll("button")].find(b => b.textContent === "Add isosurface").click(); })()`);
  check("an isosurface is added", (iso.s.isosurfaces ?? []).length === 1 && iso.errors.length === 0, { iso: iso.s.isosurfaces, errors: iso.errors });
  const clip = await final(`(() => { document.querySelector(".tv-section button[title^='a plane normal to X']").click(); })()`);
  check("a clip plane along X is added", (clip.s.clip_planes ?? []).length === 1 && clip.s.clip_planes[0].normal[0] === 1, clip.s.clip_planes);
  const moved = await final(`(() => { const s = document.querySelector(".tv-list-row input[type=range]"); s.value = "250"; s.dispatchEvent(new Event("input")); s.value = "300"; s.dispatchEvent(new Event("change")); })()`);
  const b = (await cdp.evaluate("window.tetrayViewer.meta().bounds"));
  const want = b.min[0] + 0.3 * (b.max[0] - b.min[0]);
  check("the clip slider moves the plane across the bounds", Math.abs(moved.s.clip_planes[0].point[0] - want) < 1e-9 * Math.max(1, Math.abs(want)), { x: moved.s.clip_planes[0].point[0], want });
  await cdp.evaluate(`document.querySelector(".tv-section:has(.tv-slider) details, .tv-section") && [...document.querySelectorAll("details.tv-section")].forEach(d => d.open = true)`);
  await sleep(200);
  await screenshot(cdp, "iso-clip.png");
  const stats = await cdp.evaluate(`document.querySelectorAll(".tv-stats tr").length`);
  check("the statistics table shows the final frame's figures", stats > 5, { rows: stats });

  // An invalid state is refused by the server: the toast shows it and the page goes back.
  const good = await cdp.evaluate("window.tetrayViewer.state()");
  const bad = await cdp.evaluate(`(async () => { const s = window.tetrayViewer.state(); s.field = "no such field"; window.tetrayViewer.setState(s); await new Promise(r => setTimeout(r, 1500)); return { s: window.tetrayViewer.state(), errors: window.tetrayViewer.errors(), toast: [...document.querySelectorAll(".tv-toast")].map(t => t.textContent) }; })()`);
  check("an invalid state shows the server's error and the page returns to the last good state", bad.toast.length > 0 && bad.s.field === good.field, { toast: bad.toast, field: bad.s.field });
  await screenshot(cdp, "error.png");

  // Downloads are caught at the anchor's click (the browser's own download machinery is not needed):
  // the blob's bytes come back base64-encoded.
  await cdp.evaluate(`(() => {
    window.__downloads = [];
    HTMLAnchorElement.prototype.click = function () {
      const name = this.download;
      window.__downloads.push(fetch(this.href).then(r => r.arrayBuffer()).then(b => {
        const u = new Uint8Array(b); let s = ""; for (let i = 0; i < u.length; i += 8192) s += String.fromCharCode.apply(null, u.subarray(i, i + 8192));
        return { name, base64: btoa(s) };
      }));
    };
  })()`);
  const takeDownload = async () => {
    for (let i = 0; i < 150; i++) {
      const n = await cdp.evaluate("window.__downloads.length");
      if (n > 0) return cdp.evaluate("window.__downloads.shift()");
      await sleep(200);
    }
    return null;
  };
  await cdp.evaluate(`(() => { const i = document.querySelectorAll(".tv-section input[title^='width'], .tv-section input[title^='height']"); i[0].value = "320"; i[1].value = "200"; [...document.querySelectorAll("button")].find(b => b.textContent === "Save PNG").click(); })()`);
  const shotFile = await takeDownload();
  const shot = shotFile ? decodePng(Buffer.from(shotFile.base64, "base64")) : null;
  check("Save PNG downloads a 320x200 PNG", !!shot && shot.width === 320 && shot.height === 200 && shotFile.name === "tetray-320x200.png", shot ? { name: shotFile.name, size: [shot.width, shot.height] } : null);
  if (shotFile) writeFileSync(join(out, shotFile.name), Buffer.from(shotFile.base64, "base64"));

  await cdp.evaluate(`[...document.querySelectorAll("button")].find(b => b.textContent === "Save state").click()`);
  const stateFile = await takeDownload();
  const saved = stateFile ? JSON.parse(Buffer.from(stateFile.base64, "base64").toString("utf8")) : null;
  const current = await cdp.evaluate("window.tetrayViewer.state()");
  check("Save state downloads tetray-state.json holding the current state", !!saved && stateFile.name === "tetray-state.json" && JSON.stringify(saved) === JSON.stringify(current));

  // Load state through the file chooser: a state with another integrator and camera.
  await cdp.send("Page.setInterceptFileChooserDialog", { enabled: true });
  const loadFile = join(out, "load-me.json");
  const toLoad = { ...current, integrator: "mip", isosurfaces: [], clip_planes: [], size: [10, 10] };
  writeFileSync(loadFile, JSON.stringify(toLoad));
  const chooser = cdp.once("Page.fileChooserOpened");
  await cdp.evaluate(`[...document.querySelectorAll("button")].find(b => b.textContent === "Load state…").click()`);
  const opened = await Promise.race([chooser, sleep(10000).then(() => { throw new Error("no file chooser opened for Load state"); })]);
  await cdp.send("DOM.setFileInputFiles", { files: [loadFile], backendNodeId: opened.backendNodeId });
  await sleep(500);
  const loaded = await final();
  check("Load state sends the file's state with the view's size", loaded.s.integrator === "mip" && loaded.s.size[0] === current.size[0] && loaded.h.image_width === current.size[0],
    { integrator: loaded.s.integrator, size: loaded.s.size, errors: loaded.errors.slice(-2) });
  await screenshot(cdp, "loaded-mip.png");

  // Import a transfer function file (tetray JSON) through the file chooser.
  const tfFile = join(out, "import.json");
  writeFileSync(tfFile, JSON.stringify({ color: [[0, 1, 0, 0], [1, 0, 0, 1]], opacity: [[0, 0], [1, 3]] }));
  const chooser2 = cdp.once("Page.fileChooserOpened");
  await cdp.evaluate(`[...document.querySelectorAll("button")].find(b => b.textContent === "Import…").click()`);
  const opened2 = await Promise.race([chooser2, sleep(10000).then(() => { throw new Error("no file chooser opened for Import"); })]);
  await cdp.send("DOM.setFileInputFiles", { files: [tfFile], backendNodeId: opened2.backendNodeId });
  await sleep(800);
  const imported = await final();
  check("Import reads a tetray JSON transfer function", JSON.stringify(imported.s.transfer.color) === JSON.stringify([[0, 1, 0, 0], [1, 0, 0, 1]]), imported.s.transfer);
  await screenshot(cdp, "imported.png");

  // A ParaView preset file with two presets: the first is applied and a picker offers both.
  const pvFile = join(out, "presets.json");
  writeFileSync(pvFile, JSON.stringify([
    { Name: "Red to blue", ColorSpace: "RGB", RGBPoints: [0, 1, 0, 0, 1, 0, 0, 1] },
    { Name: "Green to white", ColorSpace: "RGB", RGBPoints: [0, 0, 1, 0, 1, 1, 1, 1] },
  ]));
  const chooser3 = cdp.once("Page.fileChooserOpened");
  await cdp.evaluate(`[...document.querySelectorAll("button")].find(b => b.textContent === "Import…").click()`);
  const opened3 = await Promise.race([chooser3, sleep(10000).then(() => { throw new Error("no file chooser opened for Import"); })]);
  await cdp.send("DOM.setFileInputFiles", { files: [pvFile], backendNodeId: opened3.backendNodeId });
  await sleep(800);
  const picker = await cdp.evaluate(`(() => { const sel = document.querySelector("select[title='the presets in the imported file']"); return { hidden: sel.hidden, options: [...sel.options].map(o => o.value) }; })()`);
  check("a ParaView file with two presets shows a preset picker", !picker.hidden && picker.options.length === 2, picker);
  const second = await cdp.evaluate(`(async () => { const sel = document.querySelector("select[title='the presets in the imported file']"); sel.value = sel.options[1].value; sel.dispatchEvent(new Event("change")); await new Promise(r => setTimeout(r, 800)); return window.tetrayViewer.state().transfer.color; })()`);
  check("choosing the second preset applies it", JSON.stringify(second[0]) === JSON.stringify([0, 0, 1, 0]), second);

  // Export downloads the transfer function.
  await cdp.evaluate(`[...document.querySelectorAll("button")].find(b => b.textContent === "Export").click()`);
  const tfOut = await takeDownload();
  const exported = tfOut ? JSON.parse(Buffer.from(tfOut.base64, "base64").toString("utf8")) : null;
  check("Export downloads tetray-tf.json with the current nodes", !!exported && tfOut.name === "tetray-tf.json" && JSON.stringify(exported.color) === JSON.stringify(second), exported);

  // The log scale toggle sets transfer.log (density's range is positive) and the frame follows.
  await final(`(() => { const sel = document.querySelector(".tv-section select.tv-wide"); sel.value = "density"; sel.dispatchEvent(new Event("change")); })()`);
  const logged = await final(`(() => { const box = [...document.querySelectorAll("label")].find(l => l.textContent.trim() === "log scale").querySelector("input"); box.click(); })()`);
  check("log scale sets transfer.log and renders", logged.s.transfer.log === true && logged.h.final && logged.errors.length === bad.errors.length, { log: logged.s.transfer.log, errors: logged.errors.slice(bad.errors.length) });
  await screenshot(cdp, "log-scale.png");

  // The notebook widget: the one-file bundle loaded as a module, rendered by its default export with a
  // stand-in for anywidget's model that carries the messages over a WebSocket of this page's origin,
  // binary frames as {type: "frame_bin"} with a DataView buffer, as Jupyter hands them.
  const widget = await cdp.evaluate(`(async () => {
    const text = ${JSON.stringify(bundleWebFolder())};
    const url = URL.createObjectURL(new Blob([text], { type: "text/javascript" }));
    const mod = await import(url);
    const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    ws.binaryType = "arraybuffer";
    const handlers = [];
    const sent = [];
    const model = {
      get: (k) => (k === "height" ? 420 : undefined),
      send: (m) => { sent.push(m.type); if (m.type !== "connect" && ws.readyState === 1) ws.send(JSON.stringify(m)); },
      on: (e, cb) => handlers.push(cb),
      off: () => handlers.splice(0),
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") for (const h of handlers) h(JSON.parse(ev.data), []);
      else { const pad = new Uint8Array(ev.data.byteLength + 16); pad.set(new Uint8Array(ev.data), 8);
             for (const h of handlers) h({ type: "frame_bin" }, [new DataView(pad.buffer, 8, ev.data.byteLength)]); }
    };
    await new Promise((r) => (ws.onopen = r));
    const host = document.createElement("div");
    host.id = "widget-host";
    Object.assign(host.style, { position: "fixed", left: "40px", top: "60px", width: "900px", zIndex: 100, border: "1px solid #555" });
    document.body.append(host);
    const cleanup = mod.default.render({ model, el: host });
    const canvas = host.querySelector("canvas.tv-image");
    for (let i = 0; i < 600; i++) {
      await new Promise((r) => setTimeout(r, 100));
      const q = host.querySelector(".tv-quality");
      if (q && q.textContent === "exact" && canvas.width > 16) break;
    }
    const quality = host.querySelector(".tv-quality").textContent;
    const pane = host.querySelector(".tv-pane");
    return { quality, canvas: [canvas.width, canvas.height], pane: [pane.clientWidth * devicePixelRatio, pane.clientHeight * devicePixelRatio], sent: sent.slice(0, 3),
             height: host.firstElementChild.getBoundingClientRect().height, hasCleanup: typeof cleanup === "function" };
  })()`);
  check("the widget bundle renders in anywidget's way and shows an exact frame", widget.quality === "exact" && widget.canvas[0] === Math.round(widget.pane[0]) && widget.canvas[1] === Math.round(widget.pane[1]) && widget.sent[0] === "connect" && widget.hasCleanup && widget.height === 420, widget);
  await screenshot(cdp, "widget.png");
  report.console = cdp.consoleLines;
} catch (e) {
  check("the run finished", false, String(/** @type {Error} */ (e).stack ?? e));
  report.console = cdp.consoleLines;
} finally {
  writeFileSync(join(out, "report.json"), JSON.stringify(report, null, 2));
  cdp.close();
  chrome.kill();
}
const failed = report.checks.filter((c) => !c.ok).length;
console.log(`${report.checks.length - failed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
