//! Time series and animation files for `tetray.read_series` and `tetray.animate`: a series opened through
//! `tetray_io::series` (its steps read one at a time, on demand), the transfer function tetray chooses
//! made once for all frames, and the animated PNG / GIF / MP4 writer of `tetray-anim`.

use crate::{errors, interruptible, value_error, Mesh, TransferFunction};
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;
use tetray::defaults::{FieldChoice, TransferRequest};
use tetray_anim::{AnimationFile, OutputFormat};
use tetray_io::series::{Series as EngineSeries, SeriesOptions};

/// The steps of a time series; each step is read when asked for (`read_step`).
#[pyclass(frozen, module = "tetray._tetray")]
pub struct Series {
    inner: EngineSeries,
    spec: PathBuf,
}

#[pymethods]
impl Series {
    /// Opens a series (a `.pvd`, `.pvtu` or `.vtm` file, a pattern `run_*.vtu` or `flow.%04d.vtk`, a
    /// PLOT3D grid with a pattern of Q files, a Gmsh file with several steps, or one mesh file).
    #[staticmethod]
    #[pyo3(signature = (path, q = None, piece = None))]
    fn open(py: Python<'_>, path: PathBuf, q: Option<PathBuf>, piece: Option<usize>) -> PyResult<Series> {
        let options = SeriesOptions { piece, q_file: q.clone() };
        let opened = py.detach(|| EngineSeries::open(&path, &options));
        match opened {
            Ok(inner) => Ok(Series { inner, spec: path }),
            Err(e) => Err(errors::read_error(py, &e, &path, q.as_deref())),
        }
    }

    /// The steps: `(index, time or None, label, [files])` each.
    fn steps(&self) -> Vec<(usize, Option<f64>, String, Vec<PathBuf>)> {
        self.inner.steps().iter().map(|s| (s.index, s.time, s.label.clone(), s.files.clone())).collect()
    }

    /// Reads step `index` (Ctrl-C stops it) and does Prep I on it (`reorder` as `read_mesh`'s).
    #[pyo3(signature = (index, reorder = true))]
    fn read_step(&self, py: Python<'_>, index: usize, reorder: bool) -> PyResult<Mesh> {
        let steps = self.inner.steps().len();
        if index >= steps {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "{}: step {index} is past the last step ({steps} steps)",
                self.spec.display()
            )));
        }
        let start = Instant::now();
        let result = interruptible(py, |cancel| self.inner.read_step(index, cancel))?;
        let elapsed = start.elapsed();
        match result {
            Ok((mesh, report)) => {
                let name = format!("{} (step {})", self.spec.display(), self.inner.steps()[index].label);
                let mut mesh = Mesh::build(py, mesh, Some(name), elapsed, reorder)?;
                mesh.warnings.splice(0..0, report.warnings);
                Ok(mesh)
            }
            Err(e) => Err(errors::read_error(py, &e, &self.spec, None)),
        }
    }

    /// The finite range of field `name` in step `index`, read without Prep I (None when it has no
    /// finite value); raises when the step has no such field.
    fn field_range(&self, py: Python<'_>, index: usize, name: &str) -> PyResult<Option<(f64, f64)>> {
        let result = interruptible(py, |cancel| self.inner.read_step(index, cancel))?;
        let (mesh, _) = result.map_err(|e| errors::read_error(py, &e, &self.spec, None))?;
        let label = &self.inner.steps()[index].label;
        let field =
            mesh.field(name).map_err(|e| value_error(format!("{} (step {label}): {e}", self.spec.display())))?;
        Ok(field.finite_range())
    }
}

/// tetray's transfer function for `scalar` of `mesh` over `range` (None: the field's), as `render`
/// makes it without one (`tetray::defaults::transfer`): returned with the range it maps, so that every
/// frame of an animation can use the same.
#[pyfunction]
#[pyo3(signature = (mesh, scalar, range = None, unit_distance = None))]
pub fn default_transfer(
    py: Python<'_>,
    mesh: &Mesh,
    scalar: String,
    range: Option<(f64, f64)>,
    unit_distance: Option<f64>,
) -> PyResult<(TransferFunction, Option<(f64, f64)>)> {
    let scene = mesh.scene();
    scene.mesh.field(&scalar).map_err(|e| value_error(mesh.prefixed(e)))?;
    let choice = FieldChoice::Field { name: scalar, note: None };
    let request = TransferRequest { range, log: false, colormap: None, unit_distance };
    let file = py
        .detach(|| tetray::defaults::transfer(&scene, &choice, &request))
        .map_err(|e| value_error(mesh.prefixed(e)))?;
    Ok((TransferFunction { inner: file.transfer }, file.range))
}

/// One animated PNG, GIF or MP4 file receiving 8-bit RGBA frames (`tetray-anim`): written aside and
/// renamed into place by `finish`; dropped unfinished, it leaves nothing.
#[pyclass(module = "tetray._tetray")]
pub struct AnimationWriter {
    file: Mutex<Option<AnimationFile>>,
}

fn anim_error(e: tetray_anim::AnimationError) -> PyErr {
    PyOSError::new_err(e.to_string())
}

#[pymethods]
impl AnimationWriter {
    /// `format` is `apng`, `gif` or `mp4`.
    #[new]
    fn new(path: PathBuf, format: &str, width: u32, height: u32, frames: u32, fps: u16) -> PyResult<Self> {
        let format = match OutputFormat::from_name(format) {
            Some(f @ (OutputFormat::Apng | OutputFormat::Gif | OutputFormat::Mp4)) => f,
            _ => return Err(value_error(format!("format '{format}' is not apng, gif or mp4"))),
        };
        let file = AnimationFile::create(&path, format, width, height, frames, fps).map_err(anim_error)?;
        Ok(AnimationWriter { file: Mutex::new(Some(file)) })
    }

    /// Appends a frame: an (height, width, 4) uint8 array.
    fn add_frame(&self, py: Python<'_>, rgba: PyReadonlyArray3<'_, u8>) -> PyResult<()> {
        let shape = rgba.shape();
        if shape[2] != 4 {
            return Err(value_error(format!("a frame is (height, width, 4) RGBA, not {shape:?}")));
        }
        let bytes = rgba.as_slice().map(<[u8]>::to_vec).unwrap_or_else(|_| rgba.as_array().iter().copied().collect());
        let mut guard = self.file.lock().unwrap_or_else(|e| e.into_inner());
        let file = guard.as_mut().ok_or_else(|| value_error("the animation is finished"))?;
        py.detach(|| file.add_frame(&bytes)).map_err(anim_error)
    }

    /// Completes the file and renames it into place; returns its path.
    fn finish(&self, py: Python<'_>) -> PyResult<PathBuf> {
        let file = self.file.lock().unwrap_or_else(|e| e.into_inner()).take();
        let file = file.ok_or_else(|| value_error("the animation is finished"))?;
        py.detach(|| file.finish()).map_err(anim_error)
    }

    /// Drops an unfinished file (its temporary file is removed).
    fn discard(&self) {
        self.file.lock().unwrap_or_else(|e| e.into_inner()).take();
    }
}
