// @ts-check
// The viewer's style sheet, as a string so that the notebook widget needs no second file: the viewer
// puts it in a <style> element inside its own root. Dark, neutral greys that leave the colours to the
// rendering; every selector is under .tetray-viewer so that the page around it is left alone.

export const css = `
.tetray-viewer {
  --tv-bg: #0b0c0f;
  --tv-panel: #14161b;
  --tv-panel-2: #1b1e25;
  --tv-border: #2a2e37;
  --tv-text: #d9dde5;
  --tv-dim: #8b93a3;
  --tv-accent: #5aa9ff;
  --tv-warn: #ffb347;
  --tv-error: #ff6b6b;
  box-sizing: border-box;
  display: flex;
  width: 100%;
  height: 100%;
  min-height: 320px;
  background: var(--tv-bg);
  color: var(--tv-text);
  font: 12px/1.4 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif;
  position: relative;
  overflow: hidden;
  color-scheme: dark;
}
.tetray-viewer *, .tetray-viewer *::before, .tetray-viewer *::after { box-sizing: border-box; }
.tetray-viewer .tv-main { flex: 1 1 auto; display: flex; flex-direction: column; min-width: 0; position: relative; }
.tetray-viewer .tv-pane {
  flex: 1 1 auto; position: relative; overflow: hidden; min-height: 0;
  background: #000; outline: none; touch-action: none; cursor: grab; user-select: none;
}
.tetray-viewer .tv-pane.tv-dragging { cursor: grabbing; }
.tetray-viewer .tv-image { position: absolute; left: 0; top: 0; display: block; image-rendering: auto; }
.tetray-viewer .tv-overlay { position: absolute; inset: 0; width: 100%; height: 100%; pointer-events: none; }
.tetray-viewer .tv-placeholder {
  position: absolute; inset: 0; display: flex; align-items: center; justify-content: center;
  color: var(--tv-dim); font-size: 14px; pointer-events: none;
}
.tetray-viewer .tv-placeholder[hidden] { display: none; }
.tetray-viewer .tv-toolbar {
  position: absolute; left: 8px; top: 8px; display: flex; gap: 2px; flex-wrap: wrap;
  background: rgba(20,22,27,0.72); border: 1px solid var(--tv-border); border-radius: 6px; padding: 2px;
  backdrop-filter: blur(4px);
}
.tetray-viewer .tv-toolbar button { min-width: 28px; padding: 3px 6px; border-color: transparent; background: transparent; }
.tetray-viewer .tv-toolbar button:hover { background: var(--tv-panel-2); }
.tetray-viewer .tv-toolbar .tv-toggle.tv-on { background: var(--tv-accent); color: #06101c; }
.tetray-viewer .tv-status {
  flex: 0 0 auto; display: flex; align-items: center; gap: 14px; padding: 4px 10px;
  background: var(--tv-panel); border-top: 1px solid var(--tv-border); color: var(--tv-dim); white-space: nowrap; overflow: hidden;
}
.tetray-viewer .tv-connection { display: inline-flex; align-items: center; gap: 6px; }
.tetray-viewer .tv-dot { width: 8px; height: 8px; border-radius: 50%; background: var(--tv-warn); display: inline-block; }
.tetray-viewer .tv-dot[data-status="open"] { background: #4cd37a; }
.tetray-viewer .tv-dot[data-status="closed"] { background: var(--tv-error); }
.tetray-viewer .tv-quality { padding: 0 7px; border-radius: 9px; font-weight: 600; color: #0b0c0f; background: var(--tv-warn); }
.tetray-viewer .tv-quality[hidden] { display: none; }
.tetray-viewer .tv-quality[data-quality="coarse"] { background: #e08a4a; }
.tetray-viewer .tv-quality[data-quality="refining"] { background: #e0c64a; }
.tetray-viewer .tv-quality[data-quality="exact"] { background: #4cd37a; }
.tetray-viewer .tv-side {
  flex: 0 0 360px; width: 360px; overflow-y: auto; background: var(--tv-panel);
  border-left: 1px solid var(--tv-border); padding: 0 0 24px 0;
}
.tetray-viewer.tv-waiting .tv-side { opacity: 0.5; pointer-events: none; }
.tetray-viewer .tv-title { padding: 10px 12px 8px; border-bottom: 1px solid var(--tv-border); }
.tetray-viewer .tv-title strong { font-size: 13px; color: #fff; display: block; overflow: hidden; text-overflow: ellipsis; white-space: nowrap; }
.tetray-viewer .tv-title .tv-note { display: block; }
.tetray-viewer .tv-section { border-bottom: 1px solid var(--tv-border); padding: 0 12px; }
.tetray-viewer .tv-section[hidden] { display: none; }
.tetray-viewer .tv-section > summary {
  cursor: pointer; padding: 8px 0; font-weight: 600; color: #eef1f6; list-style: none; user-select: none;
}
.tetray-viewer .tv-section > summary::-webkit-details-marker { display: none; }
.tetray-viewer .tv-section > summary::before { content: "▸"; display: inline-block; width: 14px; color: var(--tv-dim); }
.tetray-viewer .tv-section[open] > summary::before { content: "▾"; }
.tetray-viewer .tv-section[open] { padding-bottom: 10px; }
.tetray-viewer .tv-row { display: flex; align-items: center; gap: 6px; margin: 4px 0; min-height: 24px; }
.tetray-viewer .tv-row > .tv-label { flex: 0 0 84px; color: var(--tv-dim); }
.tetray-viewer .tv-row > .tv-num { min-width: 0; flex: 0 1 84px; }
.tetray-viewer .tv-label { color: var(--tv-dim); }
.tetray-viewer .tv-note { color: var(--tv-dim); font-size: 11px; }
.tetray-viewer .tv-mono { font-variant-numeric: tabular-nums; font-family: ui-monospace, "SF Mono", Menlo, Consolas, monospace; font-size: 11px; }
.tetray-viewer .tv-dash { color: var(--tv-dim); }
.tetray-viewer .tv-inline { display: flex; align-items: center; gap: 10px; flex-wrap: wrap; margin: 4px 0; }
.tetray-viewer .tv-inline label, .tetray-viewer .tv-row label { display: inline-flex; align-items: center; gap: 3px; }
.tetray-viewer .tv-buttons { display: flex; gap: 4px; flex-wrap: wrap; align-items: center; margin: 6px 0; }
.tetray-viewer button, .tetray-viewer select, .tetray-viewer input {
  font: inherit; color: var(--tv-text); background: var(--tv-panel-2); border: 1px solid var(--tv-border);
  border-radius: 4px; padding: 3px 7px; min-height: 24px;
}
.tetray-viewer button { cursor: pointer; }
.tetray-viewer button:hover:not(:disabled) { border-color: #4a5160; background: #232733; }
.tetray-viewer button:disabled { opacity: 0.5; cursor: default; }
.tetray-viewer input:focus, .tetray-viewer select:focus, .tetray-viewer button:focus-visible { outline: 1px solid var(--tv-accent); outline-offset: 0; }
.tetray-viewer input[type="checkbox"] { min-height: 0; accent-color: var(--tv-accent); margin: 0 2px 0 0; }
.tetray-viewer input[type="color"] { width: 34px; padding: 1px 2px; cursor: pointer; }
.tetray-viewer input[type="range"] { padding: 0; accent-color: var(--tv-accent); background: transparent; border: none; }
.tetray-viewer .tv-num { width: 84px; }
.tetray-viewer .tv-short { width: 58px; }
.tetray-viewer .tv-wide { flex: 1 1 auto; min-width: 0; }
.tetray-viewer .tv-slider { flex: 1 1 auto; min-width: 60px; }
.tetray-viewer .tv-icon { min-width: 24px; padding: 2px 5px; }
.tetray-viewer .tv-list { display: flex; flex-direction: column; gap: 4px; }
.tetray-viewer .tv-list-row { display: flex; align-items: center; gap: 4px; }
.tetray-viewer .tv-list-row .tv-label { flex: 0 0 auto; min-width: 26px; }
.tetray-viewer .tv-tf { margin: 4px 0 0; }
.tetray-viewer .tv-tf-plot { display: block; width: 100%; height: 150px; cursor: crosshair; outline: none; border-radius: 4px; }
.tetray-viewer .tv-tf-strip { display: block; width: 100%; height: 28px; cursor: pointer; outline: none; }
.tetray-viewer .tv-tf-plot:focus, .tetray-viewer .tv-tf-strip:focus { box-shadow: 0 0 0 1px rgba(90,169,255,0.5); }
.tetray-viewer .tv-tf-scale { display: flex; justify-content: space-between; padding: 0 8px; color: var(--tv-dim); font-size: 11px; font-variant-numeric: tabular-nums; }
.tetray-viewer .tv-readout { color: var(--tv-dim); font-size: 11px; min-height: 16px; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; font-variant-numeric: tabular-nums; }
.tetray-viewer .tv-hidden-color { position: absolute; width: 1px; height: 1px; opacity: 0; pointer-events: none; padding: 0; border: 0; min-height: 0; }
.tetray-viewer select[hidden] { display: none; }
.tetray-viewer .tv-stats { width: 100%; border-collapse: collapse; margin-top: 4px; font-variant-numeric: tabular-nums; }
.tetray-viewer .tv-stats th { text-align: left; font-weight: normal; color: var(--tv-dim); padding: 1px 8px 1px 0; }
.tetray-viewer .tv-stats td { text-align: right; padding: 1px 0; }
.tetray-viewer .tv-stats tr + tr th, .tetray-viewer .tv-stats tr + tr td { border-top: 1px solid #1f232b; }
.tetray-viewer .tv-toasts {
  position: absolute; left: 50%; bottom: 40px; transform: translateX(-50%); display: flex; flex-direction: column;
  gap: 6px; align-items: center; z-index: 10; pointer-events: none; max-width: 80%;
}
.tetray-viewer .tv-toast {
  pointer-events: auto; cursor: pointer; padding: 7px 12px; border-radius: 6px; background: #2a1416; color: #ffd9d9;
  border: 1px solid #7a2a30; box-shadow: 0 4px 16px rgba(0,0,0,0.5); white-space: pre-wrap; word-break: break-word;
}
.tetray-viewer .tv-toast-info { background: #14202a; color: #d9ecff; border-color: #2a4d7a; }
`;
