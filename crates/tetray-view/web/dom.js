// @ts-check
// Building and reading page elements: a hyperscript element builder, files in and out.

/**
 * Creates an element: `el("button", {class: "x", onclick: f}, "text", child)`. Keys starting with
 * "on" add event listeners; `class`, `text`, `html`-free; `style` takes an object; other keys become
 * properties when the element has one (value, checked, disabled, type) and attributes otherwise.
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {Record<string, any>} [attrs]
 * @param {...(Node | string | null | undefined | false)} children
 * @returns {HTMLElementTagNameMap[K]}
 */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      node.className = String(value);
    } else if (key === "style" && typeof value === "object") {
      Object.assign(node.style, value);
    } else if (key in node && key !== "list" && key !== "form") {
      /** @type {any} */ (node)[key] = value;
    } else {
      node.setAttribute(key, value === true ? "" : String(value));
    }
  }
  for (const child of children) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child);
  }
  return node;
}

/**
 * A labelled row: `<label class="row"><span>text</span>control...</label>`.
 * @param {string} text @param {...(Node | string | null)} controls
 */
export function row(text, ...controls) {
  return el("label", { class: "tv-row" }, el("span", { class: "tv-label" }, text), ...controls);
}

/**
 * A collapsible panel section.
 * @param {string} title @param {boolean} open @param {...(Node | null)} children
 * @returns {HTMLDetailsElement}
 */
export function section(title, open, ...children) {
  return el("details", { class: "tv-section", open }, el("summary", {}, title), ...children);
}

/**
 * Offers `blob` as a download named `name`.
 * @param {Blob} blob @param {string} name
 */
export function download(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = el("a", { href: url, download: name, style: { display: "none" } });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

/**
 * The text of a user-chosen file.
 * @param {File} file @returns {Promise<string>}
 */
export function readFileText(file) {
  return new Promise((resolve, reject) => {
    const reader = new FileReader();
    reader.onload = () => resolve(String(reader.result));
    reader.onerror = () => reject(reader.error ?? new Error(`cannot read ${file.name}`));
    reader.readAsText(file);
  });
}

/**
 * Asks the user for a file (a hidden file input) and resolves with it, or null when cancelled
 * where the browser reports cancel.
 * @param {string} accept @returns {Promise<File | null>}
 */
export function chooseFile(accept) {
  return new Promise((resolve) => {
    const input = el("input", { type: "file", accept, style: { display: "none" } });
    input.addEventListener("change", () => {
      resolve(input.files && input.files[0] ? input.files[0] : null);
      input.remove();
    });
    input.addEventListener("cancel", () => {
      resolve(null);
      input.remove();
    });
    document.body.append(input);
    input.click();
  });
}

/**
 * The value of a number input, or `fallback` when it is empty or not a finite number.
 * @param {HTMLInputElement} input @param {number | null} fallback
 */
export function numberValue(input, fallback) {
  const v = input.valueAsNumber;
  return Number.isFinite(v) ? v : fallback;
}

/**
 * Sets an input's value unless the user is typing in it.
 * @param {HTMLInputElement | HTMLSelectElement} input @param {string} value
 */
export function setValueQuietly(input, value) {
  if (input.ownerDocument.activeElement === input) return;
  if (input.value !== value) input.value = value;
}

/**
 * Resizes a canvas's backing store to its CSS box times devicePixelRatio and returns the 2D context
 * scaled to CSS pixels (for the widgets' plots; the image canvas is sized by the state instead).
 * @param {HTMLCanvasElement} canvas
 * @returns {{ctx: CanvasRenderingContext2D, width: number, height: number}}
 */
export function fitCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const width = Math.max(1, canvas.clientWidth);
  const height = Math.max(1, canvas.clientHeight);
  const w = Math.round(width * dpr);
  const h = Math.round(height * dpr);
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  const ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext("2d"));
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return { ctx, width, height };
}
