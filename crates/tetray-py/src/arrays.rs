//! NumPy arrays in and out: one copy straight from the array's buffer (any strides) into the engine's own
//! vectors. The engine owns its points and cells (`Mesh::new` takes `Vec`s), so zero-copy input is not
//! possible; other dtypes are converted by the Python layer before they get here.

use crate::value_error;
use numpy::{Element, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use tetray::cells::DataArray;
use tetray::image::{Background, Image};
use tetray::MeshError;

fn shape_of(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<PyUntypedArray>() {
        Ok(a) => format!("{:?}", a.shape()),
        Err(_) => "not an array".to_string(),
    }
}

fn dtype_of(obj: &Bound<'_, PyAny>) -> String {
    obj.getattr("dtype").and_then(|d| d.str().map(|s| s.to_string())).unwrap_or_else(|_| "unknown".to_string())
}

fn points_typed<T: Element + Copy + Into<f64>>(a: PyReadonlyArray2<'_, T>) -> PyResult<Vec<[f64; 3]>> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(value_error(format!("points must have shape (n, 3), got {:?}", view.shape())));
    }
    // ndarray's `as_slice` is only Some for C order (rust-numpy's would also give Fortran-order memory).
    if let Some(slice) = view.as_slice() {
        return Ok(slice.chunks_exact(3).map(|p| [p[0].into(), p[1].into(), p[2].into()]).collect());
    }
    Ok(view.rows().into_iter().map(|r| [r[0].into(), r[1].into(), r[2].into()]).collect())
}

/// Points from a (n, 3) float64 or float32 array.
pub fn points(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 3]>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
        return points_typed(a);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f32>>() {
        return points_typed(a);
    }
    Err(value_error(format!(
        "points must be a (n, 3) float64 or float32 array, got shape {} of dtype {}",
        shape_of(obj),
        dtype_of(obj)
    )))
}

fn tets_typed<T: Element + Copy + Into<i128>>(a: PyReadonlyArray2<'_, T>, n_points: usize) -> PyResult<Vec<[u32; 4]>> {
    let view = a.as_array();
    if view.ncols() != 4 {
        return Err(value_error(format!("cells must have shape (m, 4) (tetrahedra), got {:?}", view.shape())));
    }
    let mut tets = Vec::with_capacity(view.nrows());
    for (c, row) in view.rows().into_iter().enumerate() {
        let mut tet = [0u32; 4];
        for (k, &v) in row.iter().enumerate() {
            let v: i128 = v.into();
            if v < 0 {
                return Err(value_error(format!("cell {c} refers to point {v}, but point indices cannot be negative")));
            }
            if v >= n_points as i128 {
                // The engine's message (MeshError::IndexOutOfRange), also for indices a u32 cannot hold.
                let e = MeshError::IndexOutOfRange { cell: c, index: v.min(u64::MAX as i128) as u64, points: n_points };
                return Err(value_error(e.to_string()));
            }
            tet[k] = v as u32;
        }
        tets.push(tet);
    }
    Ok(tets)
}

/// Tetrahedra from a (m, 4) int32, int64, uint32 or uint64 array, checked against `n_points`.
pub fn tets(obj: &Bound<'_, PyAny>, n_points: usize) -> PyResult<Vec<[u32; 4]>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, i64>>() {
        return tets_typed(a, n_points);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, i32>>() {
        return tets_typed(a, n_points);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, u32>>() {
        return tets_typed(a, n_points);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, u64>>() {
        return tets_typed(a, n_points);
    }
    Err(value_error(format!(
        "cells must be a (m, 4) integer array (int32, int64, uint32 or uint64), got shape {} of dtype {}",
        shape_of(obj),
        dtype_of(obj)
    )))
}

/// A field's values: one per point or cell, or a vector of three.
pub enum FieldValues {
    Scalar(Vec<f64>),
    Vector(Vec<[f64; 3]>),
}

fn field_typed<'py, T: Element + Copy + Into<f64>>(obj: &Bound<'py, PyAny>) -> Option<PyResult<FieldValues>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'py, T>>() {
        return Some(Ok(FieldValues::Scalar(a.as_array().iter().map(|&v| v.into()).collect())));
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, T>>() {
        let view = a.as_array();
        return Some(match view.ncols() {
            3 => Ok(FieldValues::Vector(
                view.rows().into_iter().map(|r| [r[0].into(), r[1].into(), r[2].into()]).collect(),
            )),
            1 => Ok(FieldValues::Scalar(view.iter().map(|&v| v.into()).collect())),
            _ => Err(value_error(format!(
                "field values must have shape (k,) or (k, 3) (a vector), got {:?}",
                view.shape()
            ))),
        });
    }
    None
}

/// Field values from a float64 or float32 array of shape (k,), (k, 1) or (k, 3).
pub fn field_values(obj: &Bound<'_, PyAny>) -> PyResult<FieldValues> {
    if let Some(r) = field_typed::<f64>(obj) {
        return r;
    }
    if let Some(r) = field_typed::<f32>(obj) {
        return r;
    }
    Err(value_error(format!(
        "field values must be a float64 or float32 array of shape (k,) or (k, 3), got shape {} of dtype {}",
        shape_of(obj),
        dtype_of(obj)
    )))
}

/// A float32 (h, w, 4) array as the engine's image (one copy).
pub fn image(obj: &Bound<'_, PyAny>) -> PyResult<Image> {
    let a = obj.extract::<PyReadonlyArray3<'_, f32>>().map_err(|_| {
        value_error(format!(
            "an image must be a float32 array of shape (h, w, 4), got shape {} of dtype {}",
            shape_of(obj),
            dtype_of(obj)
        ))
    })?;
    let view = a.as_array();
    let (h, w, c) = view.dim();
    if c != 4 || h == 0 || w == 0 || h > u32::MAX as usize || w > u32::MAX as usize {
        return Err(value_error(format!("an image must have shape (h, w, 4) with h, w >= 1, got {:?}", view.shape())));
    }
    let mut image = Image::new(w as u32, h as u32);
    for (pixel, rgba) in image.pixels.iter_mut().zip(view.rows()) {
        *pixel = [rgba[0], rgba[1], rgba[2], rgba[3]];
    }
    Ok(image)
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, z] = parts[..] else { return Err(format!("'{s}' is not R,G,B")) };
    let p =
        |t: &str| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or(format!("'{t}' is not a finite number"));
    Ok([p(x)?, p(y)?, p(z)?])
}

/// What the PNG shows behind the volume: None (black), `(r, g, b)` in [0, 1], "R,G,B" or "transparent"
/// (the CLI's `--background`).
pub fn background(obj: &Bound<'_, PyAny>) -> PyResult<Background> {
    if obj.is_none() {
        return Ok(Background::default());
    }
    let (color, shown) = if let Ok(s) = obj.extract::<String>() {
        if s.eq_ignore_ascii_case("transparent") {
            return Ok(Background::Transparent);
        }
        (parse_vec3(&s).map_err(|e| value_error(format!("background: {e}")))?, s)
    } else if let Ok(c) = obj.extract::<[f64; 3]>() {
        (c, format!("{},{},{}", c[0], c[1], c[2]))
    } else {
        return Err(value_error("background must be (r, g, b) with components in [0, 1], or 'transparent'"));
    };
    if color.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(value_error(format!("background '{shown}' must have components in [0, 1]")));
    }
    Ok(Background::Color(color))
}

/// A field's values as the engine's array (one component, or three for a vector).
pub fn data_array(name: String, values: FieldValues) -> DataArray {
    match values {
        FieldValues::Scalar(values) => DataArray { name, components: 1, values },
        FieldValues::Vector(v) => DataArray { name, components: 3, values: v.into_iter().flatten().collect() },
    }
}

/// Cells in VTK's layout, converted for `tetray::cells::mesh_from_cells`: `(types, offsets, connectivity)`
/// with `offsets` the m + 1 entries from 0 that it takes.
pub type VtkCellArrays = (Vec<u8>, Vec<usize>, Vec<u32>);

/// VTK-style cells from int64 arrays: `types` one per cell, and either `offsets` (m + 1 entries from 0,
/// as VTK 9 and PyVista have them, or m end offsets, as VTU files do) into `connectivity`, or, with
/// `offsets` None, `connectivity` in VTK's flat legacy layout `[n, i0, .., i(n-1), n, ...]` (PyVista's
/// `cells`). Checks what the engine's types cannot hold (types beyond 255, negative offsets and indices,
/// indices beyond 2^32 - 1) and names the cell; the rest is `mesh_from_cells`'s to check.
pub fn vtk_cells(
    types: &[i64],
    offsets: Option<&[i64]>,
    connectivity: &[i64],
    n_points: usize,
) -> Result<VtkCellArrays, String> {
    let m = types.len();
    let mut cell_types = Vec::with_capacity(m);
    for (cell, &t) in types.iter().enumerate() {
        let t = u8::try_from(t).map_err(|_| format!("cell {cell} has cell type {t}, which is not a VTK cell type"))?;
        cell_types.push(t);
    }
    let legacy;
    let (offsets, nodes) = match offsets {
        None => {
            legacy = legacy_cells(connectivity, m)?;
            (legacy.0, &legacy.1[..])
        }
        Some(offsets) => (given_offsets(offsets, m, connectivity.len())?, connectivity),
    };
    for cell in 0..m {
        for &v in &nodes[offsets[cell]..offsets[cell + 1]] {
            if v < 0 {
                return Err(format!("cell {cell} refers to point {v}, but point indices cannot be negative"));
            }
            if v > u32::MAX as i64 {
                return Err(MeshError::IndexOutOfRange { cell, index: v as u64, points: n_points }.to_string());
            }
        }
    }
    // Entries outside every cell's range are never read; clamping keeps the conversion total.
    let nodes = nodes.iter().map(|&v| v.clamp(0, u32::MAX as i64) as u32).collect();
    Ok((cell_types, offsets, nodes))
}

/// The m + 1 offsets from VTK 9's m + 1 (starting at 0) or VTU's m end offsets, each range checked.
fn given_offsets(offsets: &[i64], m: usize, len: usize) -> Result<Vec<usize>, String> {
    let full: Vec<i64> = if offsets.len() == m + 1 {
        if m > 0 && offsets[0] != 0 {
            return Err(format!(
                "offsets has {} entries for {m} cells, so it must start at 0, not {}",
                m + 1,
                offsets[0]
            ));
        }
        offsets.to_vec()
    } else if offsets.len() == m {
        std::iter::once(0).chain(offsets.iter().copied()).collect()
    } else {
        return Err(format!("{} offsets for {m} cells (expected {}, or {m} end offsets)", offsets.len(), m + 1));
    };
    for cell in 0..m {
        let (start, end) = (full[cell], full[cell + 1]);
        if start < 0 || start > end || end > len as i64 {
            return Err(format!("cell {cell} has an invalid offset range {start}..{end} ({len} connectivity entries)"));
        }
    }
    Ok(full.into_iter().map(|o| o as usize).collect())
}

/// The cells of the legacy layout `[n, i0, .., i(n-1), ...]` as offsets and connectivity (the layout with
/// its counts removed), for `m` cells that must use every entry.
fn legacy_cells(cells: &[i64], m: usize) -> Result<(Vec<usize>, Vec<i64>), String> {
    let layout = "VTK's flat layout: n, i0, .., i(n-1) for each cell";
    let mut offsets = Vec::with_capacity(m + 1);
    offsets.push(0);
    let mut nodes = Vec::with_capacity(cells.len().saturating_sub(m));
    let mut pos = 0usize;
    for cell in 0..m {
        let Some(&n) = cells.get(pos) else {
            return Err(format!("cells ends after {cell} cells, but celltypes has {m} ({layout})"));
        };
        let rest = cells.len() - pos - 1;
        if n < 0 || n as u64 > rest as u64 {
            return Err(format!(
                "cell {cell} lists {n} points at cells[{pos}], but only {rest} entries follow ({layout})"
            ));
        }
        nodes.extend_from_slice(&cells[pos + 1..pos + 1 + n as usize]);
        offsets.push(nodes.len());
        pos += 1 + n as usize;
    }
    if pos != cells.len() {
        return Err(format!("cells has {} entries, but its {m} cells take {pos} ({layout})", cells.len()));
    }
    Ok((offsets, nodes))
}
