//! # tetray-py: the native module `tetray._tetray`
//!
//! Thin PyO3 bindings of the engine (`tetray`), the readers (`tetray-io`) and the viewer's session
//! (`tetray-view`, without its server: the notebook widget). The public Python API is the
//! pure-Python package `tetray` (in `python/tetray`), which wraps these classes and functions; this module
//! only converts NumPy arrays to and from the engine's types, maps errors onto Python exceptions with the
//! command line's messages, and runs renders with the GIL released.
//!
//! Policy that the command line applies on top of the engine is reproduced here, so that an image from
//! Python equals the CLI's bit for bit: the field `density` is the default when the mesh has one, error
//! messages about a mesh read from a file start with the file's name.

mod anim;
mod arrays;
mod errors;
mod render;
mod view;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tetray::camera::{Camera as EngineCamera, Orbit, Projection};
use tetray::cells::{add_array, mesh_from_cells, DataArray, VtkCells};
use tetray::mesh::Bounds;
use tetray::reorder::Reordering;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction as EngineTransfer};
use tetray::{Association, Field, Mesh as EngineMesh, MeshError, PrepError, Scene};

pub(crate) fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Runs `work` without the GIL on a scoped thread, handing it a cancel flag, while this thread checks
/// Python's signals every 20 ms (as rendering does): an exception there (Ctrl-C's KeyboardInterrupt) sets
/// the flag, and is raised once `work` has stopped.
pub(crate) fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
    use std::sync::mpsc::{self, RecvTimeoutError};
    let flag = AtomicBool::new(false);
    let (result, py_error) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<()>();
            let flag = &flag;
            let worker = s.spawn(move || {
                let result = work(flag);
                let _ = tx.send(());
                result
            });
            let mut py_error: Option<PyErr> = None;
            loop {
                let finished = !matches!(rx.recv_timeout(Duration::from_millis(20)), Err(RecvTimeoutError::Timeout));
                if py_error.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        flag.store(true, Ordering::Relaxed);
                        py_error = Some(e);
                    }
                }
                if finished {
                    break;
                }
            }
            (worker.join(), py_error)
        })
    });
    if let Some(e) = py_error {
        return Err(e);
    }
    result.map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("tetray panicked while reading or in Prep I"))
}

/// A validated tetrahedral mesh with its face connectivity (Prep I is done on construction).
///
/// Built by `Mesh.from_arrays`, `read_mesh` or `Mesh.default_dataset`; the Python class `tetray.Mesh`
/// wraps it.
#[pyclass(frozen, module = "tetray._tetray")]
pub struct Mesh {
    /// Renders in flight hold their own `Arc`; `add_field` swaps in a new scene (same topology).
    scene: Mutex<Arc<Scene>>,
    /// What error messages call the mesh (the file name, as the CLI does), if anything.
    name: Option<String>,
    read_time: Duration,
    /// The spatial renumbering Prep I applied (as the CLI does by default), if any: the engine holds the
    /// mesh in the new order, Python sees the order it gave. `points[new] = old`, `cells[new] = old`.
    order: Option<Reordering>,
    /// What reading and Prep I warned of (skipped or corner-only cells, dropped flat cells, ...), one
    /// message each without the file's name; renders report them in their statistics.
    warnings: Vec<String>,
}

impl Mesh {
    pub(crate) fn scene(&self) -> Arc<Scene> {
        self.scene.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// `NAME: message` for meshes with a name, as the CLI prefixes errors with the file.
    pub(crate) fn prefixed(&self, message: impl std::fmt::Display) -> String {
        match &self.name {
            Some(name) => format!("{name}: {message}"),
            None => message.to_string(),
        }
    }

    fn build(
        py: Python<'_>,
        mesh: EngineMesh,
        name: Option<String>,
        read_time: Duration,
        reorder: bool,
    ) -> PyResult<Mesh> {
        // Prep I, its memory checked first (MemoryError with the figures), stopped part-way by Ctrl-C.
        let built = interruptible(py, |cancel| Scene::prepare(mesh, reorder, Some(cancel)))?;
        let (scene, order) = built.map_err(|e| {
            let message = match &name {
                Some(n) => format!("{n}: {e}"),
                None => e.to_string(),
            };
            match e {
                PrepError::Memory(_) => pyo3::exceptions::PyMemoryError::new_err(message),
                PrepError::Cancelled(_) => errors::Cancelled::new_err(message),
                PrepError::Mesh(_) => value_error(message),
            }
        })?;
        let warnings = scene.dropped_cells_warning().into_iter().collect();
        Ok(Mesh { scene: Mutex::new(Arc::new(scene)), name, read_time, order, warnings })
    }

    /// Values per point or per cell of the engine's order, in the order the mesh was given.
    fn to_given_order(&self, association: Association, values: &[f64]) -> Vec<f64> {
        let Some(order) = &self.order else { return values.to_vec() };
        let new_to_old = match association {
            Association::Point => &order.points,
            Association::Cell => &order.cells,
        };
        let mut out = vec![0.0; values.len()];
        for (&old, &v) in new_to_old.iter().zip(values) {
            out[old as usize] = v;
        }
        out
    }

    /// Values given in the mesh's original order, in the engine's.
    fn to_engine_order(&self, association: Association, values: Vec<f64>) -> Vec<f64> {
        let Some(order) = &self.order else { return values };
        let new_to_old = match association {
            Association::Point => &order.points,
            Association::Cell => &order.cells,
        };
        // A wrong length is left for the engine to report.
        if values.len() != new_to_old.len() {
            return values;
        }
        new_to_old.iter().map(|&old| values[old as usize]).collect()
    }
}

fn association_name(association: Association) -> &'static str {
    match association {
        Association::Point => "point",
        Association::Cell => "cell",
    }
}

fn parse_association(s: &str) -> PyResult<Association> {
    match s {
        "point" => Ok(Association::Point),
        "cell" => Ok(Association::Cell),
        _ => Err(value_error(format!("association must be 'point' or 'cell', not '{s}'"))),
    }
}

/// `(name, "point" | "cell", values)` from Python as the engine's arrays, with their association.
fn field_arrays(fields: &[(String, String, Bound<'_, PyAny>)]) -> PyResult<Vec<(Association, DataArray)>> {
    fields
        .iter()
        .map(|(name, association, values)| {
            Ok((parse_association(association)?, arrays::data_array(name.clone(), arrays::field_values(values)?)))
        })
        .collect()
}

#[pymethods]
impl Mesh {
    /// Builds a mesh from NumPy arrays: `points` (n, 3) float64 or float32, `cells` (m, 4) of int32,
    /// int64, uint32 or uint64 (any strides), and `fields` a list of `(name, "point" | "cell", values)`
    /// with values of shape (k,) or (k, 3) (a vector: magnitude plus `_x`, `_y`, `_z`). Raises ValueError
    /// with the engine's message for invalid input.
    #[staticmethod]
    #[pyo3(signature = (points, cells, fields = Vec::new(), name = None, reorder = true))]
    fn from_arrays(
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        cells: &Bound<'_, PyAny>,
        fields: Vec<(String, String, Bound<'_, PyAny>)>,
        name: Option<String>,
        reorder: bool,
    ) -> PyResult<Mesh> {
        let points = arrays::points(points)?;
        let tets = arrays::tets(cells, points.len())?;
        let converted = field_arrays(&fields)?;
        let mesh = py.detach(move || -> Result<EngineMesh, MeshError> {
            let mut mesh = EngineMesh::new(points, tets)?;
            let mut names = HashSet::new();
            // Arrays of 1 or 3 components only (field_values), so there is nothing to warn about.
            let mut warnings = Vec::new();
            for (association, array) in converted {
                add_array(&mut mesh, array, association, &mut names, &mut warnings)?;
            }
            Ok(mesh)
        });
        let mesh = mesh.map_err(|e| value_error(e.to_string()))?;
        Mesh::build(py, mesh, name, Duration::ZERO, reorder)
    }

    /// Builds a mesh from cells of any VTK type, by the readers' own conversion
    /// (`tetray::cells::mesh_from_cells`): `cell_types` one int64 per cell, and `offsets` (m + 1 from 0, or
    /// m end offsets) into `connectivity`, or with `offsets` None, `connectivity` in VTK's flat legacy
    /// layout `[n, i0, .., n, ...]`; `fields` as `from_arrays` takes them, cell values one per given cell.
    /// Returns the mesh and the conversion's warnings (skipped, corner-only and collapsed cells).
    /// ValueError names the cell, prefixed with `name` when there is one.
    #[staticmethod]
    #[pyo3(signature = (points, cell_types, offsets, connectivity, fields = Vec::new(), name = None, reorder = true))]
    #[allow(clippy::too_many_arguments)]
    fn from_cells(
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        cell_types: PyReadonlyArray1<'_, i64>,
        offsets: Option<PyReadonlyArray1<'_, i64>>,
        connectivity: PyReadonlyArray1<'_, i64>,
        fields: Vec<(String, String, Bound<'_, PyAny>)>,
        name: Option<String>,
        reorder: bool,
    ) -> PyResult<(Mesh, Vec<String>)> {
        let prefixed = |message: String| match &name {
            Some(n) => value_error(format!("{n}: {message}")),
            None => value_error(message),
        };
        let points = arrays::points(points)?;
        let (types, offsets, connectivity) = arrays::vtk_cells(
            cell_types.as_slice()?,
            offsets.as_ref().map(|o| o.as_slice()).transpose()?,
            connectivity.as_slice()?,
            points.len(),
        )
        .map_err(prefixed)?;
        let mut point_data = Vec::new();
        let mut cell_data = Vec::new();
        for (association, array) in field_arrays(&fields)? {
            match association {
                Association::Point => point_data.push(array),
                Association::Cell => cell_data.push(array),
            }
        }
        let built = py.detach(move || {
            let cells = VtkCells { types: &types, offsets: &offsets, connectivity: &connectivity };
            mesh_from_cells(points, cells, point_data, cell_data)
        });
        let built = built.map_err(|e| prefixed(e.to_string()))?;
        Ok((Mesh::build(py, built.mesh, name, Duration::ZERO, reorder)?, built.warnings))
    }

    /// The CLI's built-in default dataset (a twisted half annulus with `density` and `radius`), named
    /// "default dataset"; `dims` (points per direction) makes it smaller or larger.
    #[staticmethod]
    #[pyo3(signature = (dims = None, reorder = true))]
    fn default_dataset(py: Python<'_>, dims: Option<[usize; 3]>, reorder: bool) -> PyResult<Mesh> {
        if let Some(d) = dims {
            if d.iter().any(|&n| n < 2) {
                return Err(value_error(format!("dims {d:?} must be at least 2 in each direction")));
            }
        }
        let start = Instant::now();
        let mesh = py.detach(|| match dims {
            None => tetray::structured::default_dataset(),
            Some(d) => tetray::structured::default_dataset_with_size(d),
        });
        let elapsed = start.elapsed();
        Mesh::build(py, mesh, Some("default dataset".to_string()), elapsed, reorder)
    }

    /// The name error messages use (the file for a mesh that was read), or None.
    #[getter]
    fn name(&self) -> Option<String> {
        self.name.clone()
    }

    #[getter]
    fn n_points(&self) -> usize {
        self.scene().mesh.points().len()
    }

    #[getter]
    fn n_cells(&self) -> usize {
        self.scene().mesh.tets().len()
    }

    /// Number of boundary faces (faces with one cell).
    #[getter]
    fn n_boundary_faces(&self) -> usize {
        self.scene().topology.boundary_faces().len()
    }

    /// What reading and Prep I warned of, one message each (without the file's name); the Python layer
    /// passes them to `warnings.warn`.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// Seconds spent reading the file (0 for meshes built from arrays).
    #[getter]
    fn read_s(&self) -> f64 {
        self.read_time.as_secs_f64()
    }

    /// Seconds spent renumbering points and cells for locality (0 without it).
    #[getter]
    fn reorder_s(&self) -> f64 {
        self.order.as_ref().map_or(0.0, |o| o.time.as_secs_f64())
    }

    /// Seconds spent building the face connectivity (Prep I without reading).
    #[getter]
    fn connectivity_s(&self) -> f64 {
        self.scene().connectivity_time.as_secs_f64()
    }

    /// Bytes per tetrahedron of the engine's per-mesh structures.
    #[getter]
    fn bytes_per_tet(&self) -> f64 {
        self.scene().bytes_per_tet()
    }

    /// The points as a new (n, 3) float64 array, in the order the mesh was given.
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let scene = self.scene();
        let points = scene.mesh.points();
        let mut flat = vec![0.0; 3 * points.len()];
        for (new, p) in points.iter().enumerate() {
            let old = self.order.as_ref().map_or(new, |o| o.points[new] as usize);
            flat[3 * old..3 * old + 3].copy_from_slice(p);
        }
        PyArray1::from_vec(py, flat).reshape([points.len(), 3])
    }

    /// The tetrahedra as a new (m, 4) int64 array of point indices, in the order the mesh was given.
    fn cells<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let scene = self.scene();
        let tets = scene.mesh.tets();
        let mut flat = vec![0i64; 4 * tets.len()];
        for (new, tet) in tets.iter().enumerate() {
            let (old, point) = match &self.order {
                Some(o) => (o.cells[new] as usize, tet.map(|v| o.points[v as usize] as i64)),
                None => (new, tet.map(i64::from)),
            };
            flat[4 * old..4 * old + 4].copy_from_slice(&point);
        }
        PyArray1::from_vec(py, flat).reshape([tets.len(), 4])
    }

    /// Field names, in order.
    fn field_names(&self) -> Vec<String> {
        self.scene().mesh.fields().iter().map(|f| f.name.clone()).collect()
    }

    /// `(association, values)` of the field `name` ("point" or "cell", a new float64 array); KeyError
    /// with the engine's message when there is none.
    fn field<'py>(&self, py: Python<'py>, name: &str) -> PyResult<(&'static str, Bound<'py, PyArray1<f64>>)> {
        let scene = self.scene();
        let field = scene.mesh.field(name).map_err(|e| pyo3::exceptions::PyKeyError::new_err(e.to_string()))?;
        Ok((
            association_name(field.association),
            PyArray1::from_vec(py, self.to_given_order(field.association, &field.values)),
        ))
    }

    /// Adds (or replaces) a field of one value per point or per cell; values of shape (k, 3) add a vector
    /// (`name` its magnitude, `name_x`, `name_y`, `name_z`). The connectivity is kept.
    fn add_field(&self, name: String, association: &str, values: &Bound<'_, PyAny>) -> PyResult<()> {
        let association = parse_association(association)?;
        let values = arrays::field_values(values)?;
        // Only Python threads holding the GIL take this lock (renders hold their own Arc), so holding it
        // without releasing the GIL cannot deadlock.
        let mut guard = self.scene.lock().unwrap_or_else(|e| e.into_inner());
        let mut mesh = guard.mesh.clone();
        let make = |name: String, values: Vec<f64>| Field {
            name,
            association,
            values: self.to_engine_order(association, values),
        };
        let result = match values {
            arrays::FieldValues::Scalar(v) => mesh.add_field(make(name, v)),
            arrays::FieldValues::Vector(v) => {
                let magnitude = v.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
                mesh.add_field(make(name.clone(), magnitude)).and_then(|()| {
                    (0..3).try_for_each(|axis| {
                        let suffix = ["x", "y", "z"][axis];
                        mesh.add_field(make(format!("{name}_{suffix}"), v.iter().map(|v| v[axis]).collect()))
                    })
                })
            }
        };
        result.map_err(|e| value_error(self.prefixed(e)))?;
        // A render in flight keeps the scene it started with; the topology does not change.
        let mut scene = Scene::with_topology(mesh, guard.topology.clone(), guard.connectivity_time);
        scene.dropped_cells = guard.dropped_cells.clone();
        *guard = Arc::new(scene);
        Ok(())
    }

    /// `((xmin, ymin, zmin), (xmax, ymax, zmax))` of the points the cells use.
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let b = self.scene().mesh.bounds();
        (b.min, b.max)
    }

    /// The length of the bounding-box diagonal (100 opacity unit distances by default).
    fn diagonal(&self) -> f64 {
        self.scene().mesh.bounds().diagonal()
    }
}

/// Reads a mesh file through `tetray-io` (legacy VTK, VTU, PLOT3D with `q`, OFF). Raises `ReadError`
/// (an OSError) with the CLI's message; for a file that cannot be opened its `errno` is set, and for a
/// format `tetray-io` does not recognise its attribute `unrecognised` is True.
#[pyfunction]
#[pyo3(signature = (path, q = None, reorder = true))]
fn read_mesh(py: Python<'_>, path: PathBuf, q: Option<PathBuf>, reorder: bool) -> PyResult<Mesh> {
    let start = Instant::now();
    let options = tetray_io::ReadOptions { q_file: q.clone() };
    // Ctrl-C stops the read part-way (KeyboardInterrupt).
    let result = interruptible(py, |cancel| tetray_io::read_with_report_cancellable(&path, &options, cancel))?;
    let elapsed = start.elapsed();
    match result {
        Ok((mesh, report)) => {
            let mut mesh = Mesh::build(py, mesh, Some(path.display().to_string()), elapsed, reorder)?;
            mesh.warnings.splice(0..0, report.warnings);
            Ok(mesh)
        }
        Err(e) => Err(errors::read_error(py, &e, &path, q.as_deref())),
    }
}

/// A camera in world coordinates (the engine's `tetray::camera::Camera`).
#[pyclass(frozen, module = "tetray._tetray")]
#[derive(Clone)]
pub struct Camera {
    pub(crate) inner: EngineCamera,
}

fn camera_error(e: tetray::camera::CameraError) -> PyErr {
    value_error(e.to_string())
}

#[pymethods]
impl Camera {
    /// Places a camera on an orbit about the centre of the bounds (`tetray::camera::Camera::orbit`).
    #[staticmethod]
    #[pyo3(signature = (bounds_min, bounds_max, azimuth = 30.0, elevation = 20.0, roll = 0.0, zoom = 1.0, orthographic = false, view_angle = 30.0))]
    #[allow(clippy::too_many_arguments)]
    fn orbit(
        bounds_min: [f64; 3],
        bounds_max: [f64; 3],
        azimuth: f64,
        elevation: f64,
        roll: f64,
        zoom: f64,
        orthographic: bool,
        view_angle: f64,
    ) -> PyResult<Camera> {
        let bounds = Bounds { min: bounds_min, max: bounds_max };
        let orbit = Orbit {
            azimuth_deg: azimuth,
            elevation_deg: elevation,
            roll_deg: roll,
            zoom,
            orthographic,
            view_angle_deg: view_angle,
        };
        EngineCamera::orbit(&bounds, &orbit).map(|inner| Camera { inner }).map_err(camera_error)
    }

    /// A camera at `position` looking at `focal_point`: perspective with `view_angle` degrees, or
    /// orthographic with `parallel_scale` (half the image height in world units) when that is given.
    #[staticmethod]
    #[pyo3(signature = (position, focal_point, view_up = [0.0, 1.0, 0.0], view_angle = 30.0, parallel_scale = None))]
    fn look_at(
        position: [f64; 3],
        focal_point: [f64; 3],
        view_up: [f64; 3],
        view_angle: f64,
        parallel_scale: Option<f64>,
    ) -> PyResult<Camera> {
        let projection = match parallel_scale {
            Some(parallel_scale) => Projection::Orthographic { parallel_scale },
            None => Projection::Perspective { view_angle_deg: view_angle },
        };
        EngineCamera::look_at(position, focal_point, view_up, projection)
            .map(|inner| Camera { inner })
            .map_err(camera_error)
    }

    #[getter]
    fn position(&self) -> [f64; 3] {
        self.inner.position
    }
    #[getter]
    fn focal_point(&self) -> [f64; 3] {
        self.inner.focal_point
    }
    #[getter]
    fn view_up(&self) -> [f64; 3] {
        self.inner.view_up
    }
    /// "perspective" or "orthographic".
    #[getter]
    fn projection(&self) -> &'static str {
        match self.inner.projection {
            Projection::Perspective { .. } => "perspective",
            Projection::Orthographic { .. } => "orthographic",
        }
    }
    /// Full vertical view angle in degrees (perspective), else None.
    #[getter]
    fn view_angle(&self) -> Option<f64> {
        match self.inner.projection {
            Projection::Perspective { view_angle_deg } => Some(view_angle_deg),
            Projection::Orthographic { .. } => None,
        }
    }
    /// Half the image height in world units (orthographic), else None.
    #[getter]
    fn parallel_scale(&self) -> Option<f64> {
        match self.inner.projection {
            Projection::Perspective { .. } => None,
            Projection::Orthographic { parallel_scale } => Some(parallel_scale),
        }
    }
    /// The orthonormal view basis `(right, up, forward)`.
    fn basis(&self) -> [[f64; 3]; 3] {
        self.inner.basis()
    }
    fn __eq__(&self, other: &Camera) -> bool {
        self.inner == other.inner
    }
}

/// A piecewise-linear transfer function (the engine's `tetray::transfer::TransferFunction`).
#[pyclass(frozen, module = "tetray._tetray")]
#[derive(Clone)]
pub struct TransferFunction {
    pub(crate) inner: EngineTransfer,
}

#[pymethods]
impl TransferFunction {
    /// From nodes: `color` a list of `(u, r, g, b)`, `opacity` a list of `(u, opacity)`, `u` in
    /// normalised scalar units (0 at the range's low end, 1 at its high end).
    #[new]
    fn new(color: Vec<(f64, f64, f64, f64)>, opacity: Vec<(f64, f64)>) -> PyResult<Self> {
        let color = color.into_iter().map(|(u, r, g, b)| ColorNode { u, rgb: [r, g, b] }).collect();
        let opacity = opacity.into_iter().map(|(u, opacity)| OpacityNode { u, opacity }).collect();
        EngineTransfer::new(color, opacity)
            .map(|inner| TransferFunction { inner })
            .map_err(|e| value_error(e.to_string()))
    }

    /// Parses the paper's format (`scalar r g b opacity` per line, scalar in 0..255); `source` names the
    /// text in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = None))]
    fn parse(text: &str, source: Option<&str>) -> PyResult<Self> {
        EngineTransfer::parse_paper_format(text).map(|inner| TransferFunction { inner }).map_err(|e| {
            value_error(match source {
                Some(s) => format!("{s}: {e}"),
                None => e.to_string(),
            })
        })
    }

    /// Reads a file in the paper's format, with the CLI's messages (`--tf FILE`).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| errors::os_error(py, &e, format!("cannot read transfer function {}: {e}", path.display())))?;
        Self::parse(&text, Some(&path.display().to_string()))
    }

    /// The built-in default (viridis with an opacity ramp), the CLI's default.
    #[staticmethod]
    fn default() -> Self {
        TransferFunction { inner: EngineTransfer::default_viridis() }
    }

    #[getter]
    fn color_nodes(&self) -> Vec<(f64, f64, f64, f64)> {
        self.inner.color_nodes().iter().map(|n| (n.u, n.rgb[0], n.rgb[1], n.rgb[2])).collect()
    }
    #[getter]
    fn opacity_nodes(&self) -> Vec<(f64, f64)> {
        self.inner.opacity_nodes().iter().map(|n| (n.u, n.opacity)).collect()
    }
    /// Node positions of both lists, sorted, without repeats.
    #[getter]
    fn breakpoints(&self) -> Vec<f64> {
        self.inner.breakpoints().to_vec()
    }
    /// The paper's format (colour and opacity at every breakpoint).
    fn to_paper_format(&self) -> String {
        self.inner.to_paper_format()
    }
    /// `(r, g, b, opacity)` at each normalised scalar `u` (end values hold outside the nodes), as a new
    /// (k, 4) float64 array.
    fn sample<'py>(&self, py: Python<'py>, u: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = u
            .iter()
            .flat_map(|&u| {
                let (rgb, o) = self.inner.sample(u, true);
                [rgb[0], rgb[1], rgb[2], o]
            })
            .collect();
        PyArray1::from_vec(py, flat).reshape([u.len(), 4])
    }
    fn __eq__(&self, other: &TransferFunction) -> bool {
        self.inner == other.inner
    }
}

/// A flag that stops a render at its next tile when set, from any thread.
///
/// ```python
/// token = CancelToken(); threading.Timer(1.0, token.cancel).start(); render(..., cancel=token)
/// ```
#[pyclass(frozen, module = "tetray._tetray")]
pub struct CancelToken {
    pub(crate) flag: Arc<AtomicBool>,
}

#[pymethods]
impl CancelToken {
    #[new]
    fn new() -> Self {
        CancelToken { flag: Arc::new(AtomicBool::new(false)) }
    }
    /// Asks the render using this token to stop (it raises `Cancelled`).
    fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }
    /// Clears the flag so the token can be used again.
    fn reset(&self) {
        self.flag.store(false, Ordering::Relaxed);
    }
    #[getter]
    fn cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }
}

/// The 8-bit PNG of a premultiplied float image (h, w, 4), composited as `Image::encode_png` does.
#[pyfunction]
fn encode_png<'py>(
    py: Python<'py>,
    rgba: &Bound<'py, PyAny>,
    background: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyBytes>> {
    let background = arrays::background(background)?;
    let image = arrays::image(rgba)?;
    let bytes = py.detach(|| image.encode_png(background));
    Ok(PyBytes::new(py, &bytes))
}

/// The 8-bit RGBA pixels (h, w, 4) uint8 that the PNG holds.
#[pyfunction]
fn to_rgba8<'py>(
    py: Python<'py>,
    rgba: &Bound<'py, PyAny>,
    background: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
    let background = arrays::background(background)?;
    let image = arrays::image(rgba)?;
    let bytes = image.to_rgba8(background);
    PyArray1::from_vec(py, bytes).reshape([image.height as usize, image.width as usize, 4])
}

/// Writes an image with the engine's `Image::save` (`.png`, `.npy` or `.pfm`, written aside and renamed
/// into place). Raises an OSError subclass with the CLI's message.
#[pyfunction]
fn save_image(py: Python<'_>, path: PathBuf, rgba: &Bound<'_, PyAny>, background: &Bound<'_, PyAny>) -> PyResult<()> {
    let background = arrays::background(background)?;
    let image = arrays::image(rgba)?;
    let result = py.detach(|| image.save(Path::new(&path), background));
    result.map_err(|e| errors::os_error(py, &e.source, e.to_string()))
}

/// Worker threads rendering uses (rayon's global pool: all cores unless RAYON_NUM_THREADS says otherwise).
#[pyfunction]
fn num_threads() -> usize {
    rayon::current_num_threads()
}

/// The example datasets' registry as JSON (tetray-fetch's `datasets.json`, or the file
/// `$TETRAY_DATA_REGISTRY` names), checked: the one registry `tetray.examples` and `tetray fetch` share.
#[pyfunction]
fn datasets() -> PyResult<String> {
    tetray_fetch::Registry::from_env().map(|r| r.to_json()).map_err(|e| value_error(e.to_string()))
}

/// The datasets' cache directory: `$TETRAY_DATA_DIR`, else the platform's (pooch's `os_cache("tetray")`).
#[pyfunction]
fn data_dir() -> PyResult<PathBuf> {
    tetray_fetch::Cache::from_env().map(|c| c.root().to_path_buf()).map_err(|e| value_error(e.to_string()))
}

#[pymodule]
fn _tetray(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Mesh>()?;
    m.add_class::<Camera>()?;
    m.add_class::<TransferFunction>()?;
    m.add_class::<CancelToken>()?;
    m.add_class::<view::ViewSession>()?;
    m.add_class::<anim::Series>()?;
    m.add_class::<anim::AnimationWriter>()?;
    m.add_function(wrap_pyfunction!(anim::default_transfer, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(render::render, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(to_rgba8, m)?)?;
    m.add_function(wrap_pyfunction!(save_image, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(datasets, m)?)?;
    m.add_function(wrap_pyfunction!(data_dir, m)?)?;
    m.add_function(wrap_pyfunction!(view::viewer_bundle, m)?)?;
    m.add_function(wrap_pyfunction!(view::initial_state_json, m)?)?;
    m.add("ReadError", py.get_type::<errors::ReadError>())?;
    m.add("Cancelled", py.get_type::<errors::Cancelled>())?;
    Ok(())
}
