// @ts-check
// The viewer: holds the view state, sends it in full with every change (`state` messages, `seq`
// increasing), shows the frames that come back, and wires the widgets (image, transfer-function
// editor, panels) to the state. `createViewer(el, transport)` runs on the standalone page (app.js,
// over a WebSocket) and in the Jupyter widget (the default export, anywidget's `render`, over the
// widget's comm); see bundle.md for how the widget gets this file and its siblings as one module.

import { Requests, cloneJson, parseFrame, toArrayBuffer } from "./protocol.js";
import { isValidCamera } from "./camera.js";
import { effectiveRange, explicitTransfer, fieldMeta } from "./transfer.js";
import { el } from "./dom.js";
import { css } from "./style.js";
import { ImageView } from "./image_view.js";
import { CameraToolbar } from "./camera_toolbar.js";
import { TransferEditor } from "./tf_editor.js";
import { FieldPanel } from "./field_panel.js";
import { ModesPanel } from "./modes_panel.js";
import { IsosurfacePanel } from "./isosurface_panel.js";
import { ClipPanel } from "./clip_panel.js";
import { OutputPanel } from "./output_panel.js";
import { StatsTable } from "./stats_table.js";
import { TimeSlider } from "./time_slider.js";
import { StatusBar } from "./status_bar.js";

/** @typedef {import("./protocol.js").Transport} Transport */
/** @typedef {import("./protocol.js").ViewState} ViewState */
/** @typedef {import("./protocol.js").MeshMeta} MeshMeta */
/** @typedef {import("./protocol.js").FrameHeader} FrameHeader */

/**
 * What the viewer offers its widgets.
 * @typedef {object} ViewerContext
 * @property {() => ViewState} state  the current state (read only: change it through `change`)
 * @property {() => MeshMeta | null} meta
 * @property {() => Record<string, any> | null} limits  `hello.limits`
 * @property {(edit: (s: ViewState) => void, options?: {interacting?: boolean, source?: object}) => void} change
 *   edits a copy of the state and sends it; `interacting` while a drag or slider moves (coarse frames);
 *   `source` is the widget that made the change (it is refreshed too, and may skip rebuilding itself)
 * @property {(type: string, fields?: object) => Promise<any>} request  a request answered by `id`
 * @property {(message: string, kind?: "error" | "info") => void} toast
 * @property {(state: ViewState) => void} load  replaces the whole state (keeping the view's size)
 * @property {() => void} refresh  redraws every widget from the state
 * @property {Record<string, {color: number[][], opacity?: number[][]}>} colormaps  built-in maps fetched so far
 * @property {Set<string>} colormapsPending
 */

/**
 * What `createViewer` returns; the standalone page also puts it on `window.tetrayViewer` for tests.
 * @typedef {object} ViewerHandle
 * @property {() => ViewState | null} state  a copy of the current state
 * @property {(state: ViewState) => number} setState  sends `state` as it is (its size too); returns its seq
 * @property {() => FrameHeader | null} lastFrame  the header of the frame on the canvas
 * @property {() => number} framesReceived  binary frames received (and acknowledged)
 * @property {() => number} framesDrawn
 * @property {() => number} seq  the seq of the last state sent
 * @property {() => MeshMeta | null} meta
 * @property {(timeoutMs?: number) => Promise<FrameHeader>} whenFinal
 *   resolves when the final frame of the last state sent is on the canvas
 * @property {() => string[]} errors  error messages received, oldest first
 * @property {HTMLCanvasElement} canvas  the image canvas
 * @property {() => void} destroy
 */

/** Sent states remembered, to fall back to when the server refuses the newest. */
const SENT_KEPT = 64;

/** A stand-in state before `hello` (never sent). @type {ViewState} */
const NO_STATE = {
  tetray_state: 1,
  camera: { position: [0, 0, 1], focal_point: [0, 0, 0], view_up: [0, 1, 0], projection: "perspective", view_angle: 30 },
};

class Viewer {
  /**
   * @param {HTMLElement} host @param {Transport} transport
   * @param {{imageId?: string, height?: string}} options
   */
  constructor(host, transport, options) {
    this.host = host;
    this.transport = transport;
    /** @type {ViewState | null} */
    this.current = null;
    /** @type {MeshMeta | null} */
    this.metaValue = null;
    /** @type {Record<string, any> | null} */
    this.limitsValue = null;
    this.seqValue = 0;
    /** @type {{seq: number, state: ViewState}[]} */
    this.sent = [];
    /** @type {Set<number>} */
    this.refused = new Set();
    this.received = 0;
    this.drawnCount = 0;
    /** @type {FrameHeader | null} */
    this.last = null;
    /** @type {string[]} */
    this.errorLog = [];
    /** @type {{resolve: (h: FrameHeader) => void, seq: number}[]} */
    this.finalWaiters = [];
    /** @type {number | null} */
    this.flushHandle = null;
    /** @type {Set<object | null>} */
    this.pendingSources = new Set();
    this.requests = new Requests((m) => this.transport.send(m));

    /** @type {ViewerContext} */
    this.ctx = {
      state: () => this.current ?? NO_STATE,
      meta: () => this.metaValue,
      limits: () => this.limitsValue,
      change: (edit, opts) => this.change(edit, opts),
      request: (type, fields) => this.requests.request(type, fields),
      toast: (message, kind) => this.status.toast(message, kind),
      load: (state) => this.load(state),
      refresh: () => this.refresh(null),
      colormaps: {},
      colormapsPending: new Set(),
    };

    this.status = new StatusBar();
    this.image = new ImageView(
      {
        camera: () => this.ctx.state().camera,
        onCamera: (camera, interacting) => {
          if (!isValidCamera(camera)) return;
          this.change((s) => {
            s.camera = camera;
          }, { interacting, source: this.image });
        },
        onResize: (size) => this.resized(size),
        onDrawn: (header) => this.drawn(header),
        onError: (message) => this.status.toast(message),
      },
      { imageId: options.imageId },
    );
    this.toolbar = new CameraToolbar(this.ctx, this.image.toolbar);
    this.title = el("div", { class: "tv-title" }, el("strong", {}, "tetray"), el("span", { class: "tv-note" }, "waiting for the server"));
    this.fieldPanel = new FieldPanel(this.ctx);
    this.editor = new TransferEditor(this.ctx);
    this.modes = new ModesPanel(this.ctx);
    this.isosurfaces = new IsosurfacePanel(this.ctx);
    this.clips = new ClipPanel(this.ctx);
    this.time = new TimeSlider(this.ctx);
    this.output = new OutputPanel(this.ctx);
    this.stats = new StatsTable();
    /** Widgets refreshed on every state change, in this order. */
    this.widgets = [this.toolbar, this.fieldPanel, this.editor, this.modes, this.isosurfaces, this.clips, this.time, this.output];

    this.root = el(
      "div",
      { class: "tetray-viewer tv-waiting", style: options.height ? { height: options.height } : undefined },
      el("style", {}, css),
      el("div", { class: "tv-main" }, this.image.pane, this.status.element, this.status.toasts),
      el(
        "aside",
        { class: "tv-side" },
        this.title,
        this.fieldPanel.element,
        this.editor.element,
        this.modes.element,
        this.isosurfaces.element,
        this.clips.element,
        this.time.element,
        this.output.element,
        this.stats.element,
      ),
    );
    host.append(this.root);

    transport.onText((m) => this.onText(m));
    transport.onBinary((data) => this.onBinary(data));
    if (transport.onStatus) transport.onStatus((status, detail) => this.onStatus(status, detail));
    else this.onStatus("open");
  }

  // ---- the state ----

  /**
   * @param {(s: ViewState) => void} edit
   * @param {{interacting?: boolean, source?: object}} [options]
   */
  change(edit, options = {}) {
    if (!this.current) return;
    const next = cloneJson(this.current);
    edit(next);
    this.current = next;
    this.pendingSources.add(options.source ?? null);
    if (options.interacting) {
      // While dragging, one state per animation frame is plenty: the server renders the newest.
      if (this.flushHandle === null) this.flushHandle = requestAnimationFrame(() => this.flush(true));
    } else {
      this.flush(false);
    }
  }

  /** Sends the current state and redraws the widgets. @param {boolean} interacting */
  flush(interacting) {
    if (this.flushHandle !== null) {
      cancelAnimationFrame(this.flushHandle);
      this.flushHandle = null;
    }
    if (!this.current) return;
    this.send(interacting);
    const sources = [...this.pendingSources];
    this.pendingSources.clear();
    this.refresh(sources.length === 1 ? sources[0] : null);
  }

  /** @param {boolean} interacting */
  send(interacting) {
    if (!this.current) return;
    const seq = ++this.seqValue;
    this.sent.push({ seq, state: this.current });
    if (this.sent.length > SENT_KEPT) this.sent.shift();
    this.transport.send({ type: "state", seq, state: this.current, interacting });
  }

  /** @param {ViewState} state  a whole state from a file: sent with the view's own size */
  load(state) {
    const size = this.current?.size ?? this.image.wantedSize();
    this.replace({ ...cloneJson(state), size: [...size] });
  }

  /** @param {ViewState} state */
  replace(state) {
    this.current = cloneJson(state);
    this.pendingSources.add(null);
    this.flush(false);
  }

  /** @param {[number, number]} size */
  resized(size) {
    const s = this.current;
    if (!s || (s.size && s.size[0] === size[0] && s.size[1] === size[1])) return;
    this.change((st) => {
      st.size = size;
    });
  }

  /** Redraws every widget and the overlay. @param {object | null} source */
  refresh(source) {
    if (!this.current) return;
    // A camera drag changes nothing the panels show but the projection toggle.
    if (source === this.image) this.toolbar.refresh();
    else for (const w of this.widgets) w.refresh(source);
    const s = this.current;
    const meta = this.metaValue;
    const transfer = explicitTransfer(s.transfer ?? {}, this.ctx.colormaps);
    const range = effectiveRange(s, meta);
    const field = fieldMeta(s, meta);
    const legend =
      s.ui?.legend !== false && transfer?.color && range
        ? { color: transfer.color, range, log: !!transfer.log, title: field?.name ?? s.field ?? "" }
        : null;
    this.image.setOverlay(legend, s.camera, s.ui?.axes !== false);
  }

  // ---- messages ----

  /** @param {import("./protocol.js").ConnectionStatus} status @param {string} [detail] */
  onStatus(status, detail) {
    this.status.setConnection(status, detail);
    if (status === "closed") {
      this.requests.failAll("the connection closed");
      this.root.classList.add("tv-waiting");
      this.image.setPlaceholder(this.image.drawn ? "" : "disconnected");
    }
  }

  /** @param {any} message */
  onText(message) {
    if (!message || typeof message !== "object") return;
    switch (message.type) {
      case "hello":
        this.hello(message);
        return;
      case "error":
        this.errorLog.push(String(message.message));
        if (this.requests.dispatch(message)) return;
        this.status.toast(String(message.message));
        if (typeof message.seq === "number") this.refusedState(message.seq);
        return;
      default:
        this.requests.dispatch(message);
    }
  }

  /** @param {any} message */
  hello(message) {
    this.metaValue = message.meta ?? null;
    this.limitsValue = message.limits ?? null;
    const reconnect = this.current !== null;
    if (!reconnect) this.current = cloneJson(message.state);
    this.image.resetFrames();
    this.root.classList.remove("tv-waiting");
    this.image.setPlaceholder("rendering…");
    const meta = this.metaValue;
    const title = this.title.querySelector(".tv-note");
    const name = /** @type {HTMLElement} */ (this.title.firstChild);
    // A path names the mesh by its file; the whole path is the tooltip.
    name.textContent = (meta?.name ?? "tetray").split(/[\\/]/).pop() || "tetray";
    name.title = meta?.name ?? "";
    if (title && meta) title.textContent = `${meta.points.toLocaleString("en")} points, ${meta.tets.toLocaleString("en")} tetrahedra`;
    const state = /** @type {ViewState} */ (this.current);
    state.size = this.image.wantedSize();
    this.pendingSources.add(null);
    this.flush(false);
  }

  /**
   * The server refused state `seq` (it keeps the previous one): when it is the newest, the page goes
   * back to the newest state before it that was not refused, so the controls show what is rendered.
   * @param {number} seq
   */
  refusedState(seq) {
    this.refused.add(seq);
    if (seq !== this.seqValue) return;
    for (let i = this.sent.length - 1; i >= 0; i--) {
      const entry = this.sent[i];
      if (entry.seq < seq && !this.refused.has(entry.seq)) {
        this.current = cloneJson(entry.state);
        this.refresh(null);
        return;
      }
    }
  }

  /** @param {ArrayBuffer} data */
  onBinary(data) {
    let frame;
    try {
      frame = parseFrame(data);
    } catch (e) {
      this.status.toast(/** @type {Error} */ (e).message);
      return;
    }
    this.received++;
    this.transport.send({ type: "ack", seq: frame.header.seq });
    if (frame.header.kind === "screenshot") {
      this.requests.dispatch({ ...frame.header, payload: frame.payload });
      return;
    }
    this.image.receive(frame);
  }

  /** @param {FrameHeader} header */
  drawn(header) {
    this.drawnCount++;
    this.last = header;
    this.status.showFrame(header);
    if (header.final) {
      this.stats.show(header.stats, header);
      const ready = this.finalWaiters.filter((w) => header.state_seq >= w.seq);
      this.finalWaiters = this.finalWaiters.filter((w) => header.state_seq < w.seq);
      for (const w of ready) w.resolve(header);
    }
  }

  /** @returns {ViewerHandle} */
  handle() {
    return {
      state: () => (this.current ? cloneJson(this.current) : null),
      setState: (state) => {
        this.replace(state);
        return this.seqValue;
      },
      lastFrame: () => this.last,
      framesReceived: () => this.received,
      framesDrawn: () => this.drawnCount,
      seq: () => this.seqValue,
      meta: () => this.metaValue,
      whenFinal: (timeoutMs = 60000) =>
        new Promise((resolve, reject) => {
          const seq = this.seqValue;
          if (this.last && this.last.final && this.last.state_seq >= seq) {
            resolve(this.last);
            return;
          }
          const waiter = { seq, resolve };
          this.finalWaiters.push(waiter);
          setTimeout(() => {
            if (this.finalWaiters.includes(waiter)) {
              this.finalWaiters = this.finalWaiters.filter((w) => w !== waiter);
              reject(new Error(`no final frame for state ${seq} within ${timeoutMs} ms`));
            }
          }, timeoutMs);
        }),
      errors: () => [...this.errorLog],
      canvas: this.image.canvas,
      destroy: () => this.destroy(),
    };
  }

  destroy() {
    if (this.flushHandle !== null) cancelAnimationFrame(this.flushHandle);
    this.image.destroy();
    this.requests.failAll("the viewer was closed");
    this.root.remove();
    if (this.transport.close) this.transport.close();
  }
}

/**
 * Builds the viewer inside `host` and starts talking over `transport`; the server's `hello` fills it.
 * @param {HTMLElement} host
 * @param {Transport} transport
 * @param {{imageId?: string, height?: string}} [options]  `imageId`: the image canvas's id (the
 *   standalone page uses "tetray-image"); `height`: a CSS height for the viewer (the widget's)
 * @returns {ViewerHandle}
 */
export function createViewer(host, transport, options = {}) {
  return new Viewer(host, transport, options).handle();
}

/**
 * The widget's transport: anywidget's `model.send` and its `msg:custom` events. Binary frames arrive
 * as `{type: "frame_bin"}` with the frame's bytes in `buffers[0]`.
 * @param {{send: (m: any, callbacks?: any, buffers?: any[]) => void, on: (event: string, cb: (...args: any[]) => void) => void, off?: (event: string, cb: (...args: any[]) => void) => void}} model
 * @returns {Transport}
 */
export function widgetTransport(model) {
  /** @type {((m: any) => void)[]} */
  const texts = [];
  /** @type {((d: ArrayBuffer) => void)[]} */
  const binaries = [];
  const handler = (/** @type {any} */ message, /** @type {any[] | undefined} */ buffers) => {
    if (message && message.type === "frame_bin") {
      const buffer = buffers && buffers[0];
      if (buffer) for (const cb of binaries) cb(toArrayBuffer(buffer));
    } else {
      for (const cb of texts) cb(message);
    }
  };
  model.on("msg:custom", handler);
  return {
    send: (m) => model.send(m),
    onText: (cb) => texts.push(cb),
    onBinary: (cb) => binaries.push(cb),
    onStatus: (cb) => cb("open"),
    close: () => model.off && model.off("msg:custom", handler),
  };
}

export default {
  /**
   * anywidget's entry point. The widget's Python side answers `{type: "connect"}` with `hello`
   * (a WebSocket gets `hello` on connecting; a comm has no such moment per view).
   * @param {{model: any, el: HTMLElement}} args
   */
  render({ model, el: host }) {
    const transport = widgetTransport(model);
    const height = typeof model.get === "function" ? model.get("height") : undefined;
    const viewer = createViewer(host, transport, { height: typeof height === "number" ? `${height}px` : height || "640px" });
    transport.send({ type: "connect" });
    return () => viewer.destroy();
  },
};
