// @ts-check
// The wire protocol of `tetray view` as the page sees it (the crate doc of tetray-view, src/lib.rs: "Binary frames" and "Messages"):
// the types of the state and of the messages, decoding of binary frames, the rule for which frame to
// draw, and request/reply matching by `id`. No DOM here, so node's test runner loads it as it is.

/**
 * How the page talks to the server: a WebSocket on the standalone page, the widget's comm in Jupyter.
 * Text messages are JSON objects; binary messages are frames (`[u32 LE N][N bytes JSON header][payload]`).
 * @typedef {object} Transport
 * @property {(message: object) => void} send  sends one JSON text message
 * @property {(callback: (message: any) => void) => void} onText  registers the handler of parsed text messages
 * @property {(callback: (data: ArrayBuffer) => void) => void} onBinary  registers the handler of binary frames
 * @property {(callback: (status: ConnectionStatus, detail?: string) => void) => void} [onStatus]
 *   registers the handler of connection changes (a transport without it is taken as always open)
 * @property {() => void} [close]  closes the connection (the viewer calls it from `destroy`)
 */

/** @typedef {"connecting" | "open" | "closed"} ConnectionStatus */

/**
 * @typedef {object} CameraState
 * @property {number[]} position
 * @property {number[]} focal_point
 * @property {number[]} view_up
 * @property {"perspective" | "orthographic"} projection
 * @property {number} [view_angle]  full vertical angle in degrees (perspective)
 * @property {number} [parallel_scale]  half the image height in world units (orthographic)
 */

/**
 * tetray's transfer-function JSON: `color` ([u, r, g, b] nodes) or `colormap` (a built-in name),
 * `opacity` ([u, o] nodes, extinction per unit distance), `range` (null: the field's range), `log`.
 * @typedef {object} TransferState
 * @property {number[][]} [color]
 * @property {string} [colormap]
 * @property {number[][]} [opacity]
 * @property {number[] | null} [range]
 * @property {boolean} [log]
 * @property {string} [description]
 */

/**
 * The view state (`tetray::state::ViewState` as JSON). Every key but `tetray_state` and `camera` is
 * optional; `ui` is the page's own and the engine ignores it.
 * @typedef {object} ViewState
 * @property {number} tetray_state
 * @property {string | null} [field]
 * @property {number[]} [size]
 * @property {CameraState} camera
 * @property {TransferState} [transfer]
 * @property {number | null} [unit_distance]
 * @property {"exact" | "bunyk" | "mip"} [integrator]
 * @property {number | null} [early_termination]
 * @property {{value: number, color: number[], opacity: number}[]} [isosurfaces]
 * @property {boolean} [shade]
 * @property {"smooth" | "flat"} [normals]
 * @property {{point: number[], normal: number[]}[]} [clip_planes]
 * @property {number[] | "transparent"} [background]
 * @property {boolean} [colorbar]
 * @property {boolean} [outline]
 * @property {Record<string, any>} [ui]
 */

/**
 * @typedef {object} FieldMeta
 * @property {string} name
 * @property {"point" | "cell"} association
 * @property {number[] | null} range
 * @property {boolean} [constant]
 */

/**
 * GET /api/meta, also `hello.meta`.
 * @typedef {object} MeshMeta
 * @property {string} name
 * @property {number} points
 * @property {number} tets
 * @property {{min: number[], max: number[]}} bounds
 * @property {FieldMeta[]} fields
 * @property {string | null} [default_field]
 * @property {string[]} colormaps
 * @property {number[] | null} [times]
 */

/**
 * The JSON header of a binary frame.
 * @typedef {object} FrameHeader
 * @property {"frame" | "screenshot"} kind
 * @property {number} seq
 * @property {number} state_seq
 * @property {number | string} [id]
 * @property {number} [stride]
 * @property {boolean} [final]
 * @property {"coarse" | "refining" | "exact"} [quality]
 * @property {"jpeg" | "png" | "rgba32f"} format
 * @property {number} width
 * @property {number} height
 * @property {number} [image_width]
 * @property {number} [image_height]
 * @property {number} [render_ms]
 * @property {number} [latency_ms]
 * @property {Record<string, any>} [stats]
 */

/** @typedef {{header: FrameHeader, payload: Uint8Array}} Frame */

/** The MIME type of each image payload format that a browser decodes. */
export const PAYLOAD_MIME = Object.freeze({ jpeg: "image/jpeg", png: "image/png" });

/**
 * The bytes of a binary message as an ArrayBuffer of exactly those bytes. Jupyter hands buffers as
 * DataViews (or typed arrays) that may be windows into a larger buffer.
 * @param {ArrayBuffer | ArrayBufferView} data
 * @returns {ArrayBuffer}
 */
export function toArrayBuffer(data) {
  if (data instanceof ArrayBuffer) return data;
  if (ArrayBuffer.isView(data)) {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    return bytes.slice().buffer;
  }
  throw new TypeError("a binary message must be an ArrayBuffer or an ArrayBuffer view");
}

/**
 * Splits a binary message into its JSON header and its payload (a view, not a copy).
 * Throws an Error that says what is wrong with a malformed message.
 * @param {ArrayBuffer | ArrayBufferView} data
 * @returns {Frame}
 */
export function parseFrame(data) {
  const buffer = toArrayBuffer(data);
  if (buffer.byteLength < 4) {
    throw new Error(`binary frame of ${buffer.byteLength} bytes is shorter than its 4-byte header length`);
  }
  const headerLength = new DataView(buffer).getUint32(0, true);
  if (headerLength > buffer.byteLength - 4) {
    throw new Error(`binary frame header length ${headerLength} exceeds the ${buffer.byteLength - 4} bytes after it`);
  }
  const text = new TextDecoder("utf-8", { fatal: true }).decode(new Uint8Array(buffer, 4, headerLength));
  /** @type {any} */
  let header;
  try {
    header = JSON.parse(text);
  } catch (e) {
    throw new Error(`binary frame header is not JSON: ${/** @type {Error} */ (e).message}`);
  }
  if (header === null || typeof header !== "object" || Array.isArray(header)) {
    throw new Error("binary frame header is not a JSON object");
  }
  for (const key of ["seq", "width", "height"]) {
    if (typeof header[key] !== "number") throw new Error(`binary frame header has no number "${key}"`);
  }
  const payload = new Uint8Array(buffer, 4 + headerLength);
  return { header: /** @type {FrameHeader} */ (header), payload };
}

/**
 * Builds a binary message (the inverse of `parseFrame`); the tests and mock servers use it.
 * @param {object} header
 * @param {Uint8Array} payload
 * @returns {ArrayBuffer}
 */
export function encodeFrame(header, payload) {
  const json = new TextEncoder().encode(JSON.stringify(header));
  const out = new Uint8Array(4 + json.length + payload.length);
  new DataView(out.buffer).setUint32(0, json.length, true);
  out.set(json, 4);
  out.set(payload, 4 + json.length);
  return out.buffer;
}

/**
 * Whether a decoded frame replaces the one on screen (the crate doc, "Scheduling"): frames of a newer
 * state always do; within one state a later frame does, except that nothing but a final frame
 * replaces a final frame. Decoding is asynchronous, so this is asked after decoding, when frames may
 * finish out of order.
 * @param {FrameHeader | null} drawn  the header of the frame on screen
 * @param {FrameHeader} candidate
 * @returns {boolean}
 */
export function shouldDraw(drawn, candidate) {
  if (candidate.kind !== undefined && candidate.kind !== "frame") return false;
  if (!drawn) return true;
  if (candidate.state_seq > drawn.state_seq) return true;
  if (candidate.state_seq < drawn.state_seq) return false;
  if (candidate.seq <= drawn.seq) return false;
  return !(drawn.final && !candidate.final);
}

/**
 * Matches replies to requests by `id`: `request` sends a message with a fresh id and returns a
 * promise of the reply; `dispatch` settles it (an `error` reply rejects it).
 */
export class Requests {
  /** @param {(message: object) => void} send */
  constructor(send) {
    this.send = send;
    this.nextId = 1;
    /** @type {Map<number, {resolve: (m: any) => void, reject: (e: Error) => void, type: string}>} */
    this.pending = new Map();
  }

  /**
   * @param {string} type
   * @param {object} [fields]
   * @returns {Promise<any>}
   */
  request(type, fields = {}) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject, type });
      this.send({ type, id, ...fields });
    });
  }

  /**
   * Settles the request that `message` answers. Returns false when it answers none.
   * @param {any} message  a text message or a frame header (screenshots answer by `id`)
   * @returns {boolean}
   */
  dispatch(message) {
    if (!message || typeof message.id !== "number") return false;
    const entry = this.pending.get(message.id);
    if (!entry) return false;
    this.pending.delete(message.id);
    if (message.type === "error") entry.reject(new Error(String(message.message)));
    else entry.resolve(message);
    return true;
  }

  /**
   * Rejects every pending request (the connection closed).
   * @param {string} reason
   */
  failAll(reason) {
    for (const entry of this.pending.values()) entry.reject(new Error(reason));
    this.pending.clear();
  }
}

/**
 * A deep copy of JSON data (states are plain JSON).
 * @template T
 * @param {T} value
 * @returns {T}
 */
export function cloneJson(value) {
  return JSON.parse(JSON.stringify(value));
}
