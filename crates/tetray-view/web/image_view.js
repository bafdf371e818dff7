// @ts-check
// The image: the canvas that shows the server's frames, the overlay with the legend and the orientation
// axes, and ParaView's mouse bindings that move the camera.
//
// The canvas's backing store is always the drawn frame's full size (`image_width` x `image_height`,
// the state's `size`), and a final frame is drawn 1:1 without smoothing, so its pixels read back with
// getImageData are the PNG's. Coarse and refining frames are smaller and are scaled up, smoothed.

import { PAYLOAD_MIME, shouldDraw } from "./protocol.js";
import { dollyDrag, panDrag, rollDrag, rotateDrag, wheelZoom } from "./camera.js";
import { drawLegend } from "./legend.js";
import { drawAxes } from "./axes.js";
import { el, fitCanvas } from "./dom.js";

/** @typedef {import("./protocol.js").Frame} Frame */
/** @typedef {import("./protocol.js").FrameHeader} FrameHeader */
/** @typedef {import("./protocol.js").CameraState} CameraState */
/** @typedef {import("./legend.js").LegendSpec} LegendSpec */

/**
 * @typedef {object} ImageViewCallbacks
 * @property {() => CameraState} camera  the current camera
 * @property {(camera: CameraState, interacting: boolean) => void} onCamera  the mouse moved the camera
 * @property {(size: [number, number]) => void} onResize  the pane's size in device pixels changed
 * @property {(header: FrameHeader) => void} onDrawn  a frame was drawn
 * @property {(message: string) => void} onError
 */

/** How long the pane must keep a size before the state follows it. */
const RESIZE_DEBOUNCE_MS = 150;
/** How long after the last wheel event the zoom counts as finished. */
const WHEEL_SETTLE_MS = 250;

/**
 * Decodes an image payload without colour-space conversion, so that PNG bytes arrive as they are.
 * @param {Frame} frame @returns {Promise<ImageBitmap>}
 */
export function decodePayload(frame) {
  const type = PAYLOAD_MIME[/** @type {"jpeg" | "png"} */ (frame.header.format)];
  if (!type) return Promise.reject(new Error(`frame format ${frame.header.format} cannot be shown`));
  const blob = new Blob([/** @type {BlobPart} */ (frame.payload)], { type });
  return createImageBitmap(blob, { colorSpaceConversion: "none", premultiplyAlpha: "none" });
}

/**
 * The size in device pixels that the state should ask for, for a pane of CSS size `width` x `height`.
 * @param {number} width @param {number} height @param {number} dpr @returns {[number, number]}
 */
export function deviceSize(width, height, dpr) {
  return [Math.max(16, Math.round(width * dpr)), Math.max(16, Math.round(height * dpr))];
}

export class ImageView {
  /**
   * @param {ImageViewCallbacks} callbacks
   * @param {{imageId?: string}} [options]
   */
  constructor(callbacks, options = {}) {
    this.callbacks = callbacks;
    this.canvas = el("canvas", { class: "tv-image", id: options.imageId, width: 1, height: 1 });
    this.overlay = el("canvas", { class: "tv-overlay" });
    this.placeholder = el("div", { class: "tv-placeholder" }, "connecting…");
    this.toolbar = el("div", { class: "tv-toolbar" });
    this.badges = el("div", { class: "tv-badges" });
    this.pane = el("div", { class: "tv-pane", tabindex: 0 }, this.canvas, this.overlay, this.placeholder, this.toolbar, this.badges);
    /** @type {FrameHeader | null} */
    this.drawn = null;
    this.framesDecoded = 0;
    /** @type {LegendSpec | null} */
    this.legend = null;
    /** @type {CameraState | null} */
    this.overlayCamera = null;
    this.showAxes = true;
    /** @type {ReturnType<typeof setTimeout> | undefined} */
    this.resizeTimer = undefined;
    /** @type {ReturnType<typeof setTimeout> | undefined} */
    this.wheelTimer = undefined;
    /** @type {{mode: "rotate" | "roll" | "zoom" | "pan", x: number, y: number, id: number} | null} */
    this.drag = null;
    this.bindMouse();
    this.observer = new ResizeObserver(() => this.paneResized());
    this.observer.observe(this.pane);
  }

  /** The pane's CSS size. */
  cssSize() {
    return { width: Math.max(1, this.pane.clientWidth), height: Math.max(1, this.pane.clientHeight) };
  }

  /** The state size for the pane as it is now. @returns {[number, number]} */
  wantedSize() {
    const { width, height } = this.cssSize();
    return deviceSize(width, height, window.devicePixelRatio || 1);
  }

  paneResized() {
    this.redrawOverlay();
    clearTimeout(this.resizeTimer);
    this.resizeTimer = setTimeout(() => this.callbacks.onResize(this.wantedSize()), RESIZE_DEBOUNCE_MS);
  }

  /**
   * Takes a received frame: decodes it and draws it if it is still the newest by the time it is decoded.
   * @param {Frame} frame
   */
  async receive(frame) {
    if (frame.header.format === "rgba32f") return; // raw floats are for tests of the server, not shown
    let bitmap;
    try {
      bitmap = await decodePayload(frame);
    } catch (e) {
      this.callbacks.onError(`cannot decode frame ${frame.header.seq}: ${/** @type {Error} */ (e).message}`);
      return;
    }
    this.framesDecoded++;
    if (!shouldDraw(this.drawn, frame.header)) {
      bitmap.close();
      return;
    }
    this.draw(frame.header, bitmap);
    bitmap.close();
    this.drawn = frame.header;
    this.callbacks.onDrawn(frame.header);
  }

  /**
   * @param {FrameHeader} header @param {ImageBitmap} bitmap
   */
  draw(header, bitmap) {
    const width = header.image_width ?? header.width;
    const height = header.image_height ?? header.height;
    if (this.canvas.width !== width || this.canvas.height !== height) {
      this.canvas.width = width;
      this.canvas.height = height;
    }
    const dpr = window.devicePixelRatio || 1;
    this.canvas.style.width = `${width / dpr}px`;
    this.canvas.style.height = `${height / dpr}px`;
    const ctx = /** @type {CanvasRenderingContext2D} */ (this.canvas.getContext("2d"));
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.globalAlpha = 1;
    ctx.globalCompositeOperation = "copy";
    const exact = bitmap.width === width && bitmap.height === height;
    ctx.imageSmoothingEnabled = !exact;
    if (!exact) ctx.imageSmoothingQuality = "medium";
    if (exact) ctx.drawImage(bitmap, 0, 0);
    else ctx.drawImage(bitmap, 0, 0, width, height);
    ctx.globalCompositeOperation = "source-over";
    this.placeholder.hidden = true;
  }

  /** Forgets the drawn frame (a new session numbers its frames afresh). */
  resetFrames() {
    this.drawn = null;
  }

  /** @param {string} text */
  setPlaceholder(text) {
    this.placeholder.textContent = text;
    this.placeholder.hidden = this.drawn !== null && text === "";
  }

  /**
   * Sets what the overlay shows and redraws it.
   * @param {LegendSpec | null} legend @param {CameraState | null} camera @param {boolean} showAxes
   */
  setOverlay(legend, camera, showAxes) {
    this.legend = legend;
    this.overlayCamera = camera;
    this.showAxes = showAxes;
    this.redrawOverlay();
  }

  redrawOverlay() {
    const { ctx, width, height } = fitCanvas(this.overlay);
    ctx.clearRect(0, 0, width, height);
    if (this.legend) drawLegend(ctx, width, height, this.legend);
    if (this.showAxes && this.overlayCamera) drawAxes(ctx, height, this.overlayCamera);
  }

  bindMouse() {
    const pane = this.pane;
    pane.addEventListener("contextmenu", (e) => e.preventDefault());
    pane.addEventListener("pointerdown", (e) => {
      if (e.target !== pane && e.target !== this.canvas && e.target !== this.overlay) return;
      if (this.drag) return;
      /** @type {"rotate" | "roll" | "zoom" | "pan" | null} */
      let mode = null;
      if (e.button === 0) mode = e.shiftKey ? "roll" : e.ctrlKey || e.metaKey ? "zoom" : "rotate";
      else if (e.button === 1) mode = "pan";
      else if (e.button === 2) mode = e.shiftKey ? "pan" : "zoom";
      if (!mode) return;
      e.preventDefault();
      pane.focus({ preventScroll: true });
      const { x, y } = this.local(e);
      this.drag = { mode, x, y, id: e.pointerId };
      pane.setPointerCapture(e.pointerId);
      pane.classList.add("tv-dragging");
    });
    pane.addEventListener("pointermove", (e) => {
      const drag = this.drag;
      if (!drag || e.pointerId !== drag.id) return;
      const { x, y } = this.local(e);
      const dx = x - drag.x;
      const dy = y - drag.y;
      if (dx === 0 && dy === 0) return;
      const { width, height } = this.cssSize();
      const camera = this.callbacks.camera();
      let next;
      if (drag.mode === "rotate") next = rotateDrag(camera, dx, dy, width, height);
      else if (drag.mode === "roll") next = rollDrag(camera, drag.x, drag.y, x, y, width, height);
      else if (drag.mode === "zoom") next = dollyDrag(camera, dy, height);
      else next = panDrag(camera, dx, dy, height);
      drag.x = x;
      drag.y = y;
      this.callbacks.onCamera(next, true);
    });
    const end = (/** @type {PointerEvent} */ e) => {
      const drag = this.drag;
      if (!drag || e.pointerId !== drag.id) return;
      this.drag = null;
      pane.classList.remove("tv-dragging");
      if (pane.hasPointerCapture(e.pointerId)) pane.releasePointerCapture(e.pointerId);
      this.callbacks.onCamera(this.callbacks.camera(), false);
    };
    pane.addEventListener("pointerup", end);
    pane.addEventListener("pointercancel", end);
    pane.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        const pixels = e.deltaMode === 1 ? e.deltaY * 33 : e.deltaMode === 2 ? e.deltaY * 400 : e.deltaY;
        this.callbacks.onCamera(wheelZoom(this.callbacks.camera(), pixels), true);
        clearTimeout(this.wheelTimer);
        this.wheelTimer = setTimeout(() => this.callbacks.onCamera(this.callbacks.camera(), false), WHEEL_SETTLE_MS);
      },
      { passive: false },
    );
  }

  /** @param {PointerEvent} e */
  local(e) {
    const r = this.pane.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  destroy() {
    this.observer.disconnect();
    clearTimeout(this.resizeTimer);
    clearTimeout(this.wheelTimer);
  }
}
