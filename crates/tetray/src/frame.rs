//! Prep II (paper sections 2.2 and 2.3), once per frame: points to view space, then for every pixel the
//! depth-ordered list of boundary faces through which its ray enters the mesh.
//!
//! The paper rotates the scene so rays run along z; we do the same (translating the eye to the origin for
//! perspective), so that the edge tests of [`crate::predicates`] are cheap and exact. Each point is
//! transformed once per frame and every test reads the same rounded coordinates, which is what makes the
//! boundary lists and the walk agree with each other.
//!
//! A boundary face enters the pixel lists when it faces the camera: the eye and the face's own cell lie on
//! opposite sides of its plane (exact `orient3d`). Faces of flat (zero-volume) boundary cells, flat in the
//! input coordinates or after the view transform, have no inside and are listed whatever their side; the
//! walk consumes each listed face at most once.

use crate::camera::{dot, sub, Camera, Projection};
use crate::mesh::Mesh;
use crate::predicates::{barycentric, crosses, OrthoRay, PerspectiveRay, PredicateCounts, Side, ViewRay};
use crate::topology::{Topology, FACE_VERTICES};
use rayon::prelude::*;

/// Image size in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

/// One boundary face on a pixel's list: where the ray enters, and through which face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub t: f64,
    pub boundary_face: u32,
}

/// A ray of either projection, for code that does not care which.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyRay {
    Ortho(OrthoRay),
    Perspective(PerspectiveRay),
}

/// The per-frame state of the renderer: view-space points and the pixels' entry lists.
pub struct Frame<'a> {
    pub mesh: &'a Mesh,
    pub topology: &'a Topology,
    pub camera: Camera,
    pub size: ImageSize,
    /// Points in view space (x right, y up, z along the view direction; eye at the origin).
    pub view_points: Vec<[f64; 3]>,
    /// Size of a pixel on the plane z = 1 (perspective) or in world units (orthographic).
    pixel_size: f64,
    /// The largest magnitude of any view-space coordinate: bounds the fast edge filter's error.
    point_bound: f64,
    /// `entries[entry_offsets[p]..entry_offsets[p + 1]]` is pixel `p`'s list, sorted by `t`.
    entry_offsets: Vec<u32>,
    entries: Vec<Entry>,
    /// Boundary faces that may appear on entry lists (front-facing or flat).
    listed: Vec<bool>,
    pub visible_boundary_faces: usize,
    /// The cells containing the eye (several when it lies on a shared face, edge or vertex), when a
    /// perspective camera is inside the mesh.
    eye_cells: Vec<u32>,
}

/// The three view-space vertices of face `face` of `cell`, with their vertex ids, in face winding order.
#[inline]
pub(crate) fn face_vertices(mesh: &Mesh, cell: u32, face: usize) -> [u32; 3] {
    let tet = mesh.tets()[cell as usize];
    FACE_VERTICES[face].map(|l| tet[l])
}

/// The side of edge `ids[i] -> ids[j]`, computed with the lower vertex id first (rule 1 of
/// [`crate::predicates`]).
#[inline]
pub(crate) fn edge_side<R: ViewRay>(
    ray: &R,
    points: &[[f64; 3]],
    a: u32,
    b: u32,
    counts: &mut PredicateCounts,
) -> Side {
    // Branch-free: which end is lower is data-dependent and would be mispredicted half the time.
    let swap = a > b;
    let (lo, hi) = (a.min(b), a.max(b));
    let s = ray.side(points[lo as usize], points[hi as usize], counts);
    let flip = 1 - 2 * swap as i8;
    Side { value: s.value * flip as f64, sign: s.sign * flip }
}

/// Sides of the three edges of a triangle, in winding order: (v0 v1, v1 v2, v2 v0).
#[inline]
pub(crate) fn triangle_sides<R: ViewRay>(
    ray: &R,
    points: &[[f64; 3]],
    v: [u32; 3],
    counts: &mut PredicateCounts,
) -> [Side; 3] {
    [
        edge_side(ray, points, v[0], v[1], counts),
        edge_side(ray, points, v[1], v[2], counts),
        edge_side(ray, points, v[2], v[0], counts),
    ]
}

/// Where the ray crosses a triangle it crosses: distance and barycentric weights. A crossing that is only
/// symbolic (the ray lies in the triangle's plane) reports `None`.
#[inline]
pub(crate) fn crossing<R: ViewRay>(ray: &R, points: &[[f64; 3]], v: [u32; 3], s: [Side; 3]) -> Option<(f64, [f64; 3])> {
    let w = barycentric(s[0], s[1], s[2])?;
    // The crossing lies on the ray, so its view depth alone gives its distance.
    let z = w[0] * points[v[0] as usize][2] + w[1] * points[v[1] as usize][2] + w[2] * points[v[2] as usize][2];
    Some((ray.distance_at_depth(z), w))
}

impl<'a> Frame<'a> {
    /// Runs Prep II for one view. Panics when the memory for its entry offsets is not there (a frame of
    /// 32768² needs 4.3 GB of them); [`Frame::try_new`] returns that as an error.
    pub fn new(mesh: &'a Mesh, topology: &'a Topology, camera: &Camera, size: ImageSize) -> Frame<'a> {
        Frame::try_new(mesh, topology, camera, size).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`Frame::new`], with an allocation failure of the per-pixel arrays as an error.
    pub fn try_new(
        mesh: &'a Mesh,
        topology: &'a Topology,
        camera: &Camera,
        size: ImageSize,
    ) -> Result<Frame<'a>, crate::memory::OutOfMemory> {
        let [right, up, forward] = camera.basis();
        let eye = camera.position;
        let view_points: Vec<[f64; 3]> = mesh
            .points()
            .par_iter()
            .map(|&p| {
                let d = sub(p, eye);
                [dot(d, right), dot(d, up), dot(d, forward)]
            })
            .collect();
        let pixel_size = match camera.projection {
            Projection::Perspective { view_angle_deg } => {
                2.0 * (0.5 * view_angle_deg).to_radians().tan() / size.height as f64
            }
            Projection::Orthographic { parallel_scale } => 2.0 * parallel_scale / size.height as f64,
        };
        let point_bound =
            view_points.par_iter().map(|p| p[0].abs().max(p[1].abs()).max(p[2].abs())).reduce(|| 0.0, f64::max);
        let mut frame = Frame {
            mesh,
            topology,
            camera: *camera,
            size,
            point_bound,
            view_points,
            pixel_size,
            entry_offsets: Vec::new(),
            entries: Vec::new(),
            listed: Vec::new(),
            visible_boundary_faces: 0,
            eye_cells: Vec::new(),
        };
        if let Projection::Perspective { .. } = camera.projection {
            frame.eye_cells = frame.locate_origin();
            // Where pieces overlap the eye can be inside several: each piece's cells together, so that a
            // ray leaves every one of them ([`Frame::eye_cells`]).
            if topology.pieces_may_overlap() {
                frame.eye_cells.sort_by_key(|&c| (topology.piece_of(c), c));
            }
        }
        frame.build_entry_lists()?;
        Ok(frame)
    }

    /// The ray through the centre of pixel `(px, py)` (row 0 at the top).
    #[inline]
    pub fn ray(&self, px: u32, py: u32) -> AnyRay {
        self.ray_at(px as f64 + 0.5, py as f64 + 0.5)
    }

    /// The ray through the continuous image point `(x, y)` in pixels from the top-left corner.
    #[inline]
    pub fn ray_at(&self, px: f64, py: f64) -> AnyRay {
        let (x, y) = self.ray_xy(px, py);
        match self.camera.projection {
            Projection::Perspective { .. } => {
                AnyRay::Perspective(PerspectiveRay::new(x, y).with_point_bound(self.point_bound))
            }
            Projection::Orthographic { .. } => AnyRay::Ortho(OrthoRay { x, y }),
        }
    }

    /// The view-plane coordinates of the ray through the image point `(px, py)`.
    #[inline]
    fn ray_xy(&self, px: f64, py: f64) -> (f64, f64) {
        ((px - 0.5 * self.size.width as f64) * self.pixel_size, (0.5 * self.size.height as f64 - py) * self.pixel_size)
    }

    /// Pixel `p`'s entry list (row-major pixel index), sorted by distance.
    #[inline]
    pub fn entries(&self, pixel: usize) -> &[Entry] {
        &self.entries[self.entry_offsets[pixel] as usize..self.entry_offsets[pixel + 1] as usize]
    }

    /// Whether boundary face `f` can appear on entry lists (so a walk that leaves through it consumes it).
    #[inline]
    pub fn is_listed(&self, boundary_face: u32) -> bool {
        self.listed[boundary_face as usize]
    }

    /// The cells whose closure contains the eye of a perspective camera inside the mesh, in cell order:
    /// one when the eye is inside a cell, all those around it when it lies on a face, edge or vertex.
    #[inline]
    pub fn eye_cells(&self) -> &[u32] {
        &self.eye_cells
    }

    /// The non-flat cells whose closure contains the view-space origin, by exact orientation tests.
    fn locate_origin(&self) -> Vec<u32> {
        let pts = &self.view_points;
        let coord = |p: [f64; 3]| robust::Coord3D { x: p[0], y: p[1], z: p[2] };
        (0..self.mesh.tets().len() as u32)
            .into_par_iter()
            .filter(|&c| {
                let tet = self.mesh.tets()[c as usize];
                let p = tet.map(|v| pts[v as usize]);
                if (0..3).any(|k| p.iter().all(|q| q[k] > 0.0) || p.iter().all(|q| q[k] < 0.0)) {
                    return false;
                }
                let o = robust::orient3d(coord(p[0]), coord(p[1]), coord(p[2]), coord(p[3]));
                if o == 0.0 {
                    return false;
                }
                (0..4).all(|i| {
                    let mut q = p;
                    q[i] = [0.0; 3];
                    let s = robust::orient3d(coord(q[0]), coord(q[1]), coord(q[2]), coord(q[3]));
                    s == 0.0 || (s > 0.0) == (o > 0.0)
                })
            })
            .collect()
    }

    /// The entry list of an arbitrary ray, by testing every listed boundary face (linear in their number:
    /// meant for the few extra rays of supersampling, not for whole images).
    pub fn entries_for_ray(&self, ray: &AnyRay) -> Vec<Entry> {
        let bfaces = self.topology.boundary_faces();
        let mut counts = PredicateCounts::default();
        let mut out: Vec<Entry> = (0..bfaces.len())
            .filter(|&f| self.listed[f])
            .filter_map(|f| {
                let v = face_vertices(self.mesh, bfaces[f].cell, bfaces[f].face as usize);
                let t = match ray {
                    AnyRay::Ortho(r) => self.entry_distance(r, v, &mut counts),
                    AnyRay::Perspective(r) => self.entry_distance(r, v, &mut counts),
                }?;
                Some(Entry { t, boundary_face: f as u32 })
            })
            .collect();
        out.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.boundary_face.cmp(&b.boundary_face)));
        out
    }

    /// Total number of (pixel, face) entries.
    pub fn entry_count(&self) -> usize {
        self.entries.len()
    }

    /// Bytes held by this frame's arrays.
    pub fn memory_bytes(&self) -> usize {
        self.view_points.len() * 24
            + self.entry_offsets.len() * 4
            + self.entries.len() * std::mem::size_of::<Entry>()
            + self.listed.len()
    }

    /// Continuous pixel coordinates of a view-space point, or `None` when it is not in front of the eye.
    fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let (x, y) = match self.camera.projection {
            Projection::Perspective { .. } => {
                if p[2] <= 0.0 {
                    return None;
                }
                (p[0] / p[2], p[1] / p[2])
            }
            Projection::Orthographic { .. } => (p[0], p[1]),
        };
        Some([
            x / self.pixel_size + 0.5 * self.size.width as f64 - 0.5,
            0.5 * self.size.height as f64 - 0.5 - y / self.pixel_size,
        ])
    }

    /// Whether the boundary face is listed: it faces the eye, or its cell is flat.
    fn faces_camera(&self, cell: u32, face: usize) -> bool {
        let pts = &self.view_points;
        let tet = self.mesh.tets()[cell as usize];
        let [a, b, c] = FACE_VERTICES[face].map(|l| pts[tet[l] as usize]);
        let d = pts[tet[face] as usize];
        let coord = |p: [f64; 3]| robust::Coord3D { x: p[0], y: p[1], z: p[2] };
        // Flatness is decided on the input coordinates: a cell that is flat in the world is rotated into a
        // sliver of arbitrary orientation, whose inside says nothing about the face's side.
        let world = |l: usize| coord(self.mesh.points()[tet[l] as usize]);
        let [wa, wb, wc] = FACE_VERTICES[face].map(world);
        let cell_side = robust::orient3d(coord(a), coord(b), coord(c), coord(d));
        if cell_side == 0.0 || robust::orient3d(wa, wb, wc, world(face)) == 0.0 {
            return true;
        }
        let eye_side = match self.camera.projection {
            Projection::Perspective { .. } => robust::orient3d(coord(a), coord(b), coord(c), coord([0.0; 3])),
            // The eye at z = -infinity: orient3d(a, b, c, p) tends to the sign of the projected area.
            Projection::Orthographic { .. } => robust::orient2d(
                robust::Coord { x: a[0], y: a[1] },
                robust::Coord { x: b[0], y: b[1] },
                robust::Coord { x: c[0], y: c[1] },
            ),
        };
        eye_side != 0.0 && (eye_side > 0.0) != (cell_side > 0.0)
    }

    fn build_entry_lists(&mut self) -> Result<(), crate::memory::OutOfMemory> {
        let bfaces = self.topology.boundary_faces();
        let listed: Vec<bool> = bfaces.par_iter().map(|bf| self.faces_camera(bf.cell, bf.face as usize)).collect();
        self.visible_boundary_faces = listed.iter().filter(|&&l| l).count();
        let (w, h) = (self.size.width as usize, self.size.height as usize);
        // The largest |x| and |y| of any pixel ray, which bounds the raster test's rounding.
        let ray_bound = {
            let (x, y) = self.ray_xy(0.0, 0.0);
            x.abs().max(y.abs())
        };
        let mut hits: Vec<(u32, f64, u32)> = (0..bfaces.len())
            .into_par_iter()
            .filter(|&f| listed[f])
            .flat_map_iter(|f| {
                let bf = bfaces[f];
                let v = face_vertices(self.mesh, bf.cell, bf.face as usize);
                let corners = v.map(|id| self.project(self.view_points[id as usize]));
                let (mut x0, mut x1, mut y0, mut y1) = (0usize, w, 0usize, h);
                if corners.iter().all(Option::is_some) {
                    let c = corners.map(|c| c.unwrap());
                    let lo = |k: usize| c.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
                    let hi = |k: usize| c.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
                    // One pixel of margin: the exact test below decides, this only bounds the search.
                    x0 = (lo(0).floor() - 1.0).clamp(0.0, w as f64) as usize;
                    x1 = (hi(0).ceil() + 2.0).clamp(0.0, w as f64) as usize;
                    y0 = (lo(1).floor() - 1.0).clamp(0.0, h as f64) as usize;
                    y1 = (hi(1).ceil() + 2.0).clamp(0.0, h as f64) as usize;
                }
                let mut out = Vec::new();
                let mut counts = PredicateCounts::default();
                let raster = FaceRaster::new(self, v, ray_bound);
                for py in y0..y1 {
                    for px in x0..x1 {
                        let (x, y) = self.ray_xy(px as f64 + 0.5, py as f64 + 0.5);
                        let t = match raster.entry(x, y) {
                            RasterTest::Missed => None,
                            RasterTest::Entered(t) => Some(t),
                            RasterTest::Unsure => match self.ray(px as u32, py as u32) {
                                AnyRay::Ortho(r) => self.entry_distance(&r, v, &mut counts),
                                AnyRay::Perspective(r) => self.entry_distance(&r, v, &mut counts),
                            },
                        };
                        if let Some(t) = t {
                            out.push(((py * w + px) as u32, t, f as u32));
                        }
                    }
                }
                out.into_iter()
            })
            .collect();
        hits.par_sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut offsets: Vec<u32> = crate::memory::try_zeroed("the entry offsets", w * h + 1)?;
        for &(p, _, _) in &hits {
            offsets[p as usize + 1] += 1;
        }
        for i in 0..w * h {
            offsets[i + 1] += offsets[i];
        }
        self.entries = hits.into_iter().map(|(_, t, f)| Entry { t, boundary_face: f }).collect();
        self.entry_offsets = offsets;
        self.listed = listed;
        Ok(())
    }

    /// Distance at which `ray` enters through triangle `v`, if it crosses it in front of its start. A
    /// symbolic crossing (ray in the face's plane) is placed at the nearest of its vertices.
    fn entry_distance<R: ViewRay>(&self, ray: &R, v: [u32; 3], counts: &mut PredicateCounts) -> Option<f64> {
        let s = triangle_sides(ray, &self.view_points, v, counts);
        if !crosses(s[0], s[1], s[2]) {
            return None;
        }
        let t = match crossing(ray, &self.view_points, v, s) {
            Some((t, _)) => t,
            None => v
                .iter()
                .map(|&id| ray.distance_at_depth(self.view_points[id as usize][2]))
                .fold(f64::INFINITY, f64::min),
        };
        let [a, b, c] = v.map(|id| self.view_points[id as usize]);
        // Ahead of the eye by the exact test; a crossing a rounding error behind it counts as at the eye.
        ray.ahead(a, b, c, s[0].sign).then_some(t.max(ray.start()))
    }
}

/// What the raster test says about a pixel's ray and a face.
enum RasterTest {
    /// Certainly not crossed (two edge sides of opposite certain signs).
    Missed,
    /// Certainly crossed, ahead of the ray's start, at this distance.
    Entered(f64),
    /// The fast test cannot tell: use the exact one.
    Unsure,
}

/// A listed boundary face prepared for Prep II's scan over its pixels: each edge's side as a linear
/// function `n · (x, y, 1)` of the ray's view-plane coordinates, with a bound on its rounding error that
/// certifies its sign. Certified signs are the exact ones, so the lists agree with the walk's exact
/// tests; pixels the bound cannot settle (rays through or next to an edge or vertex) take the exact test.
struct FaceRaster {
    n: [[f64; 3]; 3],
    bound: [f64; 3],
    depth: [f64; 3],
    perspective: bool,
    /// Whether a crossing is ahead of the eye, by the sign of the crossed sides (perspective only).
    ahead_positive: Option<bool>,
}

impl FaceRaster {
    /// `ray_bound` is at least `|x|` and `|y|` of every ray tested.
    fn new(frame: &Frame<'_>, v: [u32; 3], ray_bound: f64) -> FaceRaster {
        let p = v.map(|id| frame.view_points[id as usize]);
        let perspective = matches!(frame.camera.projection, Projection::Perspective { .. });
        let d = ray_bound.max(1.0);
        // Rounding error of each coefficient and of the sum, against the products' magnitudes:
        // γ2 + γ3 + γ2 γ3 < 5.01 u, rounded up to 6 u; plus a margin below which products may be subnormal.
        const REL: f64 = 6.0 * f64::EPSILON * 0.5;
        let mut n = [[0.0; 3]; 3];
        let mut bound = [0.0; 3];
        for k in 0..3 {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            let magnitude = if perspective {
                // det[a, b, d] = d · (a × b)
                n[k] = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
                d * ((a[1] * b[2]).abs() + (a[2] * b[1]).abs() + (a[2] * b[0]).abs() + (a[0] * b[2]).abs())
                    + (a[0] * b[1]).abs()
                    + (a[1] * b[0]).abs()
            } else {
                // orient2d(a, b, q) = (a.x b.y - a.y b.x) + q.x (a.y - b.y) + q.y (b.x - a.x)
                n[k] = [a[1] - b[1], b[0] - a[0], a[0] * b[1] - a[1] * b[0]];
                d * ((a[1] - b[1]).abs() + (b[0] - a[0]).abs()) + (a[0] * b[1]).abs() + (a[1] * b[0]).abs()
            };
            let b = REL * magnitude * (1.0 + 4.0 * f64::EPSILON);
            bound[k] = if b.is_finite() { b.max(1e-290) } else { f64::INFINITY };
        }
        let ahead_positive = perspective.then(|| {
            let coord = |q: [f64; 3]| robust::Coord3D { x: q[0], y: q[1], z: q[2] };
            let plane = robust::orient3d(coord(p[0]), coord(p[1]), coord(p[2]), coord([0.0; 3]));
            // A plane through the eye is never ahead: no sign of the sides matches.
            (plane != 0.0).then_some(plane > 0.0)
        });
        let ahead_positive = match ahead_positive {
            Some(Some(positive)) => Some(positive),
            Some(None) => None,
            None => Some(true),
        };
        FaceRaster { n, bound, depth: p.map(|q| q[2]), perspective, ahead_positive }
    }

    #[inline]
    fn entry(&self, x: f64, y: f64) -> RasterTest {
        let s = [0, 1, 2].map(|k| self.n[k][0] * x + self.n[k][1] * y + self.n[k][2]);
        let pos = [0, 1, 2].map(|k| s[k] > self.bound[k]);
        let neg = [0, 1, 2].map(|k| s[k] < -self.bound[k]);
        if pos.iter().any(|&p| p) && neg.iter().any(|&n| n) {
            return RasterTest::Missed;
        }
        let positive = pos.iter().all(|&p| p);
        if !positive && !neg.iter().all(|&n| n) {
            return RasterTest::Unsure;
        }
        let Some(ahead_positive) = self.ahead_positive else { return RasterTest::Unsure };
        if self.perspective && ahead_positive != positive {
            return RasterTest::Missed;
        }
        // Barycentric weights: each vertex's is the side of the edge opposite it.
        let sum = s[0] + s[1] + s[2];
        let z = (s[1] * self.depth[0] + s[2] * self.depth[1] + s[0] * self.depth[2]) / sum;
        let t = if self.perspective { z * (x * x + y * y + 1.0).sqrt() } else { z };
        // Ahead of the eye by the exact test; a crossing a rounding error behind it counts as at the eye.
        RasterTest::Entered(if self.perspective { t.max(0.0) } else { t })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Orbit;
    use crate::structured::structured_tets;

    /// The fast raster test of Prep II must list exactly the faces the exact test lists, at the same
    /// distances up to rounding, including for rays through vertices and along edges.
    #[test]
    fn entry_lists_match_the_exact_test_for_every_pixel() {
        let dims = [6usize, 5, 4];
        let mut points = Vec::new();
        for k in 0..=dims[2] {
            for j in 0..=dims[1] {
                for i in 0..=dims[0] {
                    points.push([i as f64, j as f64, k as f64]);
                }
            }
        }
        let mesh = Mesh::new(points, structured_tets(dims, |_, _, _| true)).unwrap();
        let topology = Topology::build(&mesh).unwrap();
        let cameras = [
            // Orthographic, pixel centres exactly on the grid's vertex columns and edges.
            Camera::look_at(
                [2.5, 2.5, 10.0],
                [2.5, 2.5, 0.0],
                [0.0, 1.0, 0.0],
                Projection::Orthographic { parallel_scale: 8.0 },
            )
            .unwrap(),
            // Perspective, the centre ray along a vertex column (odd image size).
            Camera::look_at(
                [2.0, 2.0, 10.0],
                [2.0, 2.0, 0.0],
                [0.0, 1.0, 0.0],
                Projection::Perspective { view_angle_deg: 40.0 },
            )
            .unwrap(),
            Camera::orbit(&mesh.bounds(), &Orbit::default()).unwrap(),
            Camera::orbit(&mesh.bounds(), &Orbit { orthographic: true, ..Orbit::default() }).unwrap(),
        ];
        let size = ImageSize { width: 15, height: 15 };
        let ortho_size = ImageSize { width: 16, height: 16 };
        let mut listed_total = 0;
        for (c, camera) in cameras.iter().enumerate() {
            let size = if c == 0 { ortho_size } else { size };
            let frame = Frame::new(&mesh, &topology, camera, size);
            for py in 0..size.height {
                for px in 0..size.width {
                    let pixel = (py * size.width + px) as usize;
                    let fast = frame.entries(pixel);
                    let exact = frame.entries_for_ray(&frame.ray(px, py));
                    let faces = |e: &[Entry]| {
                        let mut f: Vec<u32> = e.iter().map(|e| e.boundary_face).collect();
                        f.sort_unstable();
                        f
                    };
                    assert_eq!(faces(fast), faces(&exact), "camera {c}, pixel ({px}, {py})");
                    for e in fast {
                        let t = exact.iter().find(|x| x.boundary_face == e.boundary_face).unwrap().t;
                        assert!((e.t - t).abs() <= 1e-12 * (1.0 + t.abs()), "camera {c}, pixel ({px}, {py})");
                    }
                    listed_total += fast.len();
                }
            }
        }
        assert!(listed_total > 400, "only {listed_total} entries");
    }
}
