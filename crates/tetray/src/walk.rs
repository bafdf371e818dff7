//! The ray walk (paper section 2.4): from each entry face, cell to cell through exit faces, re-entering
//! the mesh at the pixel's next listed boundary face.
//!
//! The walker hands out [`Segment`]s and knows nothing of colour. Exit-face selection uses only the edge
//! sides of [`crate::predicates`]: the entry face's three sides are known, the three edges from the cell's
//! fourth vertex are computed (the only new work per step), and exactly one of the three other faces has
//! three sides of one sign. Because the signs are exact and tie-free, the crossed cells and faces of a ray
//! form simple paths from one boundary face to another: a walk always ends, never skips a cell, and never
//! visits one twice.

use crate::camera::{cross, dot, sub};
use crate::frame::{crossing, edge_side, face_vertices, triangle_sides, AnyRay, Frame};
use crate::mesh::{Association, CellId};
use crate::predicates::{crosses, PredicateCounts, Side, ViewRay};
use crate::topology::{Across, FACE_VERTICES};

/// The part of a ray inside one cell. Distances are in world units from the ray's start (the eye for
/// perspective, the view plane for orthographic views); scalars are the field's values at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub t_in: f64,
    pub t_out: f64,
    pub s_in: f64,
    pub s_out: f64,
    pub cell: CellId,
}

/// The scalar the walk interpolates: per point (linear in each cell) or per cell (constant).
#[derive(Clone, Copy, Debug)]
pub enum Scalars<'a> {
    Point(&'a [f64]),
    Cell(&'a [f64]),
}

impl<'a> Scalars<'a> {
    pub fn from_field(field: &'a crate::mesh::Field) -> Self {
        match field.association {
            Association::Point => Scalars::Point(&field.values),
            Association::Cell => Scalars::Cell(&field.values),
        }
    }
}

/// What one ray's walk went through.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayReport {
    /// Cells walked (segments emitted, including zero-length ones).
    pub steps: u64,
    /// The walk entered the mesh at least once.
    pub active: bool,
    /// Edge tests that needed exact arithmetic or a tie rule.
    pub predicates: PredicateCounts,
    /// Crossings placed by the fallback rule (ray lying in a face's plane).
    pub planar_crossings: u32,
    /// The walk could not continue (a bug or an invalid topology; never expected).
    pub failed: bool,
}

/// Whether the consumer wants more of the ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// Walks the ray of pixel `pixel` (row-major) through the mesh, front to back, calling `emit` per segment.
pub fn walk_pixel(
    frame: &Frame<'_>,
    scalars: Scalars<'_>,
    pixel: usize,
    emit: impl FnMut(&Segment) -> Flow,
) -> RayReport {
    let w = frame.size.width as usize;
    let (px, py) = ((pixel % w) as u32, (pixel / w) as u32);
    match frame.ray(px, py) {
        AnyRay::Ortho(ray) => walk_ray(frame, scalars, &ray, pixel, emit),
        AnyRay::Perspective(ray) => walk_ray(frame, scalars, &ray, pixel, emit),
    }
}

#[inline]
fn interpolate(scalars: Scalars<'_>, cell: CellId, v: [u32; 3], w: Option<[f64; 3]>) -> f64 {
    match scalars {
        Scalars::Cell(values) => values[cell as usize],
        Scalars::Point(values) => {
            let w = w.unwrap_or([1.0 / 3.0; 3]);
            w[0] * values[v[0] as usize] + w[1] * values[v[1] as usize] + w[2] * values[v[2] as usize]
        }
    }
}

/// Walks one ray with the given pixel's entry list.
pub fn walk_ray<R: ViewRay>(
    frame: &Frame<'_>,
    scalars: Scalars<'_>,
    ray: &R,
    pixel: usize,
    emit: impl FnMut(&Segment) -> Flow,
) -> RayReport {
    walk_ray_entries(frame, scalars, ray, frame.entries(pixel), emit)
}

/// Walks one ray given its own entry list (sorted by distance), e.g. from [`Frame::entries_for_ray`] for a
/// ray that is not through a pixel centre.
pub fn walk_ray_entries<R: ViewRay>(
    frame: &Frame<'_>,
    scalars: Scalars<'_>,
    ray: &R,
    entries: &[crate::frame::Entry],
    mut emit: impl FnMut(&Segment) -> Flow,
) -> RayReport {
    let mesh = frame.mesh;
    let points = &frame.view_points;
    let mut report = RayReport::default();
    // Listed faces a walk has already left through; lists are short, so a small vector does.
    let mut consumed: Vec<u32> = Vec::new();
    let mut walker = Walker { frame, scalars, ray, emit: &mut emit, report: &mut report, consumed: &mut consumed };

    // A camera inside the mesh: the first path starts at the eye, in the cell the ray goes into from it.
    if !frame.eye_cells().is_empty() {
        match walker.leave_eye(frame.eye_cells()) {
            PathEnd::Boundary => {}
            PathEnd::Stopped => return report,
            PathEnd::Failed => {
                report.failed = true;
                return report;
            }
        }
    }
    for entry in entries {
        if walker.consumed.contains(&entry.boundary_face) {
            continue;
        }
        walker.report.active = true;
        let bf = frame.topology.boundary_faces()[entry.boundary_face as usize];
        let face = face_vertices(mesh, bf.cell, bf.face as usize);
        let sides = triangle_sides(ray, points, face, &mut walker.report.predicates);
        let w = crossing(ray, points, face, sides).map(|(_, w)| w);
        let s_in = interpolate(scalars, bf.cell, face, w);
        match walker.walk_path(bf.cell, face, sides, entry.t, s_in) {
            PathEnd::Boundary => {}
            PathEnd::Stopped => return report,
            PathEnd::Failed => {
                report.failed = true;
                return report;
            }
        }
    }
    report
}

/// How a path through the mesh ended.
enum PathEnd {
    /// It left through a boundary face.
    Boundary,
    /// The consumer asked to stop.
    Stopped,
    /// No exit face was found, or the path was longer than the mesh (never expected).
    Failed,
}

/// One ray's walk in progress.
struct Walker<'w, 'f, R, E> {
    frame: &'w Frame<'f>,
    scalars: Scalars<'w>,
    ray: &'w R,
    emit: &'w mut E,
    report: &'w mut RayReport,
    consumed: &'w mut Vec<u32>,
}

/// What follows a segment.
enum Next {
    Cell(CellId),
    End(PathEnd),
}

impl<R: ViewRay, E: FnMut(&Segment) -> Flow> Walker<'_, '_, R, E> {
    /// Walks from `cell`, entered through `face` (winding order, with its edge sides) at distance `t_in`
    /// where the scalar is `s_in`, until the ray leaves the mesh.
    fn walk_path(
        &mut self,
        mut cell: CellId,
        mut face: [u32; 3],
        mut sides: [Side; 3],
        mut t_in: f64,
        mut s_in: f64,
    ) -> PathEnd {
        let (mesh, points) = (self.frame.mesh, &self.frame.view_points);
        // Each cell is visited at most once per path (see the module doc); more steps mean a bug.
        for _ in 0..=mesh.tets().len() {
            let tet = mesh.tets()[cell as usize];
            let Some((exit_local, exit, exit_sides)) =
                exit_face(tet, face, sides, self.ray, points, &mut self.report.predicates)
            else {
                return PathEnd::Failed;
            };
            let (t_out, s_out) = self.exit_point(cell, exit, exit_sides, t_in, s_in);
            match self.step(cell, exit_local, t_in, t_out, s_in, s_out) {
                Next::Cell(next) => {
                    cell = next;
                    face = exit;
                    sides = exit_sides;
                    t_in = t_out;
                    s_in = match self.scalars {
                        Scalars::Cell(values) => values[cell as usize],
                        Scalars::Point(_) => s_out,
                    };
                }
                Next::End(end) => return end,
            }
        }
        PathEnd::Failed
    }

    /// Distance and scalar where the ray leaves through `exit`. A crossing that is only symbolic (the ray
    /// in the face's plane) is placed where the segment began: its length goes to the next cell.
    fn exit_point(&mut self, cell: CellId, exit: [u32; 3], sides: [Side; 3], t_in: f64, s_in: f64) -> (f64, f64) {
        match crossing(self.ray, &self.frame.view_points, exit, sides) {
            // Clamped so that distances never run backwards (folded cells, rounding at a vertex).
            Some((t, w)) => (t.max(t_in), interpolate(self.scalars, cell, exit, Some(w))),
            None => {
                self.report.planar_crossings += 1;
                (t_in, interpolate_or(self.scalars, cell, s_in))
            }
        }
    }

    /// Emits the segment through `cell` and moves across its face `exit_local`.
    fn step(&mut self, cell: CellId, exit_local: usize, t_in: f64, t_out: f64, s_in: f64, s_out: f64) -> Next {
        self.report.steps += 1;
        if (self.emit)(&Segment { t_in, t_out, s_in, s_out, cell }) == Flow::Stop {
            return Next::End(PathEnd::Stopped);
        }
        match self.frame.topology.across(cell, exit_local) {
            Across::Cell(next) => Next::Cell(next),
            Across::Boundary(b) => {
                if self.frame.is_listed(b) {
                    self.consumed.push(b);
                }
                Next::End(PathEnd::Boundary)
            }
        }
    }

    /// The first path of a ray from an eye inside the mesh. Of the cells around the eye, the ray goes into
    /// the one that it leaves ahead of the eye (t > 0): a face containing the eye is edge-on to every ray
    /// from it and never crossed, so when the eye sits on a face, edge or vertex only the cell the ray
    /// enters has a crossing ahead. A ray that leaves the mesh at the eye (an eye on the boundary looking
    /// out) has none, and goes on to its entry list.
    fn leave_eye(&mut self, eye_cells: &[u32]) -> PathEnd {
        let (mesh, points) = (self.frame.mesh, &self.frame.view_points);
        for &cell in eye_cells {
            let tet = mesh.tets()[cell as usize];
            for (local, verts) in FACE_VERTICES.iter().enumerate() {
                let face = verts.map(|l| tet[l]);
                let sides = triangle_sides(self.ray, points, face, &mut self.report.predicates);
                if !crosses(sides[0], sides[1], sides[2]) {
                    continue;
                }
                let [a, b, c] = face.map(|id| points[id as usize]);
                if !self.ray.ahead(a, b, c, sides[0].sign) {
                    continue;
                }
                let Some((t, w)) = crossing(self.ray, points, face, sides) else { continue };
                let t = t.max(self.ray.start());
                self.report.active = true;
                let s_eye = eye_scalar(self.scalars, cell, tet, points);
                let s_out = interpolate(self.scalars, cell, face, Some(w));
                return match self.step(cell, local, 0.0, t, s_eye, s_out) {
                    Next::Cell(next) => {
                        let s_in = match self.scalars {
                            Scalars::Cell(values) => values[next as usize],
                            Scalars::Point(_) => s_out,
                        };
                        self.walk_path(next, face, sides, t, s_in)
                    }
                    Next::End(end) => end,
                };
            }
        }
        PathEnd::Boundary
    }
}

/// The scalar at a symbolic crossing: the cell's value, or the point scalar carried from the entry.
#[inline]
fn interpolate_or(scalars: Scalars<'_>, cell: CellId, s_in: f64) -> f64 {
    match scalars {
        Scalars::Cell(values) => values[cell as usize],
        Scalars::Point(_) => s_in,
    }
}

/// The scalar at the eye (the view-space origin) inside `tet`, by barycentric interpolation.
fn eye_scalar(scalars: Scalars<'_>, cell: CellId, tet: [u32; 4], points: &[[f64; 3]]) -> f64 {
    match scalars {
        Scalars::Cell(values) => values[cell as usize],
        Scalars::Point(values) => {
            let p = tet.map(|v| points[v as usize]);
            let vol = |a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]| {
                let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
                dot(u, cross(v, w))
            };
            let o = [0.0; 3];
            let weights = [
                vol(o, p[1], p[2], p[3]),
                vol(p[0], o, p[2], p[3]),
                vol(p[0], p[1], o, p[3]),
                vol(p[0], p[1], p[2], o),
            ];
            let total: f64 = weights.iter().sum();
            if total == 0.0 || !total.is_finite() {
                return tet.iter().map(|&v| values[v as usize]).sum::<f64>() / 4.0;
            }
            (0..4).map(|k| weights[k] / total * values[tet[k] as usize]).sum()
        }
    }
}

/// Chooses the face through which the ray leaves `tet`, having entered through `entry` (global vertex ids
/// in winding order, with their three edge sides). Returns the exit face's local index, its vertices in
/// winding order and their sides, or `None` if no face qualifies (impossible with exact, tie-free sides).
#[inline]
fn exit_face<R: ViewRay>(
    tet: [u32; 4],
    entry: [u32; 3],
    sides: [Side; 3],
    ray: &R,
    points: &[[f64; 3]],
    counts: &mut PredicateCounts,
) -> Option<(usize, [u32; 3], [Side; 3])> {
    // Local indices of the entry vertices (branch-free), and of the apex: the locals sum to 0+1+2+3.
    let local_of = |v: u32| (tet[1] == v) as usize + 2 * (tet[2] == v) as usize + 3 * (tet[3] == v) as usize;
    let [v0, v1, v2] = entry;
    let (l0, l1, l2) = (local_of(v0), local_of(v1), local_of(v2));
    let apex_local = 6usize.checked_sub(l0 + l1 + l2).filter(|&l| l < 4)?;
    let apex = tet[apex_local];
    let [s01, s12, s20] = sides;
    let a0 = edge_side(ray, points, apex, v0, counts);
    let a1 = edge_side(ray, points, apex, v1, counts);
    let a2 = edge_side(ray, points, apex, v2, counts);
    // Candidate faces (apex, vi, vj) with edges apex->vi, vi->vj, vj->apex; each is opposite the entry
    // vertex it leaves out. Exactly one is crossed; it is picked by index rather than by branches, since
    // which one is as good as random.
    let candidates = [
        ([apex, v0, v1], [a0, s01, -a1], l2),
        ([apex, v1, v2], [a1, s12, -a2], l0),
        ([apex, v2, v0], [a2, s20, -a0], l1),
    ];
    let crossed = candidates.map(|(_, s, _)| crosses(s[0], s[1], s[2]));
    if crossed.iter().filter(|&&c| c).count() != 1 {
        return None;
    }
    let (verts, s, local) = candidates[crossed[1] as usize + 2 * crossed[2] as usize];
    debug_assert!(FACE_VERTICES[local].iter().all(|&k| verts.contains(&tet[k])));
    Some((local, verts, s))
}
