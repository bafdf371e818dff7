// @ts-check
// The orientation triad: the world X, Y and Z axes as the camera sees them, drawn small in the bottom
// left corner of the image's overlay (as ParaView's orientation axes), red, green, blue.

import { axisTriad } from "./camera.js";

/** @typedef {import("./protocol.js").CameraState} CameraState */

const AXIS_COLORS = ["#ff5a5a", "#5ad15a", "#5a9bff"];

/**
 * Draws the triad with its origin `size` CSS pixels from the bottom-left corner.
 * @param {CanvasRenderingContext2D} ctx  scaled to CSS pixels
 * @param {number} height  of the overlay, CSS pixels
 * @param {CameraState} camera
 * @param {number} [size]  axis length in CSS pixels
 */
export function drawAxes(ctx, height, camera, size = 34) {
  const ox = size + 14;
  const oy = height - size - 14;
  ctx.save();
  ctx.lineCap = "round";
  ctx.font = "bold 11px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  for (const a of axisTriad(camera)) {
    const ex = ox + a.x * size;
    const ey = oy + a.y * size;
    // Axes pointing away from the viewer are dimmed.
    ctx.globalAlpha = a.depth < -0.05 ? 0.55 : 1;
    ctx.strokeStyle = AXIS_COLORS[a.axis];
    ctx.lineWidth = 2.5;
    ctx.beginPath();
    ctx.moveTo(ox, oy);
    ctx.lineTo(ex, ey);
    ctx.stroke();
    const lx = ox + a.x * (size + 9);
    const ly = oy + a.y * (size + 9);
    ctx.fillStyle = AXIS_COLORS[a.axis];
    ctx.shadowColor = "rgba(0,0,0,0.9)";
    ctx.shadowBlur = 3;
    ctx.fillText(a.name, lx, ly);
    ctx.shadowBlur = 0;
  }
  ctx.restore();
}
