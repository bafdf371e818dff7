// Camera math: vtkCamera's rotations, the trackball drags, projection switching.
import { test } from "node:test";
import assert from "node:assert/strict";
import * as cam from "../camera.js";

/** @returns {import("../protocol.js").CameraState} */
function camera(extra = {}) {
  return { position: [1, 2, 13], focal_point: [1, 2, 3], view_up: [0, 1, 0], projection: "perspective", view_angle: 30, ...extra };
}

function close(a, b, tol = 1e-9, what = "") {
  if (Array.isArray(a)) {
    assert.equal(a.length, b.length, what);
    a.forEach((x, i) => close(x, b[i], tol, `${what}[${i}]`));
    return;
  }
  assert.ok(Math.abs(a - b) <= tol, `${what}: ${a} != ${b}`);
}

test("basis is the engine's: right = forward x up, up = right x forward", () => {
  const { right, up, forward } = cam.basis(camera());
  close(forward, [0, 0, -1]);
  close(right, [1, 0, 0]);
  close(up, [0, 1, 0]);
});

test("azimuth +90 moves the camera to its right, as vtkCamera::Azimuth", () => {
  const c = cam.azimuth(camera(), 90);
  close(c.position, [11, 2, 3]);
  close(c.focal_point, [1, 2, 3]);
});

test("elevation +90 moves the camera up over the focal point", () => {
  const c = cam.elevation(camera(), 90);
  close(c.position, [1, 12, 3]);
  close(c.view_up, [0, 1, 0], 0, "elevation leaves view-up to OrthogonalizeViewUp");
  close(cam.orthogonalizeViewUp(c).view_up, [0, 0, -1]);
});

test("roll +90 turns view-up about the direction of projection (VTK's sign)", () => {
  close(cam.roll(camera(), 90).view_up, [1, 0, 0]);
});

test("azimuth and elevation undo, keep the distance and the focal point", () => {
  let c = camera({ view_up: [0.2, 1, 0.1] });
  c = cam.orthogonalizeViewUp(c);
  const d0 = cam.distance(c);
  const back = cam.azimuth(cam.azimuth(c, 37), -37);
  close(back.position, c.position, 1e-12);
  const e = cam.elevation(cam.elevation(c, 25), -25);
  close(e.position, c.position, 1e-12);
  close(cam.distance(cam.azimuth(c, 123)), d0, 1e-12);
  close(cam.distance(cam.elevation(c, -71)), d0, 1e-12);
});

test("a full turn of azimuth returns to the start", () => {
  let c = camera();
  for (let i = 0; i < 36; i++) c = cam.azimuth(c, 10);
  close(c.position, camera().position, 1e-9);
});

test("rotateDrag: 200 degrees per view width, the scene follows the mouse, view-up stays orthonormal", () => {
  const c0 = camera();
  // Dragging right by 0.45 of the width turns by -90 degrees of azimuth: the camera goes to -x.
  const c = cam.rotateDrag(c0, 0.45 * 800, 0, 800, 600);
  close(c.position, [-9, 2, 3], 1e-9);
  // Dragging down (screen y grows) raises the camera: VTK's Elevation(+) for dy_vtk < 0.
  const d = cam.rotateDrag(c0, 0, 0.45 * 600, 800, 600);
  close(d.position, [1, 12, 3], 1e-9);
  for (const k of [c, d, cam.rotateDrag(c0, 123, -77, 800, 600)]) {
    const { up, forward } = cam.basis(k);
    close(cam.vdot(k.view_up, forward), 0, 1e-12, "view-up orthogonal");
    close(cam.vlength(k.view_up), 1, 1e-12, "view-up unit");
    close(k.view_up, up, 1e-12);
    close(cam.distance(k), 10, 1e-9);
  }
});

test("rotateDrag goes over the pole without flipping (view-up re-orthogonalised each step)", () => {
  let c = camera();
  for (let i = 0; i < 100; i++) c = cam.rotateDrag(c, 0, 5, 800, 600); // 100 * 5/600*200 = 166 degrees
  close(cam.distance(c), 10, 1e-9);
  assert.ok(c.view_up[1] < 0, "past the pole view-up points down: the view turned over smoothly");
  assert.ok(cam.isValidCamera(c));
});

test("rollDrag sweeps the angle about the view centre", () => {
  // From the right of the centre to above it: a quarter turn counter-clockwise on screen.
  const c = cam.rollDrag(camera(), 500, 300, 400, 200, 800, 600);
  close(c.view_up, cam.roll(camera(), 90).view_up, 1e-12);
  close(cam.rollDrag(camera(), 400, 300, 500, 300, 800, 600).view_up, [0, 1, 0], 0, "from the centre: nothing");
});

test("dolly moves toward the focal point; orthographic scales parallel_scale", () => {
  const c = cam.dolly(camera(), 2);
  close(c.position, [1, 2, 8]);
  close(cam.dollyDrag(camera(), -300, 600).position, cam.dolly(camera(), Math.pow(1.1, 10)).position, 1e-12);
  const o = cam.dolly(camera({ projection: "orthographic", parallel_scale: 4, view_angle: undefined }), 2);
  assert.equal(o.parallel_scale, 2);
  close(o.position, [1, 2, 13]);
  assert.ok(cam.distance(cam.wheelZoom(camera(), -100)) < 10, "wheel forward zooms in");
  close(cam.distance(cam.wheelZoom(camera(), 100)), 10 * Math.pow(1.1, 2), 1e-9);
});

test("pan moves position and focal point together by the view height per pixel", () => {
  const c0 = camera();
  const h = cam.viewHeightAtFocalPoint(c0);
  close(h, 20 * Math.tan(Math.PI / 12));
  const c = cam.panDrag(c0, 60, -30, 600);
  const per = h / 600;
  close(c.position, [1 - 60 * per, 2 - 30 * per, 13], 1e-12);
  close(cam.vsub(c.position, c.focal_point), cam.vsub(c0.position, c0.focal_point), 1e-12);
});

test("perspective -> orthographic keeps the view at the focal point, and comes back", () => {
  const c0 = cam.azimuth(camera({ view_angle: 40 }), 33);
  const o = cam.toOrthographic(c0);
  assert.equal(o.projection, "orthographic");
  assert.ok(!("view_angle" in o), "the engine takes only parallel_scale with orthographic");
  close(/** @type {number} */ (o.parallel_scale), 10 * Math.tan((20 * Math.PI) / 180), 1e-12);
  close(cam.viewHeightAtFocalPoint(o), cam.viewHeightAtFocalPoint(c0), 1e-12);
  const p = cam.toPerspective(o, 40);
  assert.ok(!("parallel_scale" in p));
  close(p.position, c0.position, 1e-9);
  assert.equal(p.view_angle, 40);
  // Coming back with another angle keeps the view height by moving the camera.
  const q = cam.toPerspective(o, 20);
  close(cam.viewHeightAtFocalPoint(q), cam.viewHeightAtFocalPoint(c0), 1e-12);
  close(cam.basis(q).forward, cam.basis(c0).forward, 1e-12);
});

test("operations never share arrays with their input", () => {
  const c0 = camera();
  const c = cam.panDrag(c0, 0, 0, 100);
  c.position[0] = 99;
  c.view_up[0] = 99;
  assert.equal(c0.position[0], 1);
  assert.equal(c0.view_up[0], 0);
});

test("axisTriad: the default view shows X right, Y up, Z at the viewer, farthest first", () => {
  const t = cam.axisTriad(camera());
  assert.deepEqual(t.map((a) => a.name).sort(), ["X", "Y", "Z"]);
  const by = Object.fromEntries(t.map((a) => [a.name, a]));
  close([by.X.x, by.X.y], [1, 0]);
  close([by.Y.x, by.Y.y], [0, -1]);
  close(by.Z.depth, 1);
  assert.equal(t[t.length - 1].name, "Z");
});

test("isValidCamera refuses what the engine refuses", () => {
  assert.ok(cam.isValidCamera(camera()));
  assert.ok(!cam.isValidCamera(camera({ position: [1, 2, 3] })), "position = focal point");
  assert.ok(!cam.isValidCamera(camera({ view_up: [0, 0, 1] })), "view-up along the view direction");
  assert.ok(!cam.isValidCamera(camera({ position: [NaN, 0, 0] })));
  assert.ok(!cam.isValidCamera(camera({ projection: "orthographic" })), "no parallel_scale");
  assert.ok(!cam.isValidCamera(camera({ view_angle: 180 })));
});
