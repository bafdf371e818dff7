//! A brute-force reference renderer, deliberately simple and independent of the engine.
//!
//! For every pixel it builds the ray from the camera's public fields, clips the ray's line against every
//! tetrahedron's four face half-spaces in f64, interpolates the scalar at entry and exit with 3D
//! barycentric coordinates, sorts the pieces by distance and integrates the emission-absorption model
//! `I = ∫ c(t) τ(t) exp(-∫₀ᵗ τ) dt` with adaptive Gauss-Kronrod quadrature (to about 1e-12), evaluating the
//! transfer function with its own piecewise-linear evaluator. The optical depth is carried continuously
//! from piece to piece. [`Model::Bunyk`] applies the paper's closed-form per-segment update (section 2.5)
//! to the same pieces.
//!
//! Lighting follows the engine's documented rules with its own arithmetic: flat normals are each cell's
//! gradient (central differences of its interpolant); smooth normals interpolate, with the cell's
//! barycentric coordinates, point gradients that the reference averages itself (each cell's gradient
//! from its barycentric inverse, weighted by its volume, summed per point). Shading evaluates the
//! headlight factors where the ray enters and leaves each cell and takes them linear in between; the lit
//! colour is exact at the ends of every stretch the integral is cut into (cell ends, isosurfaces,
//! transfer-function nodes) and linear along it.
//!
//! It shares no code with the engine beyond reading `Mesh`, `Camera` and `TransferFunction` fields.
//!
//! Rays that lie exactly in a face (axis-aligned views with pixel centres on grid vertices or edges) meet
//! several cells along the same stretch. The engine breaks such ties by moving the ray symbolically by
//! `(ε, ε²)` along the view's right and up axes (see `predicates.rs`); the reference reproduces that
//! limit numerically: on a stretch covered by more than one cell, or lying on a cell's boundary, it keeps
//! the cell that contains the midpoint moved by a tiny amount along right (first) and up (second), and
//! none if that point is outside every candidate (the perturbed ray misses the mesh there).

#![allow(dead_code, clippy::excessive_precision)]

pub mod files;
pub mod meshes;
pub mod transfers;

use tetray::camera::{Camera, Projection};
use tetray::integrate::surfaces::{Lighting, Normals};
use tetray::integrate::IntegratorKind;
use tetray::transfer::TransferFunction;
use tetray::{Association, Mesh, RenderSettings};

pub type V3 = [f64; 3];

pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
pub fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// The view basis (right, up, forward) from the camera's public fields.
pub fn view_basis(camera: &Camera) -> (V3, V3, V3) {
    let f = normalize(sub(camera.focal_point, camera.position));
    let r = normalize(cross(f, camera.view_up));
    let u = cross(r, f);
    (r, u, f)
}

/// One pixel's ray: `origin + t * dir` for `t > t_min` (`dir` a unit vector).
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: V3,
    pub dir: V3,
    pub t_min: f64,
    pub right: V3,
    pub up: V3,
    pub forward: V3,
    pub eye: V3,
    pub perspective: bool,
}

impl Ray {
    pub fn at(&self, t: f64) -> V3 {
        add(self.origin, scale(self.dir, t))
    }
}

/// The ray through the centre of pixel `(px, py)`, row 0 at the top.
pub fn pixel_ray(camera: &Camera, width: u32, height: u32, px: u32, py: u32) -> Ray {
    let (r, u, f) = view_basis(camera);
    let (w, h) = (width as f64, height as f64);
    let pixel = match camera.projection {
        Projection::Perspective { view_angle_deg } => 2.0 * (0.5 * view_angle_deg.to_radians()).tan() / h,
        Projection::Orthographic { parallel_scale } => 2.0 * parallel_scale / h,
    };
    let x = (px as f64 + 0.5 - 0.5 * w) * pixel;
    let y = (0.5 * h - py as f64 - 0.5) * pixel;
    match camera.projection {
        Projection::Perspective { .. } => Ray {
            origin: camera.position,
            dir: normalize(add(add(scale(r, x), scale(u, y)), f)),
            t_min: 0.0,
            right: r,
            up: u,
            forward: f,
            eye: camera.position,
            perspective: true,
        },
        Projection::Orthographic { .. } => Ray {
            origin: add(camera.position, add(scale(r, x), scale(u, y))),
            dir: f,
            t_min: f64::NEG_INFINITY,
            right: r,
            up: u,
            forward: f,
            eye: camera.position,
            perspective: false,
        },
    }
}

/// Piecewise-linear transfer function evaluated independently of the engine, from its node lists.
#[derive(Clone, Debug)]
pub struct RefTransfer {
    pub color: Vec<(f64, V3)>,
    pub opacity: Vec<(f64, f64)>,
}

/// Value at `u` of piecewise-linear nodes: the end values hold outside; between the last node at or below
/// `u` and the next one the value is interpolated (so at a step the upper side wins).
fn piecewise<V: Copy>(nodes: &[(f64, V)], u: f64, lerp: impl Fn(V, V, f64) -> V) -> V {
    if u < nodes[0].0 {
        return nodes[0].1;
    }
    let mut a = 0;
    for (i, n) in nodes.iter().enumerate() {
        if n.0 <= u {
            a = i;
        }
    }
    if a + 1 == nodes.len() {
        return nodes[a].1;
    }
    let (p, q) = (nodes[a], nodes[a + 1]);
    lerp(p.1, q.1, (u - p.0) / (q.0 - p.0))
}

impl RefTransfer {
    pub fn new(tf: &TransferFunction) -> Self {
        RefTransfer {
            color: tf.color_nodes().iter().map(|n| (n.u, n.rgb)).collect(),
            opacity: tf.opacity_nodes().iter().map(|n| (n.u, n.opacity)).collect(),
        }
    }
    pub fn color(&self, u: f64) -> V3 {
        piecewise(&self.color, u, |a, b, w| [0, 1, 2].map(|k| a[k] + w * (b[k] - a[k])))
    }
    pub fn opacity(&self, u: f64) -> f64 {
        piecewise(&self.opacity, u, |a, b, w| a + w * (b - a))
    }
    /// Every node position of either list.
    pub fn node_positions(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.color.iter().map(|n| n.0).chain(self.opacity.iter().map(|n| n.0)).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
}

// ---------------------------------------------------------------------------------------------------
// Quadrature

/// Gauss-Kronrod 7-15 nodes and weights on [-1, 1] (QUADPACK qk15).
const XGK: [f64; 8] = [
    0.991455371120812639206854697526329,
    0.949107912342758524526189684047851,
    0.864864423359769072789712788640926,
    0.741531185599394439863864773280788,
    0.586087235467691130294144845693013,
    0.405845151377397166906606412076961,
    0.207784955007898467600689403773245,
    0.0,
];
const WGK: [f64; 8] = [
    0.022935322010529224963732008058970,
    0.063092092629978553290700663189204,
    0.104790010322250183839876322541518,
    0.140653259715525918745189590510238,
    0.169004726639267902826583426598550,
    0.190350578064785409913256402421014,
    0.204432940075298892414161999234649,
    0.209482141084727828012999174891714,
];
/// Gauss 7-point weights for the Kronrod nodes 1, 3, 5 and 7.
const WG: [f64; 4] = [
    0.129484966168869693270611432679082,
    0.279705391489276667901467771423780,
    0.381830050505118944950369775488975,
    0.417959183673469387755102040816327,
];

/// One Gauss-Kronrod 7-15 estimate of a vector integrand: (Kronrod value, |Kronrod - Gauss| per component).
fn gk15<const N: usize>(f: &impl Fn(f64) -> [f64; N], a: f64, b: f64) -> ([f64; N], f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let mut k = [0.0; N];
    let mut g = [0.0; N];
    for i in 0..8 {
        let pts: &[f64] = if i == 7 { &[0.0] } else { &[-1.0, 1.0] };
        for &s in pts {
            let v = f(c + s * h * XGK[i]);
            for n in 0..N {
                k[n] += WGK[i] * v[n];
                if i % 2 == 1 {
                    g[n] += WG[i / 2] * v[n];
                }
            }
        }
    }
    let mut err = 0.0f64;
    for n in 0..N {
        k[n] *= h;
        g[n] *= h;
        err = err.max((k[n] - g[n]).abs());
    }
    (k, err)
}

/// Adaptive Gauss-Kronrod quadrature of a vector integrand on `[a, b]` to absolute error about `tol`.
pub fn integrate<const N: usize>(f: &impl Fn(f64) -> [f64; N], a: f64, b: f64, tol: f64) -> [f64; N] {
    fn rec<const N: usize>(f: &impl Fn(f64) -> [f64; N], a: f64, b: f64, tol: f64, depth: u32) -> [f64; N] {
        let (k, err) = gk15(f, a, b);
        if err <= tol || depth >= 48 || b - a <= 1e-300 {
            return k;
        }
        let m = 0.5 * (a + b);
        let l = rec(f, a, m, 0.5 * tol, depth + 1);
        let r = rec(f, m, b, 0.5 * tol, depth + 1);
        let mut sum = [0.0; N];
        for n in 0..N {
            sum[n] = l[n] + r[n];
        }
        sum
    }
    if b <= a || a.is_nan() || b.is_nan() {
        return [0.0; N];
    }
    rec(f, a, b, tol, 0)
}

/// Three-point Gauss-Legendre rule on `[a, b]` (exact for cubics; the extinction is linear in each piece).
pub fn gauss3(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let x = (0.6f64).sqrt();
    h * (5.0 / 9.0 * f(c - x * h) + 8.0 / 9.0 * f(c) + 5.0 / 9.0 * f(c + x * h))
}

// ---------------------------------------------------------------------------------------------------
// Geometry

/// A tetrahedron prepared for clipping and interpolation.
#[derive(Clone, Debug)]
struct RefTet {
    p: [V3; 4],
    /// Face `l` (opposite vertex `l`): unit normal pointing into the cell and offset (`n·x >= d` inside).
    planes: [(V3, f64); 4],
    /// Inverse of `[p1 - p0, p2 - p0, p3 - p0]` (rows), for barycentric coordinates.
    inv: [V3; 3],
    /// Point scalars at the four vertices, or the cell value four times.
    s: [f64; 4],
    /// Zero volume: no gradient, no barycentric coordinates.
    flat: bool,
    /// `|det[p1 - p0, p2 - p0, p3 - p0]|`, six times the volume.
    det6: f64,
}

impl RefTet {
    fn new(p: [V3; 4], s: [f64; 4]) -> RefTet {
        let planes = [0, 1, 2, 3].map(|l| {
            let o: Vec<usize> = (0..4).filter(|&k| k != l).collect();
            let (a, b, c) = (p[o[0]], p[o[1]], p[o[2]]);
            let mut n = normalize(cross(sub(b, a), sub(c, a)));
            if dot(n, sub(p[l], a)) < 0.0 {
                n = scale(n, -1.0);
            }
            (n, dot(n, a))
        });
        let (e1, e2, e3) = (sub(p[1], p[0]), sub(p[2], p[0]), sub(p[3], p[0]));
        // Columns e1 e2 e3; inverse rows are the cross products over the determinant.
        let det = dot(e1, cross(e2, e3));
        let inv = [scale(cross(e2, e3), 1.0 / det), scale(cross(e3, e1), 1.0 / det), scale(cross(e1, e2), 1.0 / det)];
        RefTet { p, planes, inv, s, flat: det == 0.0 || !det.is_finite(), det6: det.abs() }
    }

    fn barycentric(&self, x: V3) -> [f64; 4] {
        let d = sub(x, self.p[0]);
        let (l1, l2, l3) = (dot(self.inv[0], d), dot(self.inv[1], d), dot(self.inv[2], d));
        [1.0 - l1 - l2 - l3, l1, l2, l3]
    }

    fn scalar_at(&self, x: V3) -> f64 {
        let w = self.barycentric(x);
        (0..4).map(|k| w[k] * self.s[k]).sum()
    }

    /// The parameter interval where the ray is inside the closed cell, if it has positive length.
    fn clip(&self, ray: &Ray, scale_len: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (ray.t_min, f64::INFINITY);
        for &(n, d) in &self.planes {
            // n·(o + t dir) - d >= 0
            let alpha = dot(n, ray.origin) - d;
            let beta = dot(n, ray.dir);
            if beta.abs() <= 1e-13 {
                if alpha < -1e-13 * scale_len {
                    return None;
                }
                continue;
            }
            let t = -alpha / beta;
            if beta > 0.0 {
                lo = lo.max(t);
            } else {
                hi = hi.min(t);
            }
        }
        (hi > lo).then_some((lo, hi))
    }
}

/// Which model the reference integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    EmissionAbsorption,
    Bunyk,
    Mip,
}

/// One stretch of the ray inside one cell, with the scalar at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    pub t0: f64,
    pub t1: f64,
    pub s0: f64,
    pub s1: f64,
    pub cell: usize,
}

/// The reference renderer for one mesh, field, transfer function and mapping.
pub struct Reference {
    tets: Vec<RefTet>,
    pub diagonal: f64,
    pub lo: f64,
    pub hi: f64,
    pub unit_distance: f64,
    pub transfer: RefTransfer,
    pub model: Model,
    /// Absolute tolerance of the adaptive quadrature per piece.
    pub tolerance: f64,
    /// Isosurfaces (value, colour, opacity), lighting and clipping planes, from the settings.
    pub isosurfaces: Vec<(f64, V3, f64)>,
    pub lighting: Option<tetray::integrate::surfaces::Lighting>,
    pub clip_planes: Vec<(V3, V3)>,
    pub normals: Normals,
    point_data: bool,
    /// Each cell's vertex ids (for its point gradients).
    cell_points: Vec<[usize; 4]>,
    /// Volume-weighted point gradients (smooth normals with lighting or isosurfaces; else empty).
    point_gradients: Vec<V3>,
    /// Each cell's connected piece (cells linked through shared faces), found here by union-find.
    piece_of: Vec<usize>,
}

impl Reference {
    /// Reads everything from the mesh and the settings' public fields, applying the documented defaults
    /// (first field, the field's finite range, unit distance = bounding-box diagonal / 100).
    pub fn new(mesh: &Mesh, settings: &RenderSettings) -> Reference {
        let field = match &settings.field {
            Some(name) => mesh.fields().iter().find(|f| &f.name == name).expect("field"),
            None => &mesh.fields()[0],
        };
        let (lo, hi) = settings.range.unwrap_or_else(|| {
            let finite = field.values.iter().copied().filter(|v| v.is_finite());
            (finite.clone().fold(f64::INFINITY, f64::min), finite.fold(f64::NEG_INFINITY, f64::max))
        });
        let (mut bmin, mut bmax) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for tet in mesh.tets() {
            for &v in tet {
                let p = mesh.points()[v as usize];
                for k in 0..3 {
                    bmin[k] = bmin[k].min(p[k]);
                    bmax[k] = bmax[k].max(p[k]);
                }
            }
        }
        let diagonal = norm(sub(bmax, bmin));
        let unit_distance = settings.unit_distance.unwrap_or(diagonal / 100.0);
        let tets: Vec<RefTet> = mesh
            .tets()
            .iter()
            .enumerate()
            .map(|(c, tet)| {
                let p = tet.map(|v| mesh.points()[v as usize]);
                let s = match field.association {
                    Association::Point => tet.map(|v| field.values[v as usize]),
                    Association::Cell => [field.values[c]; 4],
                };
                RefTet::new(p, s)
            })
            .collect();
        let model = match settings.options.integrator {
            IntegratorKind::Exact => Model::EmissionAbsorption,
            IntegratorKind::Bunyk => Model::Bunyk,
            IntegratorKind::Mip => Model::Mip,
        };
        let point_data = field.association == Association::Point;
        let cell_points: Vec<[usize; 4]> = mesh.tets().iter().map(|t| t.map(|v| v as usize)).collect();
        let lights = settings.options.lighting.is_some() || !settings.options.isosurfaces.is_empty();
        let point_gradients = if point_data && lights && settings.options.normals == Normals::Smooth {
            reference_point_gradients(&tets, &cell_points, mesh.points().len())
        } else {
            Vec::new()
        };
        Reference {
            tets,
            diagonal,
            lo,
            hi,
            unit_distance,
            transfer: RefTransfer::new(&settings.transfer),
            model,
            tolerance: 1e-12,
            isosurfaces: settings.options.isosurfaces.iter().map(|i| (i.value, i.rgb, i.opacity)).collect(),
            lighting: settings.options.lighting,
            clip_planes: settings.options.clip_planes.iter().map(|c| (c.point, c.normal)).collect(),
            normals: settings.options.normals,
            point_data,
            piece_of: connected_pieces(mesh),
            cell_points,
            point_gradients,
        }
    }

    pub fn normalise(&self, s: f64) -> f64 {
        (s - self.lo) / (self.hi - self.lo)
    }

    /// Extinction per world unit at scalar `s`.
    pub fn tau(&self, s: f64) -> f64 {
        self.transfer.opacity(self.normalise(s)) / self.unit_distance
    }

    /// The ray's pieces sorted by entry: in each connected piece of the mesh one cell per stretch (see the
    /// module comment for ties); where connected pieces overlap, their pieces overlap too.
    pub fn pieces(&self, ray: &Ray) -> Vec<Piece> {
        let mut by_piece: std::collections::BTreeMap<usize, Vec<(f64, f64, usize)>> = Default::default();
        for (c, tet) in self.tets.iter().enumerate() {
            if let Some((t0, t1)) = tet.clip(ray, self.diagonal) {
                by_piece.entry(self.piece_of[c]).or_default().push((t0, t1, c));
            }
        }
        let mut pieces: Vec<Piece> = by_piece.into_values().flat_map(|segs| self.pieces_of(ray, segs)).collect();
        pieces.sort_by(|a, b| a.t0.total_cmp(&b.t0));
        pieces
    }

    /// [`Reference::pieces`] in one connected piece, from its cells' clipped intervals `segs`.
    fn pieces_of(&self, ray: &Ray, mut segs: Vec<(f64, f64, usize)>) -> Vec<Piece> {
        if segs.is_empty() {
            return Vec::new();
        }
        segs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut cuts: Vec<f64> = segs.iter().flat_map(|s| [s.0, s.1]).collect();
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let mut chosen: Vec<(f64, f64, usize)> = Vec::new();
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let mid = 0.5 * (a + b);
            let candidates: Vec<usize> = segs.iter().filter(|s| s.0 <= mid && mid <= s.1).map(|s| s.2).collect();
            if candidates.is_empty() {
                continue;
            }
            let x = ray.at(mid);
            let depth_of = |c: usize| {
                let w = self.tets[c].barycentric(x);
                w.iter().copied().fold(f64::INFINITY, f64::min)
            };
            let clearly_inside: Vec<usize> = candidates.iter().copied().filter(|&c| depth_of(c) > 1e-9).collect();
            let cell = if clearly_inside.len() == 1 {
                Some(clearly_inside[0])
            } else {
                self.perturbed_choice(ray, x, &candidates)
            };
            if let Some(cell) = cell {
                match chosen.last_mut() {
                    Some(last) if last.2 == cell && last.1 == a => last.1 = b,
                    _ => chosen.push((a, b, cell)),
                }
            }
        }
        chosen
            .into_iter()
            .map(|(t0, t1, cell)| {
                let tet = &self.tets[cell];
                Piece { t0, t1, s0: tet.scalar_at(ray.at(t0)), s1: tet.scalar_at(ray.at(t1)), cell }
            })
            .collect()
    }

    /// The cell containing `x` moved by `(ε, ε²)` along the view's right and up axes, if any.
    fn perturbed_choice(&self, ray: &Ray, x: V3, candidates: &[usize]) -> Option<usize> {
        // Perspective rays turn about the eye, so the shift grows with depth.
        let reach = if ray.perspective { dot(sub(x, ray.eye), ray.forward) } else { self.diagonal };
        let moved = add(x, add(scale(ray.right, 1e-6 * reach), scale(ray.up, 1e-10 * reach)));
        let mut best: Option<(f64, usize)> = None;
        for &c in candidates {
            let w = self.tets[c].barycentric(moved);
            let m = w.iter().copied().fold(f64::INFINITY, f64::min);
            if best.map_or(true, |(bm, _)| m > bm) {
                best = Some((m, c));
            }
        }
        best.filter(|&(m, _)| m >= 0.0).map(|(_, c)| c)
    }

    /// Premultiplied RGBA of one ray.
    pub fn shade(&self, ray: &Ray) -> [f64; 4] {
        let pieces = self.clip(ray, self.pieces(ray));
        let mut far = f64::NEG_INFINITY;
        let overlapping = pieces.iter().any(|p| {
            let before = p.t0 < far;
            far = far.max(p.t1);
            before
        });
        match self.model {
            Model::EmissionAbsorption if overlapping => self.superposed_emission_absorption(&pieces, ray),
            Model::EmissionAbsorption => self.emission_absorption_with(&pieces, ray),
            Model::Bunyk if overlapping => self.superposed_bunyk(&pieces, ray),
            Model::Bunyk => self.bunyk_with(&pieces, ray),
            Model::Mip => self.mip(&pieces),
        }
    }

    /// The headlight factors of piece `p` at distance `t`: exact at its two ends, linear in between
    /// (1 and 0 without lighting).
    fn piece_factors(&self, p: &Piece, t: f64, ray: &Ray) -> (f64, f64) {
        let Some(l) = &self.lighting else { return (1.0, 0.0) };
        let (a, b) =
            (self.light_factors(l, p.cell, ray.at(p.t0), ray), self.light_factors(l, p.cell, ray.at(p.t1), ray));
        let w = if p.t1 > p.t0 { (t - p.t0) / (p.t1 - p.t0) } else { 0.0 };
        (a.0 + w * (b.0 - a.0), a.1 + w * (b.1 - a.1))
    }

    /// Pieces of overlapping connected pieces, by the superposition rule: the ray cut at every end of every
    /// piece, every isosurface and every transfer-function node any piece crosses; on each stretch the
    /// extinctions of the pieces there add and so do their emissions `c τ`, each piece's lit colour
    /// linear on the stretch (exact at its ends); the isosurfaces composited where they are.
    fn superposed_emission_absorption(&self, pieces: &[Piece], ray: &Ray) -> [f64; 4] {
        let surface_lighting = self.lighting.unwrap_or_default();
        let nodes = self.transfer.node_positions();
        let mut cuts: Vec<f64> = Vec::new();
        let mut surfaces: Vec<(f64, usize, usize)> = Vec::new();
        for p in pieces {
            cuts.extend([p.t0, p.t1]);
            for (t, k) in self.iso_hits(p) {
                cuts.push(t);
                surfaces.push((t, k, p.cell));
            }
            let (u0, u1) = (self.normalise(p.s0), self.normalise(p.s1));
            if u0 != u1 {
                for &n in &nodes {
                    let f = (n - u0) / (u1 - u0);
                    if f > 0.0 && f < 1.0 {
                        cuts.push(p.t0 + f * (p.t1 - p.t0));
                    }
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        surfaces.sort_by(|a, b| a.0.total_cmp(&b.0));
        let scalar = |p: &Piece, t: f64| p.s0 + (p.s1 - p.s0) * ((t - p.t0) / (p.t1 - p.t0));
        let (mut color, mut depth) = ([0.0; 3], 0.0f64);
        let mut next_surface = 0;
        for (i, &a) in cuts.iter().enumerate() {
            while next_surface < surfaces.len() && surfaces[next_surface].0 <= a {
                let (t, k, cell) = surfaces[next_surface];
                let (_, rgb, opacity) = self.isosurfaces[k];
                let (fa, fb) = self.light_factors(&surface_lighting, cell, ray.at(t), ray);
                let reach = (-depth).exp() * opacity;
                (0..3).for_each(|j| color[j] += reach * (fa * rgb[j] + fb));
                depth -= (1.0 - opacity).ln();
                next_surface += 1;
            }
            let Some(&b) = cuts.get(i + 1) else { break };
            let mid = 0.5 * (a + b);
            let here: Vec<&Piece> = pieces.iter().filter(|p| p.t0 < mid && mid < p.t1).collect();
            if here.is_empty() {
                continue;
            }
            // Each piece's lit colour at both ends of the stretch, from inside it (a node may be a step).
            let lit: Vec<(V3, V3)> = here
                .iter()
                .map(|p| {
                    let color_at = |t: f64| self.transfer.color(self.normalise(scalar(p, t)));
                    let (c1, c2, c3) =
                        (color_at(a + 0.25 * (b - a)), color_at(a + 0.5 * (b - a)), color_at(a + 0.75 * (b - a)));
                    let ((sa, oa), (sb, ob)) = (self.piece_factors(p, a, ray), self.piece_factors(p, b, ray));
                    (
                        [0, 1, 2].map(|k| sa * (2.0 * c1[k] - c2[k]) + oa),
                        [0, 1, 2].map(|k| sb * (2.0 * c3[k] - c2[k]) + ob),
                    )
                })
                .collect();
            let tau_sum = |t: f64| here.iter().map(|p| self.tau(scalar(p, t))).sum::<f64>();
            let d0 = depth;
            let integrand = |t: f64| {
                let w = (t - a) / (b - a);
                let e = (-(d0 + gauss3(tau_sum, a, t))).exp();
                let mut out = [0.0; 3];
                for (p, (la, lb)) in here.iter().zip(&lit) {
                    let tau = self.tau(scalar(p, t));
                    (0..3).for_each(|k| out[k] += tau * (la[k] + w * (lb[k] - la[k])) * e);
                }
                out
            };
            let c = integrate(&integrand, a, b, self.tolerance);
            (0..3).for_each(|k| color[k] += c[k]);
            depth += gauss3(tau_sum, a, b);
        }
        [color[0], color[1], color[2], -(-depth).exp_m1()]
    }

    /// The paper's additive model where connected pieces overlap: the ray cut at every end of every piece,
    /// and on each stretch one step of section 2.5 with the colours (emissions) and opacities of the
    /// pieces there added at both ends.
    fn superposed_bunyk(&self, pieces: &[Piece], ray: &Ray) -> [f64; 4] {
        let mut cuts: Vec<f64> = pieces.iter().flat_map(|p| [p.t0, p.t1]).collect();
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let scalar = |p: &Piece, t: f64| p.s0 + (p.s1 - p.s0) * ((t - p.t0) / (p.t1 - p.t0));
        let (mut cc_acc, mut oc_acc) = ([0.0; 3], 0.0);
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let mid = 0.5 * (a + b);
            let (mut c_c, mut c_n, mut o_c, mut o_n) = ([0.0; 3], [0.0; 3], 0.0, 0.0);
            let mut any = false;
            for p in pieces.iter().filter(|p| p.t0 < mid && mid < p.t1) {
                any = true;
                let (ua, ub) = (self.normalise(scalar(p, a)), self.normalise(scalar(p, b)));
                let ((sa, fa), (sb, fb)) = (self.piece_factors(p, a, ray), self.piece_factors(p, b, ray));
                let (ca, cb) = (self.transfer.color(ua), self.transfer.color(ub));
                (0..3).for_each(|k| {
                    c_c[k] += sa * ca[k] + fa;
                    c_n[k] += sb * cb[k] + fb;
                });
                o_c += self.transfer.opacity(ua) / self.unit_distance;
                o_n += self.transfer.opacity(ub) / self.unit_distance;
            }
            if any {
                (cc_acc, oc_acc) = bunyk_update(cc_acc, oc_acc, b - a, c_c, c_n, o_c, o_n);
            }
        }
        [cc_acc[0], cc_acc[1], cc_acc[2], oc_acc]
    }

    /// The pieces cut to the part of the ray on the kept side of every clipping plane (world space).
    fn clip(&self, ray: &Ray, pieces: Vec<Piece>) -> Vec<Piece> {
        if self.clip_planes.is_empty() {
            return pieces;
        }
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for &(point, normal) in &self.clip_planes {
            // normal · (origin + t dir - point) >= 0
            let (a, b) = (dot(normal, ray.dir), dot(normal, sub(ray.origin, point)));
            if a > 0.0 {
                lo = lo.max(-b / a);
            } else if a < 0.0 {
                hi = hi.min(-b / a);
            } else if b < 0.0 {
                return Vec::new();
            }
        }
        pieces
            .into_iter()
            .filter_map(|p| {
                let (t0, t1) = (p.t0.max(lo), p.t1.min(hi));
                if t0 >= t1 {
                    return None;
                }
                let tet = &self.tets[p.cell];
                Some(Piece { t0, t1, s0: tet.scalar_at(ray.at(t0)), s1: tet.scalar_at(ray.at(t1)), cell: p.cell })
            })
            .collect()
    }

    /// The scalar's gradient in cell `c` by central differences of its (linear) interpolant.
    fn gradient(&self, c: usize) -> V3 {
        let tet = &self.tets[c];
        let centre = scale(add(add(tet.p[0], tet.p[1]), add(tet.p[2], tet.p[3])), 0.25);
        let h = norm(sub(tet.p[1], tet.p[0])).max(1e-300) * 1e-3;
        let axis = |k: usize| {
            let mut e = [0.0; 3];
            e[k] = h;
            (tet.scalar_at(add(centre, e)) - tet.scalar_at(sub(centre, e))) / (2.0 * h)
        };
        [axis(0), axis(1), axis(2)]
    }

    /// The normal at `x` in cell `c`: the cell's gradient (flat) or the barycentric interpolation of the
    /// point gradients (smooth).
    pub fn normal(&self, c: usize, x: V3) -> V3 {
        if self.normals == Normals::Flat {
            return self.gradient(c);
        }
        let w = self.tets[c].barycentric(x);
        let mut n = [0.0; 3];
        for (k, &v) in self.cell_points[c].iter().enumerate() {
            n = add(n, scale(self.point_gradients[v], w[k]));
        }
        n
    }

    /// Headlight factors `(scale, offset)` at `x` in cell `c` with `lighting` (no direction: unlit).
    fn light_factors(&self, lighting: &Lighting, c: usize, x: V3, ray: &Ray) -> (f64, f64) {
        if !self.point_data || self.tets[c].flat {
            return (1.0, 0.0);
        }
        let g = self.normal(c, x);
        let n = norm(g);
        if !(n > 0.0) {
            return (1.0, 0.0);
        }
        let cos = (dot(g, ray.forward) / n).abs();
        (lighting.ambient + lighting.diffuse * cos, lighting.specular * cos.powf(lighting.shininess))
    }

    /// Maximum intensity projection: the colour at the largest scalar on the ray, opaque.
    fn mip(&self, pieces: &[Piece]) -> [f64; 4] {
        let max = pieces.iter().flat_map(|p| [p.s0, p.s1]).fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY {
            return [0.0; 4];
        }
        let c = self.transfer.color(self.normalise(max));
        [c[0], c[1], c[2], 1.0]
    }

    /// Where piece `p` meets the isosurfaces (in `(s0, s1]` or `[s1, s0)`), in ray order.
    fn iso_hits(&self, p: &Piece) -> Vec<(f64, usize)> {
        let mut hits: Vec<(f64, usize)> = Vec::new();
        if !self.point_data || p.s0 == p.s1 {
            return hits;
        }
        for (k, &(v, _, _)) in self.isosurfaces.iter().enumerate() {
            if (p.s0 < v && v <= p.s1) || (p.s1 <= v && v < p.s0) {
                hits.push((p.t0 + (v - p.s0) / (p.s1 - p.s0) * (p.t1 - p.t0), k));
            }
        }
        hits.sort_by(|a, b| a.0.total_cmp(&b.0));
        hits
    }

    /// The pieces split at isosurface crossings, each followed by the surfaces it ends on, with the piece
    /// it was cut from.
    fn split_at_surfaces(&self, pieces: &[Piece], ray: &Ray) -> Vec<(Piece, Vec<usize>, Piece)> {
        let mut out = Vec::new();
        for p in pieces {
            let tet = &self.tets[p.cell];
            let mut t = p.t0;
            for (t_iso, k) in self.iso_hits(p) {
                out.push((
                    Piece {
                        t0: t,
                        t1: t_iso,
                        s0: tet.scalar_at(ray.at(t)),
                        s1: tet.scalar_at(ray.at(t_iso)),
                        cell: p.cell,
                    },
                    vec![k],
                    *p,
                ));
                t = t_iso;
            }
            out.push((Piece { t0: t, t1: p.t1, s0: tet.scalar_at(ray.at(t)), s1: p.s1, cell: p.cell }, Vec::new(), *p));
        }
        out
    }

    /// [`Reference::emission_absorption`] with lighting and isosurfaces.
    fn emission_absorption_with(&self, pieces: &[Piece], ray: &Ray) -> [f64; 4] {
        if self.isosurfaces.is_empty() && self.lighting.is_none() {
            return self.emission_absorption(pieces);
        }
        let surface_lighting = self.lighting.unwrap_or_default();
        let (mut color, mut depth) = ([0.0; 3], 0.0);
        for (piece, surfaces, whole) in self.split_at_surfaces(pieces, ray) {
            // The headlight factors at the two ends of the cell's piece, linear in between.
            let ends = match &self.lighting {
                Some(l) => [whole.t0, whole.t1].map(|t| self.light_factors(l, piece.cell, ray.at(t), ray)),
                None => [(1.0, 0.0); 2],
            };
            let factors = |t: f64| {
                let w = if whole.t1 > whole.t0 { (t - whole.t0) / (whole.t1 - whole.t0) } else { 0.0 };
                (ends[0].0 + w * (ends[1].0 - ends[0].0), ends[0].1 + w * (ends[1].1 - ends[0].1))
            };
            let (c, d) = self.emission_absorption_lit(&piece, depth, &factors);
            (0..3).for_each(|k| color[k] += c[k]);
            depth = d;
            for k in surfaces {
                let (_, rgb, opacity) = self.isosurfaces[k];
                let (a, b) = self.light_factors(&surface_lighting, piece.cell, ray.at(piece.t1), ray);
                let reach = (-depth).exp() * opacity;
                (0..3).for_each(|j| color[j] += reach * (a * rgb[j] + b));
                depth -= (1.0 - opacity).ln();
            }
        }
        [color[0], color[1], color[2], -(-depth).exp_m1()]
    }

    /// One piece of the emission-absorption integral with colour lit by `factors(t) = (scale, offset)`,
    /// starting at optical depth `depth`; returns the colour added and the depth after it. On each stretch
    /// between transfer-function nodes the lit colour `scale c + offset` is taken at the two ends and
    /// linear between them.
    fn emission_absorption_lit(&self, p: &Piece, depth: f64, factors: &impl Fn(f64) -> (f64, f64)) -> ([f64; 3], f64) {
        let len = p.t1 - p.t0;
        if !(len > 0.0) {
            return ([0.0; 3], depth);
        }
        let scalar = |t: f64| p.s0 + (p.s1 - p.s0) * ((t - p.t0) / len);
        let (u0, u1) = (self.normalise(p.s0), self.normalise(p.s1));
        let mut cuts = vec![p.t0, p.t1];
        if u0 != u1 {
            for n in self.transfer.node_positions() {
                let f = (n - u0) / (u1 - u0);
                if f > 0.0 && f < 1.0 {
                    cuts.push(p.t0 + f * len);
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        let (mut color, mut depth) = ([0.0; 3], depth);
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b <= a {
                continue;
            }
            let d0 = depth;
            // The colour is linear on the stretch: its values at the ends from inside it (a node may be a
            // step), by extrapolating from interior points.
            let color_at = |t: f64| self.transfer.color(self.normalise(scalar(t)));
            let (q1, q2, q3) = (a + 0.25 * (b - a), a + 0.5 * (b - a), a + 0.75 * (b - a));
            let (c1, c2, c3) = (color_at(q1), color_at(q2), color_at(q3));
            let ((sa, oa), (sb, ob)) = (factors(a), factors(b));
            let lit_a: V3 = [0, 1, 2].map(|k| sa * (2.0 * c1[k] - c2[k]) + oa);
            let lit_b: V3 = [0, 1, 2].map(|k| sb * (2.0 * c3[k] - c2[k]) + ob);
            let integrand = |t: f64| {
                let s = scalar(t);
                let w = (t - a) / (b - a);
                let e = self.tau(s) * (-(d0 + gauss3(|q| self.tau(scalar(q)), a, t))).exp();
                [0, 1, 2].map(|k| (lit_a[k] + w * (lit_b[k] - lit_a[k])) * e)
            };
            let i = integrate(&integrand, a, b, self.tolerance);
            (0..3).for_each(|k| color[k] += i[k]);
            depth += gauss3(|q| self.tau(scalar(q)), a, b);
        }
        (color, depth)
    }

    /// [`Reference::bunyk`] with lighting (isosurfaces are not part of the paper's model).
    fn bunyk_with(&self, pieces: &[Piece], ray: &Ray) -> [f64; 4] {
        let Some(lighting) = &self.lighting else { return self.bunyk(pieces) };
        let (mut cc_acc, mut oc_acc) = ([0.0; 3], 0.0);
        for p in pieces {
            let (a0, b0) = self.light_factors(lighting, p.cell, ray.at(p.t0), ray);
            let (a1, b1) = self.light_factors(lighting, p.cell, ray.at(p.t1), ray);
            let (u0, u1) = (self.normalise(p.s0), self.normalise(p.s1));
            let (c_c, c_n) =
                (self.transfer.color(u0).map(|c| a0 * c + b0), self.transfer.color(u1).map(|c| a1 * c + b1));
            let (o_c, o_n) =
                (self.transfer.opacity(u0) / self.unit_distance, self.transfer.opacity(u1) / self.unit_distance);
            let next = bunyk_update(cc_acc, oc_acc, p.t1 - p.t0, c_c, c_n, o_c, o_n);
            cc_acc = next.0;
            oc_acc = next.1;
        }
        [cc_acc[0], cc_acc[1], cc_acc[2], oc_acc]
    }

    /// `∫ c τ exp(-∫τ)` over the pieces by adaptive quadrature, with the optical depth carried across.
    pub fn emission_absorption(&self, pieces: &[Piece]) -> [f64; 4] {
        let nodes = self.transfer.node_positions();
        let mut depth = 0.0;
        let mut color = [0.0; 3];
        for p in pieces {
            let len = p.t1 - p.t0;
            let scalar = |t: f64| p.s0 + (p.s1 - p.s0) * ((t - p.t0) / len);
            // Cut where the scalar crosses a transfer-function node, so every stretch is smooth.
            let (u0, u1) = (self.normalise(p.s0), self.normalise(p.s1));
            let mut cuts = vec![p.t0, p.t1];
            if u0 != u1 {
                for &n in &nodes {
                    let f = (n - u0) / (u1 - u0);
                    if f > 0.0 && f < 1.0 {
                        cuts.push(p.t0 + f * len);
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            for w in cuts.windows(2) {
                let (a, b) = (w[0], w[1]);
                if b <= a {
                    continue;
                }
                let d0 = depth;
                let integrand = |t: f64| {
                    let s = scalar(t);
                    let tau = self.tau(s);
                    let c = self.transfer.color(self.normalise(s));
                    let e = tau * (-(d0 + gauss3(|q| self.tau(scalar(q)), a, t))).exp();
                    [c[0] * e, c[1] * e, c[2] * e]
                };
                let i = integrate(&integrand, a, b, self.tolerance);
                for k in 0..3 {
                    color[k] += i[k];
                }
                depth += gauss3(|q| self.tau(scalar(q)), a, b);
            }
        }
        [color[0], color[1], color[2], -(-depth).exp_m1()]
    }

    /// The paper's section 2.5, applied to each piece as printed:
    /// `O_n = O_c + ½(o_c + o_n)Δz`,
    /// `C_n = C_c - ½(c_c + c_n)(O_c - 1)Δz - (3c_c o_c + 5c_n o_c + c_c o_n + 3c_n o_n)Δz²/24`.
    pub fn bunyk(&self, pieces: &[Piece]) -> [f64; 4] {
        let (mut cc_acc, mut oc_acc) = ([0.0; 3], 0.0);
        for p in pieces {
            let dz = p.t1 - p.t0;
            let (u0, u1) = (self.normalise(p.s0), self.normalise(p.s1));
            let (c_c, c_n) = (self.transfer.color(u0), self.transfer.color(u1));
            let (o_c, o_n) =
                (self.transfer.opacity(u0) / self.unit_distance, self.transfer.opacity(u1) / self.unit_distance);
            let next = bunyk_update(cc_acc, oc_acc, dz, c_c, c_n, o_c, o_n);
            cc_acc = next.0;
            oc_acc = next.1;
        }
        [cc_acc[0], cc_acc[1], cc_acc[2], oc_acc]
    }

    /// The reference image, row-major from the top-left.
    pub fn render(&self, camera: &Camera, width: u32, height: u32) -> Vec<[f64; 4]> {
        let mut out = Vec::with_capacity((width * height) as usize);
        for py in 0..height {
            for px in 0..width {
                out.push(self.shade(&pixel_ray(camera, width, height, px, py)));
            }
        }
        out
    }
}

/// Each cell's connected piece: cells sharing a face (the same three vertex ids) are joined (union-find).
fn connected_pieces(mesh: &Mesh) -> Vec<usize> {
    fn root(parent: &mut [usize], mut c: usize) -> usize {
        while parent[c] != c {
            parent[c] = parent[parent[c]];
            c = parent[c];
        }
        c
    }
    let mut parent: Vec<usize> = (0..mesh.tets().len()).collect();
    let mut faces: std::collections::HashMap<[u32; 3], usize> = Default::default();
    for (c, tet) in mesh.tets().iter().enumerate() {
        for skip in 0..4 {
            let mut f = [0u32; 3];
            let mut n = 0;
            for (k, &v) in tet.iter().enumerate() {
                if k != skip {
                    f[n] = v;
                    n += 1;
                }
            }
            f.sort_unstable();
            match faces.get(&f) {
                Some(&d) => {
                    let (a, b) = (root(&mut parent, c), root(&mut parent, d));
                    parent[a] = b;
                }
                None => {
                    faces.insert(f, c);
                }
            }
        }
    }
    (0..parent.len()).map(|c| root(&mut parent, c)).collect()
}

/// Point gradients by their definition: at each point, the average of the gradients of the cells around
/// it weighted by their volumes (flat cells and cells with a non-finite gradient left out).
fn reference_point_gradients(tets: &[RefTet], cell_points: &[[usize; 4]], points: usize) -> Vec<V3> {
    let mut weighted = vec![[0.0; 3]; points];
    let mut volume = vec![0.0; points];
    for (tet, vertices) in tets.iter().zip(cell_points) {
        if tet.flat {
            continue;
        }
        // s(x) = Σ s_k λ_k(x); the gradients of λ_1..3 are the rows of the inverse, λ_0 = 1 - λ_1 - λ_2 - λ_3.
        let mut g = [0.0; 3];
        for k in 1..4 {
            g = add(g, scale(tet.inv[k - 1], tet.s[k] - tet.s[0]));
        }
        if g.iter().any(|c| !c.is_finite()) {
            continue;
        }
        for &v in vertices {
            weighted[v] = add(weighted[v], scale(g, tet.det6));
            volume[v] += tet.det6;
        }
    }
    weighted.iter().zip(&volume).map(|(&g, &w)| if w > 0.0 { scale(g, 1.0 / w) } else { [0.0; 3] }).collect()
}

/// One step of the paper's additive model, written from the formula in section 2.5.
pub fn bunyk_update(c_acc: V3, o_acc: f64, dz: f64, c_c: V3, c_n: V3, o_c: f64, o_n: f64) -> (V3, f64) {
    let o = o_acc + 0.5 * (o_c + o_n) * dz;
    let c = [0, 1, 2].map(|k| {
        c_acc[k]
            - 0.5 * (c_c[k] + c_n[k]) * (o_acc - 1.0) * dz
            - (3.0 * c_c[k] * o_c + 5.0 * c_n[k] * o_c + c_c[k] * o_n + 3.0 * c_n[k] * o_n) * dz * dz / 24.0
    });
    (c, o)
}

/// Largest per-channel difference between an engine image and a reference image, with where it is.
#[derive(Clone, Copy, Debug, Default)]
pub struct Diff {
    pub max: f64,
    pub pixel: (u32, u32),
    pub channel: usize,
    pub engine: f64,
    pub reference: f64,
}

pub fn compare(engine: &tetray::image::Image, reference: &[[f64; 4]]) -> Diff {
    let mut d = Diff::default();
    for (i, (e, r)) in engine.pixels.iter().zip(reference).enumerate() {
        for k in 0..4 {
            let err = (e[k] as f64 - r[k]).abs();
            if err > d.max || err.is_nan() {
                d = Diff {
                    max: if err.is_nan() { f64::INFINITY } else { err },
                    pixel: (i as u32 % engine.width, i as u32 / engine.width),
                    channel: k,
                    engine: e[k] as f64,
                    reference: r[k],
                };
            }
        }
    }
    d
}

/// The engine's per-pixel light in f64: the walk's segments through the settings' integrator.
pub fn engine_light(scene: &tetray::Scene, s: &RenderSettings) -> Vec<tetray::integrate::PixelLight> {
    use tetray::frame::Frame;
    use tetray::integrate::{AnyIntegrator, Integrator, PixelLight, Shading};
    use tetray::walk::{walk_pixel, Flow};
    let (scalars, mapping) = scene.mapping(s).expect("mapping");
    let frame = Frame::new(&scene.mesh, &scene.topology, &s.camera, s.size);
    let shading = Shading { transfer: &s.transfer, mapping };
    let integrator = AnyIntegrator::new(s.options.integrator, shading);
    (0..(s.size.width * s.size.height) as usize)
        .map(|p| {
            let mut light = PixelLight::default();
            let report = walk_pixel(&frame, scalars, p, |seg| {
                integrator.add_segment(&mut light, seg);
                Flow::Continue
            });
            assert!(!report.failed, "pixel {p}: the walk failed");
            light
        })
        .collect()
}

/// Renders `settings` again with the one-ray walk ([`tetray::render::WalkMode::OneRay`]) and says how
/// `rendered` (a render with the default walk, eight rays at a time where the CPU has AVX-512) differs
/// from it: the two must agree bit for bit in every pixel and in every ray statistic. `None` if they do.
#[allow(dead_code)]
pub fn differs_from_one_ray(
    scene: &tetray::Scene,
    settings: &tetray::RenderSettings,
    rendered: &tetray::Rendered,
) -> Option<String> {
    let mut one_ray = settings.clone();
    one_ray.options.walk = tetray::render::WalkMode::OneRay;
    let expected = scene.render(&one_ray, Default::default()).expect("one-ray render");
    let bits = |p: &[f32; 4]| p.map(f32::to_bits);
    let differing =
        rendered.image.pixels.iter().zip(&expected.image.pixels).filter(|(a, b)| bits(a) != bits(b)).count();
    if differing > 0 {
        return Some(format!("{differing} pixels differ from the one-ray walk's"));
    }
    (rendered.stats.rays != expected.stats.rays).then(|| {
        format!("ray statistics {:?} against the one-ray walk's {:?}", rendered.stats.rays, expected.stats.rays)
    })
}
