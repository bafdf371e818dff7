// @ts-check
// The reference implementation of bundle.md's rule: joins the modules of bundle.list into the one
// ES module that the notebook widget loads. The Rust side (tetray-view's `assets`) implements the same
// rule; tests/bundle.test.js checks this one. Usage: node tools/bundle.mjs [OUT.js] (stdout without OUT).

import { readFileSync, writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

export const HEADER = "// tetray view: the notebook widget's module, joined from web/ by the rule of web/bundle.md. Do not edit.\n";
const EXPORT_PREFIXES = ["export function ", "export async function ", "export class ", "export const ", "export let "];

/**
 * The module names of a bundle.list text.
 * @param {string} text @returns {string[]}
 */
export function moduleList(text) {
  return text
    .split("\n")
    .map((l) => l.trim())
    .filter((l) => l !== "" && !l.startsWith("#"));
}

/**
 * The sibling module an import line names, or null when the line is not of the one accepted form
 * `import { a, b } from "./name.js";`.
 * @param {string} line @returns {string | null}
 */
export function importedModule(line) {
  const l = line.trimEnd();
  if (!l.startsWith("import { ") || !l.endsWith('.js";')) return null;
  const at = l.indexOf(' } from "./');
  if (at < 0) return null;
  const name = l.slice(at + ' } from "./'.length, l.length - 2);
  const names = l.slice("import { ".length, at);
  if (name.includes("/") || names.includes(" as ") || names.includes("{") || names.includes("}")) return null;
  return name;
}

/**
 * Joins the modules. `read(name)` returns a module's text. Throws on a line the rule does not accept.
 * @param {string[]} names  from bundle.list
 * @param {(name: string) => string} read
 * @returns {string}
 */
export function bundle(names, read) {
  const seen = new Set();
  let out = HEADER;
  names.forEach((name, index) => {
    const last = index === names.length - 1;
    const text = read(name).replace(/\r\n/g, "\n");
    const lines = text.split("\n");
    if (lines[lines.length - 1] === "") lines.pop();
    out += `// ---- ${name} ----\n`;
    lines.forEach((line, i) => {
      const where = `${name}:${i + 1}`;
      if (line.startsWith("import")) {
        const from = importedModule(line);
        if (from === null) throw new Error(`${where}: an import must be one line: import { a, b } from "./sibling.js";`);
        if (!seen.has(from)) throw new Error(`${where}: imports ${from}, which is not listed before ${name} in bundle.list`);
        return;
      }
      if (!last && line.startsWith("export")) {
        const prefix = EXPORT_PREFIXES.find((p) => line.startsWith(p));
        if (!prefix) throw new Error(`${where}: only the last module may have this export (others: export function|class|const|let)`);
        out += line.slice("export ".length) + "\n";
        return;
      }
      out += line + "\n";
    });
    seen.add(name);
  });
  return out;
}

/** The bundle of the web/ folder this file lives in. */
export function bundleWebFolder() {
  const web = join(dirname(fileURLToPath(import.meta.url)), "..");
  const names = moduleList(readFileSync(join(web, "bundle.list"), "utf8"));
  return bundle(names, (name) => readFileSync(join(web, name), "utf8"));
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  const text = bundleWebFolder();
  if (process.argv[2]) writeFileSync(process.argv[2], text);
  else process.stdout.write(text);
}
