//! Error values. Every message names what was wrong and where, so that a reader or a command line can pass
//! it on unchanged.

use crate::mesh::Association;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum MeshError {
    #[error("the mesh has no cells")]
    Empty,
    #[error("{0} points is more than the 2^32 - 1 a mesh can hold")]
    TooManyPoints(usize),
    #[error("{0} cells is more than the 2^31 a mesh can hold")]
    TooManyCells(usize),
    #[error("point {point} has a non-finite coordinate {coords:?}")]
    NonFinitePoint { point: usize, coords: [f64; 3] },
    #[error("cell {cell} refers to point {index}, but there are only {points} points")]
    IndexOutOfRange { cell: usize, index: u64, points: usize },
    #[error("cell {cell} uses the same point twice: {vertices:?}")]
    RepeatedVertex { cell: usize, vertices: [u32; 4] },
    #[error("field '{name}' has {found} values, but the mesh has {expected} {}s", if *association == Association::Point { "point" } else { "cell" })]
    FieldLength { name: String, association: Association, expected: usize, found: usize },
    #[error("no field named '{name}'; the mesh has {}", if available.is_empty() { "no fields".to_string() } else { available.join(", ") })]
    NoSuchField { name: String, available: Vec<String> },
    #[error("face ({}, {}, {}) is shared by {count} cells ({}); a face can be shared by at most two", .vertices[0], .vertices[1], .vertices[2], cells.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", "))]
    NonManifoldFace { vertices: [u32; 3], count: usize, cells: Vec<u32> },
}
