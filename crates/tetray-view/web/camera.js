// @ts-check
// Camera math for the mouse, as vtkCamera and vtkInteractorStyleTrackballCamera do it (the engine's
// camera follows vtkCamera too: crates/tetray/src/camera.rs). Pure functions: each takes a camera JSON
// object ({position, focal_point, view_up, projection, view_angle | parallel_scale}) and returns a new
// one. Mouse deltas are in CSS pixels with y pointing down, as the browser gives them; VTK's display y
// points up, so vertical deltas change sign where VTK's formulas are quoted.

/** @typedef {import("./protocol.js").CameraState} CameraState */
/** @typedef {[number, number, number]} Vec3 */

/** VTK's MotionFactor of the trackball style. */
const MOTION_FACTOR = 10;
/** The view angle a perspective camera gets when none is remembered (vtkCamera's default). */
export const DEFAULT_VIEW_ANGLE = 30;

/** @param {number[]} a @param {number[]} b @returns {Vec3} */
export function vadd(a, b) {
  return [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
}
/** @param {number[]} a @param {number[]} b @returns {Vec3} */
export function vsub(a, b) {
  return [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
}
/** @param {number[]} a @param {number} s @returns {Vec3} */
export function vscale(a, s) {
  return [a[0] * s, a[1] * s, a[2] * s];
}
/** @param {number[]} a @param {number[]} b */
export function vdot(a, b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
/** @param {number[]} a @param {number[]} b @returns {Vec3} */
export function vcross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
/** @param {number[]} a */
export function vlength(a) {
  return Math.sqrt(vdot(a, a));
}
/** @param {number[]} a @returns {Vec3} */
export function vnormalize(a) {
  const n = vlength(a);
  return n > 0 ? vscale(a, 1 / n) : [a[0], a[1], a[2]];
}

/**
 * Rotates `v` about the unit axis `k` by `degrees`, right-handed (Rodrigues; vtkTransform::RotateWXYZ).
 * @param {number[]} v @param {number[]} k @param {number} degrees @returns {Vec3}
 */
export function rotateAbout(v, k, degrees) {
  const a = (degrees * Math.PI) / 180;
  const c = Math.cos(a);
  const s = Math.sin(a);
  const kxv = vcross(k, v);
  const kdv = vdot(k, v);
  const at = (/** @type {number} */ i) => v[i] * c + kxv[i] * s + k[i] * kdv * (1 - c);
  return [at(0), at(1), at(2)];
}

/**
 * The orthonormal view basis, as the engine's `Camera::basis`: `right = forward x view_up`,
 * `up = right x forward`. Screen x grows along `right`, screen y (down) along `-up`.
 * @param {CameraState} camera
 * @returns {{right: Vec3, up: Vec3, forward: Vec3}}
 */
export function basis(camera) {
  const forward = vnormalize(vsub(camera.focal_point, camera.position));
  const right = vnormalize(vcross(forward, camera.view_up));
  const up = vcross(right, forward);
  return { right, up, forward };
}

/** @param {CameraState} camera */
export function distance(camera) {
  return vlength(vsub(camera.position, camera.focal_point));
}

/**
 * A copy of `camera` with the given fields replaced; vectors are copied so results never share arrays.
 * @param {CameraState} camera @param {Partial<CameraState>} changes @returns {CameraState}
 */
function withChanges(camera, changes) {
  const out = { ...camera, ...changes };
  out.position = [...out.position];
  out.focal_point = [...out.focal_point];
  out.view_up = [...out.view_up];
  return out;
}

/**
 * vtkCamera::Azimuth: rotates the position about the view-up vector through the focal point.
 * @param {CameraState} camera @param {number} degrees @returns {CameraState}
 */
export function azimuth(camera, degrees) {
  const axis = vnormalize(camera.view_up);
  const offset = rotateAbout(vsub(camera.position, camera.focal_point), axis, degrees);
  return withChanges(camera, { position: vadd(camera.focal_point, offset) });
}

/**
 * vtkCamera::Elevation: rotates the position about the negative right axis through the focal point;
 * view-up is left as it was (call `orthogonalizeViewUp` after, as the trackball style does).
 * @param {CameraState} camera @param {number} degrees @returns {CameraState}
 */
export function elevation(camera, degrees) {
  const axis = vscale(basis(camera).right, -1);
  const offset = rotateAbout(vsub(camera.position, camera.focal_point), axis, degrees);
  return withChanges(camera, { position: vadd(camera.focal_point, offset) });
}

/**
 * vtkCamera::Roll: rotates view-up about the direction of projection.
 * @param {CameraState} camera @param {number} degrees @returns {CameraState}
 */
export function roll(camera, degrees) {
  const { forward } = basis(camera);
  return withChanges(camera, { view_up: rotateAbout(camera.view_up, forward, degrees) });
}

/**
 * vtkCamera::OrthogonalizeViewUp: view-up becomes the unit vector orthogonal to the view direction in
 * the plane of the old view-up.
 * @param {CameraState} camera @returns {CameraState}
 */
export function orthogonalizeViewUp(camera) {
  return withChanges(camera, { view_up: basis(camera).up });
}

/**
 * vtkCamera::Dolly for a perspective camera (the position moves toward the focal point, to
 * distance / factor), and the trackball style's parallel-scale zoom for an orthographic one.
 * @param {CameraState} camera @param {number} factor  > 1 moves closer @returns {CameraState}
 */
export function dolly(camera, factor) {
  if (!(factor > 0) || !Number.isFinite(factor)) return withChanges(camera, {});
  if (camera.projection === "orthographic") {
    return withChanges(camera, { parallel_scale: /** @type {number} */ (camera.parallel_scale) / factor });
  }
  const { forward } = basis(camera);
  const d = distance(camera) / factor;
  return withChanges(camera, { position: vsub(camera.focal_point, vscale(forward, d)) });
}

/**
 * Height in world units of the view at the focal point (what one image height spans there).
 * @param {CameraState} camera
 */
export function viewHeightAtFocalPoint(camera) {
  if (camera.projection === "orthographic") return 2 * /** @type {number} */ (camera.parallel_scale);
  const half = ((camera.view_angle ?? DEFAULT_VIEW_ANGLE) * Math.PI) / 360;
  return 2 * distance(camera) * Math.tan(half);
}

/**
 * Left drag (vtkInteractorStyleTrackballCamera::Rotate): a horizontal move turns the camera about
 * view-up (azimuth), a vertical one about the right axis (elevation), 200 degrees per view width or
 * height (delta_azimuth = -20 / width times MotionFactor 10), then view-up is orthogonalised.
 * The scene follows the mouse.
 * @param {CameraState} camera
 * @param {number} dx  CSS pixels, right positive
 * @param {number} dy  CSS pixels, down positive
 * @param {number} width  of the view, CSS pixels
 * @param {number} height
 * @returns {CameraState}
 */
export function rotateDrag(camera, dx, dy, width, height) {
  const rxf = ((-20 / width) * dx) * MOTION_FACTOR;
  // VTK's dy is upward: dy_vtk = -dy, and delta_elevation = -20 / height.
  const ryf = ((-20 / height) * -dy) * MOTION_FACTOR;
  return orthogonalizeViewUp(elevation(azimuth(camera, rxf), ryf));
}

/**
 * Shift + left drag (ParaView's vtkPVTrackballRoll): rolls by the angle that the mouse sweeps about the
 * centre of the view.
 * @param {CameraState} camera
 * @param {number} x0 @param {number} y0  previous mouse position, CSS pixels from the view's top left
 * @param {number} x1 @param {number} y1  new position
 * @param {number} width @param {number} height
 * @returns {CameraState}
 */
export function rollDrag(camera, x0, y0, x1, y1, width, height) {
  // Vectors from the centre with y up, as VTK's display coordinates.
  const ax = x0 - width / 2;
  const ay = height / 2 - y0;
  const bx = x1 - width / 2;
  const by = height / 2 - y1;
  if ((ax === 0 && ay === 0) || (bx === 0 && by === 0)) return withChanges(camera, {});
  const degrees = (Math.atan2(ax * by - ay * bx, ax * bx + ay * by) * 180) / Math.PI;
  return roll(camera, degrees);
}

/**
 * Right drag or ctrl + left drag (vtkInteractorStyleTrackballCamera::Dolly): upward motion zooms in by
 * 1.1^(MotionFactor * dy / (height / 2)).
 * @param {CameraState} camera
 * @param {number} dy  CSS pixels, down positive
 * @param {number} height
 * @returns {CameraState}
 */
export function dollyDrag(camera, dy, height) {
  const dyf = (MOTION_FACTOR * -dy) / (height / 2);
  return dolly(camera, Math.pow(1.1, dyf));
}

/**
 * The mouse wheel (vtkInteractorStyleTrackballCamera::OnMouseWheelForward): one notch (deltaY of 100
 * pixels) dollies by 1.1^(MotionFactor * 0.2); forward (deltaY < 0) zooms in.
 * @param {CameraState} camera
 * @param {number} deltaY  WheelEvent.deltaY in pixels
 * @returns {CameraState}
 */
export function wheelZoom(camera, deltaY) {
  const notches = Math.max(-10, Math.min(10, -deltaY / 100));
  return dolly(camera, Math.pow(1.1, MOTION_FACTOR * 0.2 * notches));
}

/**
 * Middle drag or shift + right drag (vtkInteractorStyleTrackballCamera::Pan): moves the focal point
 * and the position together so that the point under the mouse at the focal depth follows the mouse.
 * @param {CameraState} camera
 * @param {number} dx @param {number} dy  CSS pixels, y down
 * @param {number} height  of the view, CSS pixels
 * @returns {CameraState}
 */
export function panDrag(camera, dx, dy, height) {
  const { right, up } = basis(camera);
  const perPixel = viewHeightAtFocalPoint(camera) / height;
  const motion = vadd(vscale(right, -dx * perPixel), vscale(up, dy * perPixel));
  return withChanges(camera, {
    position: vadd(camera.position, motion),
    focal_point: vadd(camera.focal_point, motion),
  });
}

/**
 * Switches to parallel projection keeping what is seen at the focal point:
 * parallel_scale = distance * tan(view_angle / 2). The view angle is dropped from the camera JSON (the
 * engine accepts only the projection's own parameter); keep it elsewhere to come back.
 * @param {CameraState} camera @returns {CameraState}
 */
export function toOrthographic(camera) {
  if (camera.projection === "orthographic") return withChanges(camera, {});
  const out = withChanges(camera, { projection: "orthographic", parallel_scale: viewHeightAtFocalPoint(camera) / 2 });
  delete out.view_angle;
  return out;
}

/**
 * Switches to perspective with `viewAngle`, moving the position along the view direction so that the
 * focal plane shows what the parallel view showed (distance = parallel_scale / tan(view_angle / 2)).
 * @param {CameraState} camera @param {number} [viewAngle] degrees @returns {CameraState}
 */
export function toPerspective(camera, viewAngle = DEFAULT_VIEW_ANGLE) {
  if (camera.projection !== "orthographic") return withChanges(camera, {});
  const { forward } = basis(camera);
  const d = /** @type {number} */ (camera.parallel_scale) / Math.tan((viewAngle * Math.PI) / 360);
  const out = withChanges(camera, {
    projection: "perspective",
    view_angle: viewAngle,
    position: vsub(camera.focal_point, vscale(forward, d)),
  });
  delete out.parallel_scale;
  return out;
}

/**
 * The world axes as seen by the camera, for the orientation triad: each axis's screen direction
 * (x right, y down, unit length when the axis lies in the image plane) and its depth toward the
 * viewer (positive points at the viewer), farthest first so that near axes are drawn over far ones.
 * @param {CameraState} camera
 * @returns {{name: string, axis: number, x: number, y: number, depth: number}[]}
 */
export function axisTriad(camera) {
  const { right, up, forward } = basis(camera);
  const axes = ["X", "Y", "Z"].map((name, axis) => {
    const e = [0, 0, 0];
    e[axis] = 1;
    return { name, axis, x: vdot(e, right), y: -vdot(e, up), depth: -vdot(e, forward) };
  });
  return axes.sort((a, b) => a.depth - b.depth);
}

/**
 * Whether a camera JSON object is usable (finite vectors, distinct position and focal point, view-up
 * not along the view direction, a valid projection parameter), as the engine's `Camera::look_at` asks.
 * @param {any} camera
 * @returns {boolean}
 */
export function isValidCamera(camera) {
  if (!camera || typeof camera !== "object") return false;
  const vectors = [camera.position, camera.focal_point, camera.view_up];
  if (!vectors.every((v) => Array.isArray(v) && v.length === 3 && v.every(Number.isFinite))) return false;
  const forward = vsub(camera.focal_point, camera.position);
  if (vdot(forward, forward) === 0) return false;
  const r = vcross(forward, camera.view_up);
  if (vdot(r, r) <= 1e-24 * vdot(forward, forward) * vdot(camera.view_up, camera.view_up)) return false;
  if (camera.projection === "orthographic") return camera.parallel_scale > 0 && Number.isFinite(camera.parallel_scale);
  const angle = camera.view_angle ?? DEFAULT_VIEW_ANGLE;
  return camera.projection === "perspective" && angle > 0 && angle < 180;
}
