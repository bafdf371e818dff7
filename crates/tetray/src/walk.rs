//! The ray walk (paper section 2.4): from each entry face, cell to cell through exit faces, re-entering
//! the mesh at the pixel's next listed boundary face.
//!
//! The walker hands out [`Segment`]s and knows nothing of colour. Exit-face selection uses only the edge
//! sides of [`crate::predicates`]: the entry face's three sides are known, the three edges from the cell's
//! fourth vertex are computed (the only new work per step: for a perspective ray one cross product and
//! three dot products, certified by a bound set once per frame, see [`ViewRay::fan_sides`]), and exactly
//! one of the three other faces has three sides of one sign. The crossed face travels with the walk,
//! with its points and scalars, and is updated in place, so each step reads one new vertex. Because the
//! signs are exact and tie-free, the crossed cells and faces of a ray form simple paths from one boundary
//! face to another: a walk always ends, never skips a cell, and never visits one twice.
//!
//! [`RayCursor`] walks a ray one cell per call, to stop and resume anywhere along it;
//! [`walk_ray_entries`] runs one to the end.

#[cfg(target_arch = "x86_64")]
pub mod lanes;

/// Whether this machine walks rays eight at a time ([`lanes`]: x86-64 with AVX-512 F and DQ).
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        lanes::available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

use crate::camera::{cross, dot, sub};
use crate::frame::{crossing, edge_side, face_vertices, triangle_sides, AnyRay, Frame};
use crate::mesh::{Association, CellId};
use crate::predicates::{barycentric, certain, crosses, PredicateCounts, Side, ViewRay};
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

/// As [`walk_pixel`], placing boundary crossings canonically ([`RayCursor::canonical_boundary`]).
pub fn walk_pixel_canonical(
    frame: &Frame<'_>,
    scalars: Scalars<'_>,
    pixel: usize,
    mut emit: impl FnMut(&Segment) -> Flow,
) -> RayReport {
    fn run<R: ViewRay>(
        frame: &Frame<'_>,
        scalars: Scalars<'_>,
        ray: R,
        pixel: usize,
        emit: &mut impl FnMut(&Segment) -> Flow,
    ) -> RayReport {
        let mut cursor = RayCursor::new(frame, ray, frame.entries(pixel)).canonical_boundary();
        while cursor.advance(frame, scalars, emit) {}
        cursor.state.report
    }
    let w = frame.size.width as usize;
    match frame.ray((pixel % w) as u32, (pixel / w) as u32) {
        AnyRay::Ortho(ray) => run(frame, scalars, ray, pixel, &mut emit),
        AnyRay::Perspective(ray) => run(frame, scalars, ray, pixel, &mut emit),
    }
}

/// Where `ray` crosses the triangle `points` (view space), from the points alone: taken in lexicographic
/// order, sides by [`ViewRay::side`], barycentric weights, the depth summed in that order. The same face
/// gives the same bits whichever cell, mesh or numbering it comes from. `None` for a crossing that is only
/// symbolic (the ray in the face's plane).
pub fn canonical_crossing<R: ViewRay>(ray: &R, mut points: [[f64; 3]; 3], counts: &mut PredicateCounts) -> Option<f64> {
    points.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let [p0, p1, p2] = points;
    let (s01, s12, s20) = (ray.side(p0, p1, counts), ray.side(p1, p2, counts), ray.side(p2, p0, counts));
    let w = barycentric(s01, s12, s20)?;
    Some(ray.distance_at_depth(w[0] * p0[2] + w[1] * p1[2] + w[2] * p2[2]))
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
    let mut cursor = RayCursor::new(frame, *ray, entries);
    while cursor.advance(frame, scalars, &mut emit) {}
    cursor.state.report
}

/// One ray's walk that advances a cell at a time ([`RayCursor::advance`]): it can stop and resume
/// anywhere along the ray (a progressive viewer, depth-partitioned compositing), or several can be kept
/// in flight on one thread, since a cursor holds all of its ray's state. [`walk_ray_entries`] is a cursor
/// run to the end.
/// (Interleaving two pixels' walks this way measured 1.18 times faster for maximum intensity projection
/// but no faster, 1.01, for the exact integrator, whose arithmetic already fills the core between the
/// walk's loads; so the renderer walks one ray at a time.)
///
/// ```
/// use tetray::camera::{Camera, Orbit};
/// use tetray::frame::{AnyRay, Frame, ImageSize};
/// use tetray::walk::{Flow, RayCursor, Scalars};
///
/// let scene = tetray::Scene::new(tetray::structured::default_dataset_with_size([8, 7, 6])).unwrap();
/// let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
/// let frame = Frame::new(&scene.mesh, &scene.topology, &camera, ImageSize { width: 16, height: 16 });
/// let scalars = Scalars::from_field(scene.mesh.field("density").unwrap());
/// let (mut cells, mut steps) = (0, 0);
/// for pixel in 0..16 * 16 {
///     let AnyRay::Perspective(ray) = frame.ray(pixel % 16, pixel / 16) else { unreachable!() };
///     let mut cursor = RayCursor::new(&frame, ray, frame.entries(pixel as usize));
///     // One cell per call: a caller could stop here and come back later.
///     while cursor.advance(&frame, scalars, &mut |_| {
///         cells += 1;
///         Flow::Continue
///     }) {}
///     steps += cursor.report().steps;
/// }
/// assert!(cells > 0 && cells == steps);
/// ```
pub struct RayCursor<'e, R> {
    ray: R,
    entries: &'e [crate::frame::Entry],
    next_entry: usize,
    /// The eye is inside the mesh and its paths from `frame.eye_cells()[eye_next..]` are still to walk
    /// (one per connected piece the eye is in: several only where pieces overlap).
    eye_next: usize,
    path: Option<Path>,
    /// Steps on the current path (more than the mesh has cells means a bug, as in [`walk_ray_entries`]).
    path_steps: usize,
    state: RayState,
}

impl<'e, R: ViewRay> RayCursor<'e, R> {
    /// The same walk, placing every crossing of a boundary face (where a path enters or leaves the
    /// mesh) by [`canonical_crossing`], a formula of the face's three points alone, instead of the walk's
    /// incremental one and Prep II's raster one: two meshes that share the face (the parts of a
    /// partitioned mesh) then agree on the distance bit for bit, whatever their cells' numbering. The
    /// distances move by rounding only; interior crossings are untouched.
    pub fn canonical_boundary(mut self) -> Self {
        self.state.canonical = true;
        self
    }

    /// A walk of `ray` through `frame`'s mesh from the entries `entries` (sorted by distance).
    pub fn new(frame: &Frame<'_>, ray: R, entries: &'e [crate::frame::Entry]) -> Self {
        RayCursor {
            ray,
            entries,
            next_entry: 0,
            eye_next: if frame.eye_cells().is_empty() { usize::MAX } else { 0 },
            path: None,
            path_steps: 0,
            state: RayState::default(),
        }
    }

    /// What the walk went through so far.
    pub fn report(&self) -> &RayReport {
        &self.state.report
    }

    /// Walks one cell, or starts the next path; false once the ray is done (it left the mesh for good, its
    /// consumer asked to stop, or the walk failed), and from then on. `frame` and `scalars` must be the
    /// ones of `new`.
    #[inline(always)]
    pub fn advance(
        &mut self,
        frame: &Frame<'_>,
        scalars: Scalars<'_>,
        emit: &mut impl FnMut(&Segment) -> Flow,
    ) -> bool {
        let mut walker = Walker { frame, scalars, ray: &self.ray, emit, state: &mut self.state };
        let Some(path) = &mut self.path else {
            return self.start_next(frame, scalars, emit);
        };
        self.path_steps += 1;
        let end =
            if self.path_steps > frame.mesh.tets().len() + 1 { Some(PathEnd::Failed) } else { walker.step_path(path) };
        match end {
            None => true,
            Some(PathEnd::Boundary) => {
                self.path = None;
                true
            }
            Some(end) => self.finish(end),
        }
    }

    /// Ends the walk (stopped by its consumer, or failed): later calls to `advance` do nothing.
    fn finish(&mut self, end: PathEnd) -> bool {
        self.state.report.failed |= matches!(end, PathEnd::Failed);
        self.path = None;
        self.eye_next = usize::MAX;
        self.next_entry = self.entries.len();
        false
    }

    /// Sets up the next path (the eye's, then each entry not yet left through); false if there is none.
    #[inline(never)]
    fn start_next(&mut self, frame: &Frame<'_>, scalars: Scalars<'_>, emit: &mut impl FnMut(&Segment) -> Flow) -> bool {
        let mut walker = Walker { frame, scalars, ray: &self.ray, emit, state: &mut self.state };
        let eye_cells = frame.eye_cells();
        if self.eye_next < eye_cells.len() {
            // Rare (a camera inside the mesh): the eye's path is walked whole, one per piece it is in.
            let rest = &eye_cells[self.eye_next..];
            let piece = frame.topology.piece_of(rest[0]);
            let group = rest.iter().take_while(|&&c| frame.topology.piece_of(c) == piece).count();
            self.eye_next += group;
            return match walker.leave_eye(&rest[..group]) {
                PathEnd::Boundary => true,
                end => self.finish(end),
            };
        }
        while let Some(entry) = self.entries.get(self.next_entry) {
            self.next_entry += 1;
            if walker.state.consumed.contains(&entry.boundary_face) {
                continue;
            }
            self.path = Some(walker.enter(entry));
            self.path_steps = 0;
            return true;
        }
        false
    }
}

/// A path in progress: the cell it is in, entered through `face` at distance `t_in` with scalar `s_in`.
#[derive(Clone, Copy, Debug)]
struct Path {
    cell: CellId,
    face: Face,
    t_in: f64,
    s_in: f64,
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

/// The face a path is crossing: its vertex ids in winding order, with their view-space points, their
/// scalars (point data; zeros for cell data) and the three edge sides. Carried from cell to cell so that
/// each step loads and tests only the new cell's fourth vertex.
#[derive(Clone, Copy, Debug)]
struct Face {
    ids: [u32; 3],
    points: [[f64; 3]; 3],
    scalars: [f64; 3],
    sides: [Side; 3],
}

/// One ray's walk in progress.
struct Walker<'w, 'f, R, E> {
    frame: &'w Frame<'f>,
    scalars: Scalars<'w>,
    ray: &'w R,
    emit: &'w mut E,
    state: &'w mut RayState,
}

/// What a ray's walk keeps from path to path: the listed boundary faces it has left through, its report,
/// and whether it places boundary crossings canonically ([`RayCursor::canonical_boundary`]).
#[derive(Clone, Debug, Default)]
struct RayState {
    consumed: Vec<u32>,
    report: RayReport,
    canonical: bool,
}

/// What follows a segment.
enum Next {
    Cell(CellId),
    End(PathEnd),
}

impl<R: ViewRay, E: FnMut(&Segment) -> Flow> Walker<'_, '_, R, E> {
    /// The [`Face`] with vertices `ids`, its sides computed edge by edge.
    fn face(&mut self, ids: [u32; 3]) -> Face {
        let points = &self.frame.view_points;
        Face {
            ids,
            points: ids.map(|v| points[v as usize]),
            scalars: ids.map(|v| point_scalar(self.scalars, v)),
            sides: triangle_sides(self.ray, points, ids, &mut self.state.report.predicates),
        }
    }

    /// The path that starts at the listed boundary face of `entry`.
    fn enter(&mut self, entry: &crate::frame::Entry) -> Path {
        self.state.report.active = true;
        let bf = self.frame.topology.boundary_faces()[entry.boundary_face as usize];
        let face = self.face(face_vertices(self.frame.mesh, bf.cell, bf.face as usize));
        let w = crossing(self.ray, &self.frame.view_points, face.ids, face.sides).map(|(_, w)| w);
        let s_in = interpolate(self.scalars, bf.cell, face.ids, w);
        let t_in = match self.state.canonical {
            true => canonical_crossing(self.ray, face.points, &mut self.state.report.predicates)
                .map_or(entry.t, |t| t.max(self.ray.start())),
            false => entry.t,
        };
        Path { cell: bf.cell, face, t_in, s_in }
    }

    /// Walks `path` until the ray leaves the mesh.
    fn walk_path(&mut self, mut path: Path) -> PathEnd {
        // Each cell is visited at most once per path (see the module doc); more steps mean a bug.
        for _ in 0..=self.frame.mesh.tets().len() {
            if let Some(end) = self.step_path(&mut path) {
                return end;
            }
        }
        PathEnd::Failed
    }

    /// Walks the cell `path` is in and moves `path` into the next one; how the path ended, if it did.
    #[inline(always)]
    fn step_path(&mut self, path: &mut Path) -> Option<PathEnd> {
        let tet = self.frame.mesh.tets()[path.cell as usize];
        let Some(exit_local) = exit_face(
            tet,
            &mut path.face,
            self.ray,
            &self.frame.view_points,
            self.scalars,
            &mut self.state.report.predicates,
        ) else {
            return Some(PathEnd::Failed);
        };
        let (t_out, s_out) = self.exit_point(path.cell, &path.face, path.t_in, path.s_in);
        match self.step(path.cell, exit_local, &path.face, path.t_in, t_out, path.s_in, s_out) {
            Next::Cell(next) => {
                path.cell = next;
                path.t_in = t_out;
                path.s_in = match self.scalars {
                    Scalars::Cell(values) => values[next as usize],
                    Scalars::Point(_) => s_out,
                };
                None
            }
            Next::End(end) => Some(end),
        }
    }

    /// Distance and scalar where the ray leaves through `exit`. A crossing that is only symbolic (the ray
    /// in the face's plane) is placed where the segment began: its length goes to the next cell.
    #[inline]
    fn exit_point(&mut self, cell: CellId, exit: &Face, t_in: f64, s_in: f64) -> (f64, f64) {
        let [s01, s12, s20] = exit.sides;
        match barycentric(s01, s12, s20) {
            Some(w) => {
                // The crossing lies on the ray, so its view depth alone gives its distance.
                let z = w[0] * exit.points[0][2] + w[1] * exit.points[1][2] + w[2] * exit.points[2][2];
                let s = match self.scalars {
                    Scalars::Cell(values) => values[cell as usize],
                    Scalars::Point(_) => w[0] * exit.scalars[0] + w[1] * exit.scalars[1] + w[2] * exit.scalars[2],
                };
                // Clamped so that distances never run backwards (folded cells, rounding at a vertex).
                (self.ray.distance_at_depth(z).max(t_in), s)
            }
            None => {
                self.state.report.planar_crossings += 1;
                (t_in, interpolate_or(self.scalars, cell, s_in))
            }
        }
    }

    /// Emits the segment through `cell` and moves across its face `exit_local`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        cell: CellId,
        exit_local: usize,
        exit: &Face,
        t_in: f64,
        mut t_out: f64,
        s_in: f64,
        s_out: f64,
    ) -> Next {
        self.state.report.steps += 1;
        let across = self.frame.topology.across(cell, exit_local);
        if self.state.canonical && matches!(across, Across::Boundary(_)) {
            if let Some(t) = canonical_crossing(self.ray, exit.points, &mut self.state.report.predicates) {
                t_out = t.max(t_in);
            }
        }
        if (self.emit)(&Segment { t_in, t_out, s_in, s_out, cell }) == Flow::Stop {
            return Next::End(PathEnd::Stopped);
        }
        match across {
            Across::Cell(next) => Next::Cell(next),
            Across::Boundary(b) => {
                if self.frame.is_listed(b) {
                    self.state.consumed.push(b);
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
                let face = self.face(verts.map(|l| tet[l]));
                let [s01, s12, s20] = face.sides;
                if !crosses(s01, s12, s20) {
                    continue;
                }
                let [a, b, c] = face.points;
                if !self.ray.ahead(a, b, c, s01.sign) {
                    continue;
                }
                let Some((t, w)) = crossing(self.ray, points, face.ids, face.sides) else { continue };
                let t = t.max(self.ray.start());
                self.state.report.active = true;
                let s_eye = eye_scalar(self.scalars, cell, tet, points);
                let s_out = interpolate(self.scalars, cell, face.ids, Some(w));
                return match self.step(cell, local, &face, 0.0, t, s_eye, s_out) {
                    Next::Cell(next) => {
                        let s_in = match self.scalars {
                            Scalars::Cell(values) => values[next as usize],
                            Scalars::Point(_) => s_out,
                        };
                        self.walk_path(Path { cell: next, face, t_in: t, s_in })
                    }
                    Next::End(end) => end,
                };
            }
        }
        PathEnd::Boundary
    }
}

/// Point `v`'s scalar for point data, 0 for cell data (where faces carry no scalars).
#[inline]
fn point_scalar(scalars: Scalars<'_>, v: u32) -> f64 {
    match scalars {
        Scalars::Point(values) => values[v as usize],
        Scalars::Cell(_) => 0.0,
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

/// The field's value at a perspective frame's eye, inside its cell `cell` (one of
/// [`Frame::eye_cells`]), as the walk starts the eye's path with it: for other back ends that walk from
/// the eye (the GPU's).
pub fn eye_scalar_at(frame: &Frame<'_>, scalars: Scalars<'_>, cell: CellId) -> f64 {
    eye_scalar(scalars, cell, frame.mesh.tets()[cell as usize], &frame.view_points)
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

/// The next and previous of three cyclic slots.
const NEXT: [usize; 3] = [1, 2, 0];
const PREV: [usize; 3] = [2, 0, 1];

/// Moves `face` from the face through which the ray entered `tet` to the one through which it leaves,
/// and returns that face's local index, or `None` if no face qualifies (impossible with exact, tie-free
/// sides and a topology built from the mesh).
///
/// The exit face shares two vertices (and the edge between them) with the entry face and replaces the
/// third by the apex, the cell's fourth vertex: so the face is updated in place, keeping the cyclic
/// order of its vertices and with it the orientation of the kept edge's side.
#[inline(always)]
fn exit_face<R: ViewRay>(
    tet: [u32; 4],
    face: &mut Face,
    ray: &R,
    points: &[[f64; 3]],
    scalars: Scalars<'_>,
    counts: &mut PredicateCounts,
) -> Option<usize> {
    let ids = face.ids;
    // The apex is the one vertex of the cell not on the face: what is left of xoring all seven ids.
    let apex = tet[0] ^ tet[1] ^ tet[2] ^ tet[3] ^ ids[0] ^ ids[1] ^ ids[2];
    let apex_point = *points.get(apex as usize)?;
    // The sides of apex -> v[k]: the fast filter nearly always decides; otherwise edge by edge, exactly.
    // Candidate k is the face (apex, v[k], v[k+1]) with edges apex->v[k], v[k]->v[k+1], v[k+1]->apex,
    // opposite the entry vertex v[k+2]; its middle edge's side has the entry's sign, so it is crossed
    // when apex->v[k] has that sign too and apex->v[k+1] the other. Exactly one candidate is.
    let s = face.sides;
    // The new sides of the exit face: apex -> v[k], and v[k+1] -> apex.
    let (k, side_k, side_back) = match ray.fan_sides(apex_point, face.points) {
        Some(a) => {
            // All signs are non-zero here: the pattern of "same sign as the entry" bits names the exit
            // (the one k with bit k set and bit k+1 clear), read from a table rather than by branches,
            // since which one is as good as random.
            const EXIT: [u8; 8] = [3, 0, 1, 1, 2, 0, 2, 3];
            let positive = s[0].sign > 0;
            let pattern = ((a[0] > 0.0) == positive) as usize
                | (((a[1] > 0.0) == positive) as usize) << 1
                | (((a[2] > 0.0) == positive) as usize) << 2;
            match EXIT[pattern] {
                3 => return None,
                k => {
                    let k = k as usize;
                    (k, certain(a[k]), certain(-a[NEXT[k]]))
                }
            }
        }
        None => {
            let a = ids.map(|v| edge_side(ray, points, apex, v, counts));
            let crossed = [0, 1, 2].map(|k| crosses(a[k], s[k], -a[NEXT[k]]));
            if crossed[0] as u8 + crossed[1] as u8 + crossed[2] as u8 != 1 {
                return None;
            }
            let k = crossed[1] as usize + 2 * crossed[2] as usize;
            (k, a[k], -a[NEXT[k]])
        }
    };
    // The left-out vertex's slot m takes the apex: slots (m, m+1, m+2) then hold (apex, v[k], v[k+1]).
    let m = PREV[k];
    let left_out = ids[m];
    let local = (tet[1] == left_out) as usize + 2 * (tet[2] == left_out) as usize + 3 * (tet[3] == left_out) as usize;
    debug_assert!(tet.contains(&apex) && !ids.contains(&apex) && tet.contains(&left_out));
    face.ids[m] = apex;
    face.points[m] = apex_point;
    face.scalars[m] = point_scalar(scalars, apex);
    face.sides[m] = side_k;
    face.sides[PREV[m]] = side_back;
    Some(local)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::{OrthoRay, PerspectiveRay};

    /// The canonical crossing depends on the face's points, not on their order: every one of the six
    /// orders gives the same bits (the walk's own formula, by the cell's winding, need not).
    #[test]
    fn a_canonical_crossing_is_the_same_in_every_vertex_order() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let orders = [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]];
        let (mut crossed, mut differing_by_winding) = (0, 0);
        for _ in 0..2000 {
            let tri: [[f64; 3]; 3] = std::array::from_fn(|_| [uniform(), uniform(), 3.0 + uniform()]);
            let (x, y) = (0.3 * uniform(), 0.3 * uniform());
            let mut counts = PredicateCounts::default();
            let perspective = PerspectiveRay::new(x, y);
            let ortho = OrthoRay { x, y };
            let t = |o: [usize; 3], counts: &mut PredicateCounts| {
                let p = o.map(|k| tri[k]);
                (canonical_crossing(&perspective, p, counts), canonical_crossing(&ortho, p, counts))
            };
            let first = t(orders[0], &mut counts);
            for o in orders {
                let (a, b) = t(o, &mut counts);
                assert_eq!(a.map(f64::to_bits), first.0.map(f64::to_bits), "{tri:?} {o:?}");
                assert_eq!(b.map(f64::to_bits), first.1.map(f64::to_bits), "{tri:?} {o:?}");
            }
            // Only crossed triangles matter to the walk; the formula by winding order differs for some.
            let by_winding = |o: [usize; 3], counts: &mut PredicateCounts| {
                let p = o.map(|k| tri[k]);
                let s = [(0, 1), (1, 2), (2, 0)].map(|(i, j)| perspective.side(p[i], p[j], counts));
                let w = barycentric(s[0], s[1], s[2])?;
                Some(perspective.distance_at_depth(w[0] * p[0][2] + w[1] * p[1][2] + w[2] * p[2][2]).to_bits())
            };
            let s = [(0, 1), (1, 2), (2, 0)].map(|(i, j)| perspective.side(tri[i], tri[j], &mut counts));
            if crosses(s[0], s[1], s[2]) {
                crossed += 1;
                let all: Vec<Option<u64>> = orders.iter().map(|&o| by_winding(o, &mut counts)).collect();
                differing_by_winding += all.iter().any(|t| *t != all[0]) as usize;
            }
        }
        assert!(crossed > 100, "{crossed} crossed triangles");
        eprintln!("{crossed} crossed triangles; {differing_by_winding} placed differently by winding order");
    }
}
