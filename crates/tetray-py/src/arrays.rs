//! NumPy arrays in and out: one copy straight from the array's buffer (any strides) into the engine's own
//! vectors. The engine owns its points and cells (`Mesh::new` takes `Vec`s), so zero-copy input is not
//! possible; other dtypes are converted by the Python layer before they get here.

use crate::value_error;
use numpy::{Element, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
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
