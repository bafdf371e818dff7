//! Conforming splits of VTK cells (pyramids, wedges, hexahedra, voxels, prisms, and their higher-order
//! variants through their corners) into tetrahedra, after Dompierre, Labbé, Vallet & Camarero, *How to
//! subdivide pyramids, prisms and hexahedra into tetrahedra* (IMR 1999).
//!
//! ## The rule
//! A mesh of mixed cells becomes a conforming tetrahedral mesh when every face shared by two cells is cut
//! the same way from both sides. The cut of a face is decided from the **global** vertex ids alone:
//!
//! * a quadrilateral face is cut along the diagonal through its smallest vertex id;
//! * a polygon face (pentagonal and hexagonal prisms) is cut as a fan from its smallest vertex id.
//!
//! Both cells see the same ids, so they cut the face the same way: no crack and no double-covered sliver.
//! The interior of each cell is then filled consistently with those face cuts:
//!
//! * **tetrahedron**: kept as it is, vertex order included;
//! * **pyramid** (2 tets): cut along the base diagonal through the base's smallest vertex;
//! * **wedge** (3 tets): let `m` be the cell's smallest vertex; the tets are `m` joined to the triangles of
//!   the two faces that do not contain `m` (the opposite triangle and the opposite quad, cut by the rule);
//! * **hexahedron** (5 or 6 tets, Dompierre's table): let `m` be the smallest vertex and `o` the opposite
//!   corner. The three faces at `m` are cut through `m`; count how many of the three faces at `o` are cut
//!   through `o`. None: the 5-tet split (the central tet on `m` and its three face-diagonal neighbours, and
//!   the four corner tets). One, two or three: 6 tets, `m` joined to the six triangles of the three faces at
//!   `o`;
//! * **pentagonal / hexagonal prism**: `m` joined to the triangles of every face that does not contain it.
//!
//! Joining the smallest vertex to the faces that avoid it is a *pulling* triangulation; for a convex cell
//! it is always valid, and its faces at `m` are fans from `m`, which is the rule again (`m` is the smallest
//! vertex of every face it is on). So **no configuration needs an interior (Steiner) point**: the cases
//! that do (Schönhardt's twisted prism, where each quad diagonal avoids the others, and the two hexahedron
//! configurations where no vertex carries three diagonals) cannot arise, since the cell's smallest vertex
//! carries the diagonals of all its faces. The split never adds points, and point data is untouched.
//!
//! ## Orientation and order
//! Every tet is oriented like its cell: a cell that is valid in VTK's convention (for wedges, VTK's
//! inverted one: the normal of triangle 0-1-2 points away from 3-4-5) gives tets of positive
//! [`crate::Mesh::signed_volume6`]. Split tets are written with an even permutation that puts their
//! smallest vertex first and the smallest of the other three second, and each cell's tets are sorted,
//! so the result depends only on the cell's vertex ids, not on where its node list starts.
//!
//! ## Degenerate cells
//! Real meshes collapse hexahedra into wedges or pyramids by repeating vertex ids. Such cells (other than
//! tetrahedra) are split by the same rule, and the tets that come out with a repeated vertex, which have no
//! volume, are dropped and counted ([`Split::degenerate_tets`]). A face with two equal neighbouring vertices
//! is a triangle, and either diagonal leaves the same non-degenerate triangle of it, so collapsed cells
//! stay conforming with their neighbours. A tetrahedron that repeats a vertex is an error, as it always
//! was: it is no collapsed shape but a broken cell.
//!
//! ## Higher-order cells
//! Quadratic, triquadratic, Lagrange and Bézier cells list their corner nodes first; they are split through
//! those corners (their mid-edge and face nodes stay in the point list, unused), and counted in
//! [`Split::corner_only`] so that readers can say so.
//!
//! ## Meshes from cells
//! [`mesh_from_cells`] turns points, cells of any VTK type ([`VtkCells`]) and their point and cell arrays
//! ([`DataArray`]) into a [`crate::Mesh`], with the warnings above as sentences: the file readers
//! (`tetray-io`) and the Python bindings both go through it, so a mesh built from arrays renders bit for
//! bit like the same mesh read from a file.

mod unstructured;

pub use unstructured::{
    add_array, count_name, mesh_from_cells, mesh_from_tets, unique_name, CellMesh, CellMeshError, DataArray, VtkCells,
};

use crate::mesh::VertexId;

/// VTK's cell type numbers used here.
pub mod vtk {
    pub const TETRA: u8 = 10;
    pub const VOXEL: u8 = 11;
    pub const HEXAHEDRON: u8 = 12;
    pub const WEDGE: u8 = 13;
    pub const PYRAMID: u8 = 14;
    pub const PENTAGONAL_PRISM: u8 = 15;
    pub const HEXAGONAL_PRISM: u8 = 16;
    pub const QUADRATIC_TETRA: u8 = 24;
    pub const QUADRATIC_HEXAHEDRON: u8 = 25;
    pub const QUADRATIC_WEDGE: u8 = 26;
    pub const QUADRATIC_PYRAMID: u8 = 27;
    pub const TRIQUADRATIC_HEXAHEDRON: u8 = 29;
    pub const QUADRATIC_LINEAR_WEDGE: u8 = 31;
    pub const BIQUADRATIC_QUADRATIC_WEDGE: u8 = 32;
    pub const BIQUADRATIC_QUADRATIC_HEXAHEDRON: u8 = 33;
    pub const TRIQUADRATIC_PYRAMID: u8 = 37;
    pub const POLYHEDRON: u8 = 42;
    pub const LAGRANGE_TETRAHEDRON: u8 = 71;
    pub const LAGRANGE_HEXAHEDRON: u8 = 72;
    pub const LAGRANGE_WEDGE: u8 = 73;
    pub const LAGRANGE_PYRAMID: u8 = 74;
    pub const BEZIER_TETRAHEDRON: u8 = 78;
    pub const BEZIER_HEXAHEDRON: u8 = 79;
    pub const BEZIER_WEDGE: u8 = 80;
    pub const BEZIER_PYRAMID: u8 = 81;
}

/// VTK's name of a cell type and its dimension, or `None` for a number VTK does not define.
pub fn cell_type_info(cell_type: u8) -> Option<(&'static str, u8)> {
    Some(match cell_type {
        0 => ("empty cell", 0),
        1 => ("vertex", 0),
        2 => ("poly-vertex", 0),
        3 => ("line", 1),
        4 => ("poly-line", 1),
        5 => ("triangle", 2),
        6 => ("triangle strip", 2),
        7 => ("polygon", 2),
        8 => ("pixel", 2),
        9 => ("quad", 2),
        10 => ("tetrahedron", 3),
        11 => ("voxel", 3),
        12 => ("hexahedron", 3),
        13 => ("wedge", 3),
        14 => ("pyramid", 3),
        15 => ("pentagonal prism", 3),
        16 => ("hexagonal prism", 3),
        21 => ("quadratic edge", 1),
        22 => ("quadratic triangle", 2),
        23 => ("quadratic quad", 2),
        24 => ("quadratic tetrahedron", 3),
        25 => ("quadratic hexahedron", 3),
        26 => ("quadratic wedge", 3),
        27 => ("quadratic pyramid", 3),
        28 => ("biquadratic quad", 2),
        29 => ("triquadratic hexahedron", 3),
        30 => ("quadratic-linear quad", 2),
        31 => ("quadratic-linear wedge", 3),
        32 => ("biquadratic-quadratic wedge", 3),
        33 => ("biquadratic-quadratic hexahedron", 3),
        34 => ("biquadratic triangle", 2),
        35 => ("cubic line", 1),
        36 => ("quadratic polygon", 2),
        37 => ("triquadratic pyramid", 3),
        41 => ("convex point set", 3),
        42 => ("polyhedron", 3),
        51 => ("parametric curve", 1),
        52 => ("parametric surface", 2),
        53 => ("parametric tri-surface", 2),
        54 => ("parametric quad-surface", 2),
        55 => ("parametric tetrahedron", 3),
        56 => ("parametric hexahedron", 3),
        60 => ("higher-order edge", 1),
        61 => ("higher-order triangle", 2),
        62 => ("higher-order quad", 2),
        63 => ("higher-order polygon", 2),
        64 => ("higher-order tetrahedron", 3),
        65 => ("higher-order wedge", 3),
        66 => ("higher-order pyramid", 3),
        67 => ("higher-order hexahedron", 3),
        68 => ("Lagrange curve", 1),
        69 => ("Lagrange triangle", 2),
        70 => ("Lagrange quadrilateral", 2),
        71 => ("Lagrange tetrahedron", 3),
        72 => ("Lagrange hexahedron", 3),
        73 => ("Lagrange wedge", 3),
        74 => ("Lagrange pyramid", 3),
        75 => ("Bezier curve", 1),
        76 => ("Bezier triangle", 2),
        77 => ("Bezier quadrilateral", 2),
        78 => ("Bezier tetrahedron", 3),
        79 => ("Bezier hexahedron", 3),
        80 => ("Bezier wedge", 3),
        81 => ("Bezier pyramid", 3),
        _ => return None,
    })
}

/// The linear shape a cell is split as.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    Tetrahedron,
    Pyramid,
    Wedge,
    Hexahedron,
    PentagonalPrism,
    HexagonalPrism,
}

impl Shape {
    /// Number of corners.
    pub fn corners(self) -> usize {
        match self {
            Shape::Tetrahedron => 4,
            Shape::Pyramid => 5,
            Shape::Wedge => 6,
            Shape::Hexahedron => 8,
            Shape::PentagonalPrism => 10,
            Shape::HexagonalPrism => 12,
        }
    }

    /// The faces as cycles of local corner indices (VTK order).
    fn faces(self) -> &'static [&'static [usize]] {
        match self {
            Shape::Tetrahedron => &[&[1, 2, 3], &[0, 3, 2], &[0, 1, 3], &[0, 2, 1]],
            Shape::Pyramid => &[&[0, 3, 2, 1], &[0, 1, 4], &[1, 2, 4], &[2, 3, 4], &[3, 0, 4]],
            Shape::Wedge => &[&[0, 1, 2], &[3, 5, 4], &[0, 3, 4, 1], &[1, 4, 5, 2], &[2, 5, 3, 0]],
            Shape::Hexahedron => HEX_FACES,
            Shape::PentagonalPrism => &[
                &[0, 4, 3, 2, 1],
                &[5, 6, 7, 8, 9],
                &[0, 1, 6, 5],
                &[1, 2, 7, 6],
                &[2, 3, 8, 7],
                &[3, 4, 9, 8],
                &[4, 0, 5, 9],
            ],
            Shape::HexagonalPrism => &[
                &[0, 5, 4, 3, 2, 1],
                &[6, 7, 8, 9, 10, 11],
                &[0, 1, 7, 6],
                &[1, 2, 8, 7],
                &[2, 3, 9, 8],
                &[3, 4, 10, 9],
                &[4, 5, 11, 10],
                &[5, 0, 6, 11],
            ],
        }
    }

    /// Integer coordinates of a convex cell of this shape that is valid in VTK's convention; they decide
    /// the orientation of the tets.
    fn reference(self) -> &'static [[i32; 3]] {
        match self {
            Shape::Tetrahedron => &[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
            Shape::Pyramid => &[[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 1, 2]],
            // VTK's wedge: the normal of 0-1-2 (right-hand rule) points away from 3-4-5.
            Shape::Wedge => &[[0, 0, 0], [0, 1, 0], [1, 0, 0], [0, 0, 1], [0, 1, 1], [1, 0, 1]],
            Shape::Hexahedron => &HEX_REF,
            Shape::PentagonalPrism => &[
                [0, 0, 0],
                [2, 0, 0],
                [3, 2, 0],
                [1, 3, 0],
                [-1, 2, 0],
                [0, 0, 1],
                [2, 0, 1],
                [3, 2, 1],
                [1, 3, 1],
                [-1, 2, 1],
            ],
            Shape::HexagonalPrism => &[
                [0, 0, 0],
                [2, 0, 0],
                [3, 2, 0],
                [2, 4, 0],
                [0, 4, 0],
                [-1, 2, 0],
                [0, 0, 1],
                [2, 0, 1],
                [3, 2, 1],
                [2, 4, 1],
                [0, 4, 1],
                [-1, 2, 1],
            ],
        }
    }
}

/// VTK's hexahedron corners: bit 0 of x, y, z in the order 0:(0,0,0) 1:(1,0,0) 2:(1,1,0) 3:(0,1,0), then
/// the same at z = 1.
const HEX_REF: [[i32; 3]; 8] = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]];
const HEX_FACES: &[&[usize]] =
    &[&[0, 4, 7, 3], &[1, 2, 6, 5], &[0, 1, 5, 4], &[3, 7, 6, 2], &[0, 3, 2, 1], &[4, 5, 6, 7]];
/// The corner diagonally opposite each hexahedron corner.
const HEX_OPPOSITE: [usize; 8] = [6, 7, 4, 5, 2, 3, 0, 1];
/// The three edge neighbours of each hexahedron corner.
const HEX_NEIGHBOURS: [[usize; 3]; 8] =
    [[1, 3, 4], [0, 2, 5], [1, 3, 6], [0, 2, 7], [0, 5, 7], [1, 4, 6], [2, 5, 7], [3, 4, 6]];
/// VTK's voxel corner order (x fastest) as hexahedron corners.
const VOXEL_TO_HEX: [usize; 8] = [0, 1, 3, 2, 4, 5, 7, 6];
const IDENTITY: [usize; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];

/// How many nodes a cell type lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeCount {
    Exactly(usize),
    /// Lagrange and Bézier cells: the node count of some order `p >= 1` of this shape.
    AnyOrder(Shape),
}

impl NodeCount {
    /// Whether a cell may list `n` nodes.
    pub fn allows(self, n: usize) -> bool {
        match self {
            NodeCount::Exactly(k) => n == k,
            NodeCount::AnyOrder(shape) => {
                (1..=n).map(|p| order_nodes(shape, p)).take_while(|&k| k <= n).any(|k| k == n)
            }
        }
    }
}

/// Nodes of a Lagrange cell of order `p`.
fn order_nodes(shape: Shape, p: usize) -> usize {
    match shape {
        Shape::Tetrahedron => (p + 1) * (p + 2) * (p + 3) / 6,
        Shape::Hexahedron => (p + 1).pow(3),
        Shape::Wedge => (p + 1) * (p + 1) * (p + 2) / 2,
        Shape::Pyramid => (p + 1) * (p + 2) * (2 * p + 3) / 6,
        Shape::PentagonalPrism | Shape::HexagonalPrism => usize::MAX,
    }
}

/// How a VTK cell type becomes tetrahedra: the shape, how many nodes it lists, and which of them are the
/// shape's corners (in the shape's VTK order).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellKind {
    pub shape: Shape,
    pub nodes: NodeCount,
    /// `corners[k]` is the position, in the cell's node list, of the shape's corner `k`.
    pub corners: &'static [usize],
    /// Split through its corners only (higher-order cells).
    pub corner_only: bool,
}

/// The split of a VTK 3D cell type, or `None` for lower-dimensional cells, unknown numbers and 3D cells
/// that cannot be split (polyhedra, convex point sets, parametric cells).
pub fn cell_kind(cell_type: u8) -> Option<CellKind> {
    use Shape::*;
    let (shape, nodes, corner_only) = match cell_type {
        vtk::TETRA => (Tetrahedron, NodeCount::Exactly(4), false),
        vtk::VOXEL => (Hexahedron, NodeCount::Exactly(8), false),
        vtk::HEXAHEDRON => (Hexahedron, NodeCount::Exactly(8), false),
        vtk::WEDGE => (Wedge, NodeCount::Exactly(6), false),
        vtk::PYRAMID => (Pyramid, NodeCount::Exactly(5), false),
        vtk::PENTAGONAL_PRISM => (PentagonalPrism, NodeCount::Exactly(10), false),
        vtk::HEXAGONAL_PRISM => (HexagonalPrism, NodeCount::Exactly(12), false),
        vtk::QUADRATIC_TETRA => (Tetrahedron, NodeCount::Exactly(10), true),
        vtk::QUADRATIC_HEXAHEDRON => (Hexahedron, NodeCount::Exactly(20), true),
        vtk::QUADRATIC_WEDGE => (Wedge, NodeCount::Exactly(15), true),
        vtk::QUADRATIC_PYRAMID => (Pyramid, NodeCount::Exactly(13), true),
        vtk::TRIQUADRATIC_HEXAHEDRON => (Hexahedron, NodeCount::Exactly(27), true),
        vtk::QUADRATIC_LINEAR_WEDGE => (Wedge, NodeCount::Exactly(12), true),
        vtk::BIQUADRATIC_QUADRATIC_WEDGE => (Wedge, NodeCount::Exactly(18), true),
        vtk::BIQUADRATIC_QUADRATIC_HEXAHEDRON => (Hexahedron, NodeCount::Exactly(24), true),
        vtk::TRIQUADRATIC_PYRAMID => (Pyramid, NodeCount::Exactly(19), true),
        vtk::LAGRANGE_TETRAHEDRON | vtk::BEZIER_TETRAHEDRON => (Tetrahedron, NodeCount::AnyOrder(Tetrahedron), true),
        vtk::LAGRANGE_HEXAHEDRON | vtk::BEZIER_HEXAHEDRON => (Hexahedron, NodeCount::AnyOrder(Hexahedron), true),
        vtk::LAGRANGE_WEDGE | vtk::BEZIER_WEDGE => (Wedge, NodeCount::AnyOrder(Wedge), true),
        vtk::LAGRANGE_PYRAMID | vtk::BEZIER_PYRAMID => (Pyramid, NodeCount::AnyOrder(Pyramid), true),
        _ => return None,
    };
    let corners = if cell_type == vtk::VOXEL { &VOXEL_TO_HEX[..] } else { &IDENTITY[..shape.corners()] };
    Some(CellKind { shape, nodes, corners, corner_only })
}

/// Why cells could not be split. Each names the cell (its index in the input).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CellError {
    #[error("{found} cell offsets for {cells} cells (expected {})", cells + 1)]
    OffsetCount { cells: usize, found: usize },
    #[error("cell {cell} has an invalid offset range {start}..{end}")]
    BadOffsets { cell: usize, start: usize, end: usize },
    #[error("cell {cell} has cell type {cell_type}, which is not a VTK cell type")]
    UnknownType { cell: usize, cell_type: u8 },
    #[error(
        "cell {cell} is a {name} (VTK type {cell_type}): this cell type is not supported; tetrahedra, pyramids, \
         wedges, hexahedra, voxels, pentagonal and hexagonal prisms and their quadratic, Lagrange and Bezier \
         versions can be read"
    )]
    Unsupported { cell: usize, cell_type: u8, name: &'static str },
    #[error("cell {cell} is a {name}, which has {expected} points, but it lists {found}")]
    NodeCount { cell: usize, name: &'static str, expected: String, found: usize },
    #[error("cell {cell} ({name}) uses the same point twice: {vertices:?}")]
    RepeatedVertex { cell: usize, name: &'static str, vertices: [VertexId; 4] },
    #[error("{0} cells is more than the 2^32 - 1 that can be numbered")]
    TooManyCells(usize),
}

impl CellError {
    /// The cell the error is about, if it is about one.
    pub fn cell(&self) -> Option<usize> {
        match self {
            CellError::BadOffsets { cell, .. }
            | CellError::UnknownType { cell, .. }
            | CellError::Unsupported { cell, .. }
            | CellError::NodeCount { cell, .. }
            | CellError::RepeatedVertex { cell, .. } => Some(*cell),
            CellError::OffsetCount { .. } | CellError::TooManyCells(_) => None,
        }
    }
}

/// The tetrahedra of a list of cells.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Split {
    pub tets: Vec<[VertexId; 4]>,
    /// The cell each tet comes from: copy cell data with it.
    pub cell_of_tet: Vec<u32>,
    /// Cells of each VTK type in the input, by ascending type.
    pub cell_counts: Vec<(u8, usize)>,
    /// Cells of dimension 0 to 2, which give no tetrahedra, by type.
    pub skipped: Vec<(u8, usize)>,
    /// Higher-order cells split through their corners, by type.
    pub corner_only: Vec<(u8, usize)>,
    /// Tets with a repeated vertex dropped from collapsed cells.
    pub degenerate_tets: usize,
    /// Cells that lost at least one tet that way.
    pub degenerate_cells: usize,
    /// 3D cells with no tet left (collapsed to a face, an edge or a point).
    pub empty_cells: usize,
}

/// Splits cells given VTK-style: cell `i` has type `cell_types[i]` and the nodes
/// `connectivity[offsets[i]..offsets[i + 1]]` (`offsets` has one more entry than there are cells).
///
/// Cells of dimension below 3 are skipped and counted; unknown types, 3D types that cannot be split and
/// wrong node counts are errors naming the cell. Node ids are not checked against a point count (that is
/// [`crate::Mesh::new`]'s job).
pub fn tetrahedralize(cell_types: &[u8], offsets: &[usize], connectivity: &[VertexId]) -> Result<Split, CellError> {
    let n = cell_types.len();
    if offsets.len() != n + 1 {
        return Err(CellError::OffsetCount { cells: n, found: offsets.len() });
    }
    if n >= u32::MAX as usize {
        return Err(CellError::TooManyCells(n));
    }
    let mut counts = [0usize; 256];
    let mut split = Split::default();
    // A hexahedron gives at most 6 tets from 8 nodes; a guess, not a promise.
    split.tets.reserve(n.min(connectivity.len()));
    split.cell_of_tet.reserve(n.min(connectivity.len()));
    for (i, &cell_type) in cell_types.iter().enumerate() {
        let (start, end) = (offsets[i], offsets[i + 1]);
        let Some(nodes) = (start <= end).then(|| connectivity.get(start..end)).flatten() else {
            return Err(CellError::BadOffsets { cell: i, start, end });
        };
        // Linear tetrahedra, all the cells of many files, pass through without the table look-ups below
        // (the same checks, the same result).
        if let (vtk::TETRA, &[a, b, c, d]) = (cell_type, nodes) {
            let tet = [a, b, c, d];
            if has_repeat(&tet) {
                return Err(CellError::RepeatedVertex { cell: i, name: "tetrahedron", vertices: tet });
            }
            counts[vtk::TETRA as usize] += 1;
            split.tets.push(tet);
            split.cell_of_tet.push(i as u32);
            continue;
        }
        let Some((name, dimension)) = cell_type_info(cell_type) else {
            return Err(CellError::UnknownType { cell: i, cell_type });
        };
        counts[cell_type as usize] += 1;
        if dimension < 3 {
            continue;
        }
        let Some(kind) = cell_kind(cell_type) else {
            return Err(CellError::Unsupported { cell: i, cell_type, name });
        };
        if !kind.nodes.allows(nodes.len()) {
            let expected = match kind.nodes {
                NodeCount::Exactly(k) => k.to_string(),
                NodeCount::AnyOrder(shape) => {
                    let sizes: Vec<String> = (1..=4).map(|p| order_nodes(shape, p).to_string()).collect();
                    format!("{} (orders 1 to 4) or more", sizes.join(", "))
                }
            };
            return Err(CellError::NodeCount { cell: i, name, expected, found: nodes.len() });
        }
        let before = split.tets.len();
        if kind.shape == Shape::Tetrahedron {
            let tet = [nodes[0], nodes[1], nodes[2], nodes[3]];
            if has_repeat(&tet) {
                return Err(CellError::RepeatedVertex { cell: i, name, vertices: tet });
            }
            split.tets.push(tet);
        } else {
            let mut corners = [0; 12];
            for (k, &c) in kind.corners.iter().enumerate() {
                corners[k] = nodes[c];
            }
            let dropped = split_shape(kind.shape, &corners[..kind.shape.corners()], &mut split.tets);
            if dropped > 0 {
                split.degenerate_tets += dropped;
                split.degenerate_cells += 1;
            }
            if split.tets.len() == before {
                split.empty_cells += 1;
            }
        }
        split.cell_of_tet.resize(split.tets.len(), i as u32);
    }
    for (t, &count) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
        let t = t as u8;
        split.cell_counts.push((t, count));
        if cell_type_info(t).is_some_and(|(_, d)| d < 3) {
            split.skipped.push((t, count));
        } else if cell_kind(t).is_some_and(|k| k.corner_only) {
            split.corner_only.push((t, count));
        }
    }
    Ok(split)
}

fn has_repeat(tet: &[VertexId; 4]) -> bool {
    (0..4).any(|a| (a + 1..4).any(|b| tet[a] == tet[b]))
}

/// Splits one cell of `shape` given its corner ids (in the shape's VTK order), appending its tets to
/// `out` (oriented like the cell, canonically ordered, sorted) and returning how many tets with a
/// repeated vertex were dropped. A tetrahedron is appended as it is.
///
/// # Panics
/// If `corners` does not have `shape.corners()` entries.
pub fn split_shape(shape: Shape, corners: &[VertexId], out: &mut Vec<[VertexId; 4]>) -> usize {
    assert_eq!(corners.len(), shape.corners(), "{shape:?} has {} corners", shape.corners());
    if shape == Shape::Tetrahedron {
        out.push([corners[0], corners[1], corners[2], corners[3]]);
        return 0;
    }
    let start = out.len();
    let mut emitter = Emitter { v: corners, reference: shape.reference(), out, dropped: 0 };
    let m = min_corner(corners);
    if shape == Shape::Hexahedron && hex_far_diagonals_through_opposite(corners, m) == 0 {
        // Dompierre's 5-tet case: every face diagonal joins corners of m's parity class.
        let (mut class, mut k) = ([0; 4], 0);
        for c in 0..8 {
            if parity(c) == parity(m) {
                class[k] = c;
                k += 1;
            } else {
                let [a, b, d] = HEX_NEIGHBOURS[c];
                emitter.emit([c, a, b, d]);
            }
        }
        emitter.emit(class);
    } else {
        for face in shape.faces().iter().filter(|f| !f.contains(&m)) {
            let k = face_min(corners, face);
            for j in 1..face.len() - 1 {
                emitter.emit([m, face[k], face[(k + j) % face.len()], face[(k + j + 1) % face.len()]]);
            }
        }
    }
    let dropped = emitter.dropped;
    out[start..].sort_unstable();
    dropped
}

/// The 5 or 6 tets of a hexahedron (VTK corner order), as [`split_shape`] gives them.
pub fn split_hexahedron(corners: [VertexId; 8]) -> Vec<[VertexId; 4]> {
    let mut out = Vec::with_capacity(6);
    split_shape(Shape::Hexahedron, &corners, &mut out);
    out
}

/// The 3 tets of a wedge (VTK corner order), as [`split_shape`] gives them.
pub fn split_wedge(corners: [VertexId; 6]) -> Vec<[VertexId; 4]> {
    let mut out = Vec::with_capacity(3);
    split_shape(Shape::Wedge, &corners, &mut out);
    out
}

/// The 2 tets of a pyramid (VTK corner order), as [`split_shape`] gives them.
pub fn split_pyramid(corners: [VertexId; 5]) -> Vec<[VertexId; 4]> {
    let mut out = Vec::with_capacity(2);
    split_shape(Shape::Pyramid, &corners, &mut out);
    out
}

fn parity(c: usize) -> i32 {
    HEX_REF[c].iter().sum::<i32>() & 1
}

/// The corner with the smallest id (the first such on ties).
fn min_corner(v: &[VertexId]) -> usize {
    (0..v.len()).fold(0, |best, k| if v[k] < v[best] { k } else { best })
}

/// The index in `face` of its corner with the smallest id (the first such on ties).
fn face_min(v: &[VertexId], face: &[usize]) -> usize {
    (0..face.len()).fold(0, |best, k| if v[face[k]] < v[face[best]] { k } else { best })
}

/// How many of the three faces at the corner opposite `m` the rule cuts through that corner.
fn hex_far_diagonals_through_opposite(v: &[VertexId], m: usize) -> usize {
    let o = HEX_OPPOSITE[m];
    HEX_FACES
        .iter()
        .filter(|f| f.contains(&o))
        .filter(|f| {
            let k = face_min(v, f);
            f[k] == o || f[(k + 2) % 4] == o
        })
        .count()
}

struct Emitter<'a> {
    v: &'a [VertexId],
    reference: &'static [[i32; 3]],
    out: &'a mut Vec<[VertexId; 4]>,
    dropped: usize,
}

impl Emitter<'_> {
    /// Appends the tet of local corners `t`, oriented by the reference cell and canonically ordered, or
    /// counts it as dropped when it repeats a vertex id.
    fn emit(&mut self, mut t: [usize; 4]) {
        let p = t.map(|c| self.reference[c]);
        let sub = |a: [i32; 3], b: [i32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let (a, b, c) = (sub(p[1], p[0]), sub(p[2], p[0]), sub(p[3], p[0]));
        let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
        debug_assert!(det != 0, "flat reference tet {t:?}");
        if det < 0 {
            t.swap(2, 3);
        }
        let tet = t.map(|c| self.v[c]);
        if has_repeat(&tet) {
            self.dropped += 1;
        } else {
            self.out.push(canonical(tet));
        }
    }
}

/// The even permutation of `t` that puts its smallest id first and the smallest of the other three
/// second: the same tet with the same orientation, written one way only.
pub fn canonical(t: [VertexId; 4]) -> [VertexId; 4] {
    let [a, b, c, d] = t;
    let first = (0..4).min_by_key(|&k| t[k]).unwrap_or(0);
    // The even permutations that bring position `first` to the front.
    let [x, p, q, r] = match first {
        0 => [a, b, c, d],
        1 => [b, a, d, c],
        2 => [c, d, a, b],
        _ => [d, c, b, a],
    };
    // Cyclic rotations of the last three are even too.
    if p <= q && p <= r {
        [x, p, q, r]
    } else if q <= p && q <= r {
        [x, q, r, p]
    } else {
        [x, r, p, q]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume6(points: &[[f64; 3]], t: [u32; 4]) -> f64 {
        let p = t.map(|v| points[v as usize]);
        let s = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let (a, b, c) = (s(p[1], p[0]), s(p[2], p[0]), s(p[3], p[0]));
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    }

    /// All permutations of 0..n (Heap's algorithm).
    fn permutations(n: usize) -> Vec<Vec<u32>> {
        fn go(k: usize, a: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
            if k == 1 {
                out.push(a.clone());
                return;
            }
            for i in 0..k {
                go(k - 1, a, out);
                let j = if k % 2 == 0 { i } else { 0 };
                a.swap(j, k - 1);
            }
        }
        let mut out = Vec::new();
        go(n, &mut (0..n as u32).collect(), &mut out);
        out
    }

    /// Splits the reference cell under every numbering of its corners: the tets are positive, fill the
    /// cell's volume, and cut every face by the rule (each face's triangles are the rule's).
    fn check_every_numbering(shape: Shape, tets_expected: &[usize]) {
        let reference = shape.reference();
        let points: Vec<[f64; 3]> = reference.iter().map(|p| p.map(f64::from)).collect();
        let mut volume_cell = 0.0;
        // The cell volume: pull from corner 0 with the plain fan rule (valid for the convex reference).
        for face in shape.faces().iter().filter(|f| !f.contains(&0)) {
            for j in 1..face.len() - 1 {
                volume_cell += volume6(&points, [0, face[0], face[j], face[j + 1]].map(|c| c as u32)).abs();
            }
        }
        let mut seen_counts = std::collections::BTreeSet::new();
        let n = shape.corners();
        let numberings: Vec<Vec<u32>> = if n <= 8 {
            permutations(n)
        } else {
            // A deterministic sample for the prisms.
            let mut state = 0x2545f4914f6cdd1du64;
            (0..3000)
                .map(|_| {
                    let mut p: Vec<u32> = (0..n as u32).collect();
                    for i in (1..n).rev() {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        p.swap(i, (state % (i as u64 + 1)) as usize);
                    }
                    p
                })
                .collect()
        };
        for ids in numberings {
            // Global point id ids[k] sits at reference corner k.
            let mut global_points = vec![[0.0; 3]; n];
            for (k, &id) in ids.iter().enumerate() {
                global_points[id as usize] = points[k];
            }
            let mut tets = Vec::new();
            assert_eq!(split_shape(shape, &ids, &mut tets), 0);
            seen_counts.insert(tets.len());
            let total: f64 = tets.iter().map(|&t| volume6(&global_points, t)).sum();
            assert!(tets.iter().all(|&t| volume6(&global_points, t) > 0.0), "{shape:?} {ids:?}: {tets:?}");
            assert!((total - volume_cell).abs() < 1e-9, "{shape:?} {ids:?}: volume {total} != {volume_cell}");
            // Faces: the triangles of tets on each cell face are the rule's triangles.
            for face in shape.faces() {
                let g: Vec<u32> = face.iter().map(|&c| ids[c]).collect();
                let k = (0..g.len()).min_by_key(|&k| g[k]).unwrap();
                let mut want: Vec<[u32; 3]> = (1..g.len() - 1)
                    .map(|j| {
                        let mut t = [g[k], g[(k + j) % g.len()], g[(k + j + 1) % g.len()]];
                        t.sort_unstable();
                        t
                    })
                    .collect();
                want.sort_unstable();
                let on_face = |t: &[u32; 3]| t.iter().all(|v| g.contains(v));
                let mut got: Vec<[u32; 3]> = tets
                    .iter()
                    .flat_map(|t| [[t[1], t[2], t[3]], [t[0], t[2], t[3]], [t[0], t[1], t[3]], [t[0], t[1], t[2]]])
                    .map(|mut t| {
                        t.sort_unstable();
                        t
                    })
                    // Three corners of a face of a convex cell span a triangle in that face.
                    .filter(on_face)
                    .collect();
                got.sort_unstable();
                got.dedup();
                assert_eq!(got, want, "{shape:?} {ids:?}: face {face:?} is not cut by the rule");
            }
        }
        assert_eq!(seen_counts.into_iter().collect::<Vec<_>>(), tets_expected, "{shape:?}");
    }

    #[test]
    fn every_numbering_of_every_shape_splits_validly_and_by_the_rule() {
        check_every_numbering(Shape::Pyramid, &[2]);
        check_every_numbering(Shape::Wedge, &[3]);
        check_every_numbering(Shape::Hexahedron, &[5, 6]);
        check_every_numbering(Shape::PentagonalPrism, &[9]);
        check_every_numbering(Shape::HexagonalPrism, &[12]);
    }

    #[test]
    fn canonical_order_keeps_orientation() {
        let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for p in permutations(4) {
            let t = [p[0], p[1], p[2], p[3]];
            let c = canonical(t);
            assert_eq!(c[0], 0);
            assert_eq!(c[1], 1);
            assert_eq!(volume6(&points, t).signum(), volume6(&points, c).signum(), "{t:?} -> {c:?}");
        }
    }

    #[test]
    fn collapsed_hexahedra_drop_their_flat_tets() {
        // A hex with its back face (3, 2, 6, 7) collapsed onto edge 2-6: a wedge.
        let points =
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
        for p in permutations(6) {
            let id = |k: usize| p[k];
            let hex = [id(0), id(1), id(2), id(2), id(3), id(4), id(5), id(5)];
            let mut global = vec![[0.0; 3]; 6];
            for k in 0..6 {
                global[p[k] as usize] = points[k];
            }
            let mut tets = Vec::new();
            let dropped = split_shape(Shape::Hexahedron, &hex, &mut tets);
            assert!(dropped > 0);
            let total: f64 = tets.iter().map(|&t| volume6(&global, t)).sum();
            assert!(tets.iter().all(|&t| volume6(&global, t) > 0.0), "{hex:?}: {tets:?}");
            assert!((total - 3.0).abs() < 1e-12, "{hex:?}: 6 x volume {total}");
            assert_eq!(tets.len(), 3);
        }
    }

    /// `cell(ids)` lists a collapsed cell's corners given the ids of its distinct points, and 6 x its
    /// volume; under every numbering the tets left are positive and fill that volume.
    fn check_collapse(shape: Shape, points: &[[f64; 3]], cell: impl Fn(&[u32]) -> (Vec<u32>, f64)) {
        for p in permutations(points.len()) {
            let mut global = vec![[0.0; 3]; points.len()];
            for (k, &id) in p.iter().enumerate() {
                global[id as usize] = points[k];
            }
            let (corners, volume6_expected) = cell(&p);
            let mut tets = Vec::new();
            let dropped = split_shape(shape, &corners, &mut tets);
            assert!(dropped > 0, "{corners:?}");
            let total: f64 = tets.iter().map(|&t| volume6(&global, t)).sum();
            // A warped face can make a tet flat, never inverted.
            assert!(tets.iter().all(|&t| volume6(&global, t) >= 0.0), "{corners:?}: {tets:?}");
            assert!((total - volume6_expected).abs() < 1e-12, "{corners:?}: 6 x volume {total}");
        }
    }

    #[test]
    fn collapsed_cells_of_every_kind_stay_valid() {
        // Hexahedron with its top face collapsed to a point: a pyramid of volume 1/3.
        let pyramid = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 1.0]];
        check_collapse(Shape::Hexahedron, &pyramid, |p| (vec![p[0], p[1], p[2], p[3], p[4], p[4], p[4], p[4]], 2.0));
        // Wedge with its top triangle collapsed to a point, pyramid with its base edge 2-3 collapsed: tets.
        let tet = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        check_collapse(Shape::Wedge, &tet, |p| (vec![p[0], p[1], p[2], p[3], p[3], p[3]], 1.0));
        let tet = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 2.0, 0.0], [1.0, 1.0, 2.0]];
        check_collapse(Shape::Pyramid, &tet, |p| (vec![p[0], p[1], p[2], p[2], p[3]], 8.0));
        // Hexahedron with corner 4 moved onto corner 0: its top face 0-5-6-7 is warped, and the rule's
        // diagonal decides the shape: 5-7 gives the convex hull (the cube less a corner tet, 6 x volume 5),
        // 0-6 folds the face in (less the tet 0-5-6-7 as well, 6 x volume 4).
        let cube_less_corner = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        check_collapse(Shape::Hexahedron, &cube_less_corner, |p| {
            let top = [p[0], p[4], p[5], p[6]];
            let k = (0..4).min_by_key(|&k| top[k]).unwrap();
            (vec![p[0], p[1], p[2], p[3], p[0], p[4], p[5], p[6]], if k % 2 == 0 { 4.0 } else { 5.0 })
        });
    }

    #[test]
    fn tetrahedralize_counts_skips_and_refuses() {
        let types = [vtk::HEXAHEDRON, 5, vtk::VOXEL, vtk::QUADRATIC_TETRA];
        let mut connectivity: Vec<u32> = (0..8).collect();
        connectivity.extend([0, 1, 2]);
        connectivity.extend(0..8);
        connectivity.extend(0..10);
        let offsets = [0, 8, 11, 19, 29];
        let split = tetrahedralize(&types, &offsets, &connectivity).unwrap();
        assert_eq!(split.cell_counts, vec![(5, 1), (11, 1), (12, 1), (24, 1)]);
        assert_eq!(split.skipped, vec![(5, 1)]);
        assert_eq!(split.corner_only, vec![(24, 1)]);
        assert_eq!(split.tets.len(), split.cell_of_tet.len());
        assert_eq!(*split.cell_of_tet.last().unwrap(), 3);
        assert_eq!(split.tets.last(), Some(&[0, 1, 2, 3]));
        assert_eq!(split.cell_of_tet.iter().filter(|&&c| c == 1).count(), 0);

        let e = tetrahedralize(&[vtk::POLYHEDRON], &[0, 4], &[0, 1, 2, 3]).unwrap_err();
        assert!(e.to_string().starts_with("cell 0 is a polyhedron (VTK type 42): this cell type is not supported"));
        let e = tetrahedralize(&[vtk::WEDGE], &[0, 4], &[0, 1, 2, 3]).unwrap_err();
        assert_eq!(e.to_string(), "cell 0 is a wedge, which has 6 points, but it lists 4");
        let e = tetrahedralize(&[vtk::TETRA], &[0, 4], &[0, 1, 1, 3]).unwrap_err();
        assert_eq!(e.to_string(), "cell 0 (tetrahedron) uses the same point twice: [0, 1, 1, 3]");
        let e = tetrahedralize(&[99], &[0, 4], &[0, 1, 2, 3]).unwrap_err();
        assert_eq!(e.cell(), Some(0));
        let e = tetrahedralize(&[vtk::TETRA], &[0, 5], &[0, 1, 2, 3]).unwrap_err();
        assert_eq!(e.to_string(), "cell 0 has an invalid offset range 0..5");
        // A hex collapsed to a point leaves nothing.
        let split = tetrahedralize(&[vtk::HEXAHEDRON], &[0, 8], &[4; 8]).unwrap();
        assert_eq!((split.tets.len(), split.empty_cells, split.degenerate_cells), (0, 1, 1));
        // Lagrange hexahedra of order 2 (27 nodes) split through their corners; 26 nodes is no order.
        let nodes: Vec<u32> = (0..27).collect();
        assert_eq!(tetrahedralize(&[vtk::LAGRANGE_HEXAHEDRON], &[0, 27], &nodes).unwrap().corner_only, vec![(72, 1)]);
        let e = tetrahedralize(&[vtk::LAGRANGE_HEXAHEDRON], &[0, 26], &nodes).unwrap_err();
        assert!(e.to_string().contains("which has 8, 27, 64, 125 (orders 1 to 4) or more points"), "{e}");
    }
}
