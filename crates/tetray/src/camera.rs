//! Cameras: where the eye is, where it looks, and how pixels become rays.
//!
//! Placement follows VTK's `vtkCamera` so that views can be reproduced there: by default the camera looks
//! at the bounding-box centre from +z with +y up; azimuth turns it about the view-up axis, elevation about
//! the right axis, roll about the view direction, and zoom narrows the view (perspective) or the parallel
//! scale (orthographic). The distance is chosen so the bounding sphere fills the view at zoom 1.

use crate::mesh::Bounds;

/// How the view volume is shaped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Perspective with the given full vertical view angle in degrees (default 30).
    Perspective { view_angle_deg: f64 },
    /// Parallel rays; `parallel_scale` is half the image height in world units.
    Orthographic { parallel_scale: f64 },
}

/// A camera in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: [f64; 3],
    pub focal_point: [f64; 3],
    pub view_up: [f64; 3],
    pub projection: Projection,
}

/// An orbit placement about the bounding-box centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub roll_deg: f64,
    pub zoom: f64,
    pub orthographic: bool,
    pub view_angle_deg: f64,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit {
            azimuth_deg: 30.0,
            elevation_deg: 20.0,
            roll_deg: 0.0,
            zoom: 1.0,
            orthographic: false,
            view_angle_deg: 30.0,
        }
    }
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
pub(crate) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}
/// Rotates `v` about the unit axis `k` by `angle` radians (Rodrigues).
fn rotate(v: [f64; 3], k: [f64; 3], angle: f64) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    let kxv = cross(k, v);
    let kdv = dot(k, v);
    [0, 1, 2].map(|i| v[i] * c + kxv[i] * s + k[i] * kdv * (1.0 - c))
}

/// Why a camera cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("the camera position and focal point are the same point")]
    ZeroViewDirection,
    #[error("the view-up vector is zero or parallel to the view direction")]
    BadViewUp,
    #[error("view angle {0} degrees must be in (0, 180)")]
    BadViewAngle(f64),
    #[error("zoom {0} must be finite and > 0")]
    BadZoom(f64),
    #[error("camera {0} has a non-finite component")]
    NonFinite(&'static str),
    #[error("the camera's position and focal point (or its view-up) are too large to form a view basis")]
    TooLarge,
}

impl Camera {
    /// Places a camera on an orbit about the centre of `bounds`.
    pub fn orbit(bounds: &Bounds, orbit: &Orbit) -> Result<Camera, CameraError> {
        if !(orbit.zoom.is_finite() && orbit.zoom > 0.0) {
            return Err(CameraError::BadZoom(orbit.zoom));
        }
        if !(orbit.view_angle_deg > 0.0 && orbit.view_angle_deg < 180.0) {
            return Err(CameraError::BadViewAngle(orbit.view_angle_deg));
        }
        if ![orbit.azimuth_deg, orbit.elevation_deg, orbit.roll_deg].iter().all(|a| a.is_finite()) {
            return Err(CameraError::NonFinite("angle"));
        }
        let center = bounds.center();
        let radius = (0.5 * bounds.diagonal()).max(f64::MIN_POSITIVE);
        let half = (0.5 * orbit.view_angle_deg).to_radians();
        // Distance at which the bounding sphere just fits the vertical view angle.
        let distance = radius / half.sin();
        let mut dir = [0.0, 0.0, 1.0]; // focal point -> camera
        let mut up = [0.0, 1.0, 0.0];
        dir = rotate(dir, up, orbit.azimuth_deg.to_radians());
        let right = normalize(cross(up, dir));
        dir = rotate(dir, right, orbit.elevation_deg.to_radians());
        up = normalize(cross(dir, right));
        up = rotate(up, dir, -orbit.roll_deg.to_radians());
        let projection = if orbit.orthographic {
            Projection::Orthographic { parallel_scale: radius / orbit.zoom }
        } else {
            // VTK's Zoom narrows the view angle.
            let angle = 2.0 * (half.tan() / orbit.zoom).atan();
            Projection::Perspective { view_angle_deg: angle.to_degrees() }
        };
        let position = [0, 1, 2].map(|i| center[i] + distance * dir[i]);
        Camera::look_at(position, center, up, projection)
    }

    /// A camera at `position` looking at `focal_point`, with `view_up` projected to be orthogonal.
    pub fn look_at(
        position: [f64; 3],
        focal_point: [f64; 3],
        view_up: [f64; 3],
        projection: Projection,
    ) -> Result<Camera, CameraError> {
        for (name, v) in [("position", position), ("focal point", focal_point), ("view up", view_up)] {
            if v.iter().any(|c| !c.is_finite()) {
                return Err(CameraError::NonFinite(name));
            }
        }
        let forward = sub(focal_point, position);
        if dot(forward, forward) == 0.0 {
            return Err(CameraError::ZeroViewDirection);
        }
        // Finite coordinates can still be too far apart for the view basis (1e308 and -1e308).
        if !dot(forward, forward).is_finite() || !dot(view_up, view_up).is_finite() {
            return Err(CameraError::TooLarge);
        }
        let right = cross(forward, view_up);
        if dot(right, right) <= 1e-24 * dot(forward, forward) * dot(view_up, view_up) {
            return Err(CameraError::BadViewUp);
        }
        match projection {
            Projection::Perspective { view_angle_deg } if !(view_angle_deg > 0.0 && view_angle_deg < 180.0) => {
                return Err(CameraError::BadViewAngle(view_angle_deg))
            }
            Projection::Orthographic { parallel_scale } if !(parallel_scale.is_finite() && parallel_scale > 0.0) => {
                return Err(CameraError::BadZoom(parallel_scale))
            }
            _ => {}
        }
        Ok(Camera { position, focal_point, view_up, projection })
    }

    /// The orthonormal view basis (right, up, forward): view coordinates are
    /// `((p - position)·right, (p - position)·up, (p - position)·forward)`, so rays go along +z.
    pub fn basis(&self) -> [[f64; 3]; 3] {
        let forward = normalize(sub(self.focal_point, self.position));
        let right = normalize(cross(forward, self.view_up));
        let up = cross(right, forward);
        [right, up, forward]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_orbit_looks_at_the_centre_and_sees_the_whole_box() {
        let b = Bounds { min: [0.0, 0.0, 0.0], max: [2.0, 4.0, 6.0] };
        let cam = Camera::orbit(&b, &Orbit::default()).unwrap();
        assert_eq!(cam.focal_point, [1.0, 2.0, 3.0]);
        let d = sub(cam.position, cam.focal_point);
        let r = 0.5 * b.diagonal();
        assert!((dot(d, d).sqrt() - r / 15f64.to_radians().sin()).abs() < 1e-12);
        let [right, up, fwd] = cam.basis();
        assert!(dot(right, up).abs() < 1e-15 && dot(up, fwd).abs() < 1e-15 && dot(right, fwd).abs() < 1e-15);
    }

    #[test]
    fn zero_azimuth_and_elevation_is_vtks_default_view() {
        let b = Bounds { min: [-1.0; 3], max: [1.0; 3] };
        let o = Orbit { azimuth_deg: 0.0, elevation_deg: 0.0, ..Orbit::default() };
        let cam = Camera::orbit(&b, &o).unwrap();
        let [right, up, fwd] = cam.basis();
        assert!((fwd[2] + 1.0).abs() < 1e-15 && (up[1] - 1.0).abs() < 1e-15 && (right[0] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn bad_cameras_are_rejected() {
        let p = Projection::Perspective { view_angle_deg: 30.0 };
        assert_eq!(Camera::look_at([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0], p), Err(CameraError::ZeroViewDirection));
        assert_eq!(Camera::look_at([0.0; 3], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], p), Err(CameraError::BadViewUp));
        let b = Bounds { min: [0.0; 3], max: [1.0; 3] };
        assert!(Camera::orbit(&b, &Orbit { zoom: 0.0, ..Orbit::default() }).is_err());
        let far = Camera::look_at([1e308, 0.0, 0.0], [-1e308, 0.0, 0.0], [0.0, 1.0, 0.0], p);
        assert_eq!(far, Err(CameraError::TooLarge));
        assert!(Camera::look_at([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1e200, 1e200], p).is_err());
    }
}
