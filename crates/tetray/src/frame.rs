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
    /// Runs Prep II for one view.
    pub fn new(mesh: &'a Mesh, topology: &'a Topology, camera: &Camera, size: ImageSize) -> Frame<'a> {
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
        }
        frame.build_entry_lists();
        frame
    }

    /// The ray through the centre of pixel `(px, py)` (row 0 at the top).
    #[inline]
    pub fn ray(&self, px: u32, py: u32) -> AnyRay {
        self.ray_at(px as f64 + 0.5, py as f64 + 0.5)
    }

    /// The ray through the continuous image point `(x, y)` in pixels from the top-left corner.
    #[inline]
    pub fn ray_at(&self, px: f64, py: f64) -> AnyRay {
        let x = (px - 0.5 * self.size.width as f64) * self.pixel_size;
        let y = (0.5 * self.size.height as f64 - py) * self.pixel_size;
        match self.camera.projection {
            Projection::Perspective { .. } => {
                AnyRay::Perspective(PerspectiveRay::new(x, y).with_point_bound(self.point_bound))
            }
            Projection::Orthographic { .. } => AnyRay::Ortho(OrthoRay { x, y }),
        }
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

    fn build_entry_lists(&mut self) {
        let bfaces = self.topology.boundary_faces();
        let listed: Vec<bool> = bfaces.par_iter().map(|bf| self.faces_camera(bf.cell, bf.face as usize)).collect();
        self.visible_boundary_faces = listed.iter().filter(|&&l| l).count();
        let (w, h) = (self.size.width as usize, self.size.height as usize);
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
                for py in y0..y1 {
                    for px in x0..x1 {
                        let t = match self.ray(px as u32, py as u32) {
                            AnyRay::Ortho(r) => self.entry_distance(&r, v, &mut counts),
                            AnyRay::Perspective(r) => self.entry_distance(&r, v, &mut counts),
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
        let mut offsets = vec![0u32; w * h + 1];
        for &(p, _, _) in &hits {
            offsets[p as usize + 1] += 1;
        }
        for i in 0..w * h {
            offsets[i + 1] += offsets[i];
        }
        self.entries = hits.into_iter().map(|(_, t, f)| Entry { t, boundary_face: f }).collect();
        self.entry_offsets = offsets;
        self.listed = listed;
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
