//! # tetray: exact, watertight ray casting of tetrahedral meshes
//!
//! An implementation of Bunyk, Kaufman & Silva, *Simple, Fast, and Robust Ray Casting of Irregular Grids*
//! (1997), made exact where the paper approximates. Each section of the paper lives in one module, and the
//! data flows one way:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | points, cells, fields | [`mesh`], [`structured`] | input |
//! | pyramids, wedges, hexahedra -> conforming tetrahedra | [`cells`] | input |
//! | renumbering for locality (Prep I) | [`reorder`] | - |
//! | face connectivity (Prep I) | [`topology`] | 2.1 |
//! | point gradients for smooth normals (once per field) | [`gradients`] | 2.5 (lighting) |
//! | camera and rays | [`camera`] | 2.2 |
//! | view-space points, per-pixel entry lists (Prep II) | [`frame`] | 2.2, 2.3 |
//! | exact edge tests, tie rules | [`predicates`] | 2.6, 2.7 |
//! | cell-to-cell walk emitting segments | [`walk`] | 2.4 |
//! | transfer function | [`transfer`] | 2.5 |
//! | integrators (exact and the paper's) | [`integrate`] | 2.5 |
//! | tiles, threads, progress, cancel | [`render`] | 4 (future work there) |
//! | image files | [`image`] | - |
//! | colour maps, ParaView presets, transfer-function files | [`presets`] | - |
//! | histograms, log ranges, automatic transfer functions | [`histogram`] | - |
//! | colour bar, box outline, text on 8-bit images | [`annotate`] | - |
//! | a view's whole description as JSON (viewer, `--state`, Python) | [`state`] | - |
//!
//! The engine depends on no file format (see the `tetray-io` crate) and on no user interface.
//!
//! ```
//! use tetray::{Scene, RenderSettings, camera::{Camera, Orbit}, frame::ImageSize};
//!
//! let mesh = tetray::structured::default_dataset_with_size([12, 10, 8]);
//! let scene = Scene::new(mesh).unwrap();                                  // Prep I
//! let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
//! let settings = RenderSettings::new(camera, ImageSize { width: 64, height: 48 });
//! let rendered = scene.render(&settings, Default::default()).unwrap(); // Prep II + ray casting
//! assert!(rendered.stats.rays.active_pixels > 0);
//! assert_eq!(rendered.stats.rays.failed_rays, 0);
//! ```

pub mod annotate;
pub mod camera;
pub mod cells;
pub mod defaults;
pub mod error;
pub mod frame;
pub mod gradients;
pub mod histogram;
pub mod image;
pub mod integrate;
pub mod memory;
pub mod mesh;
pub mod predicates;
pub mod presets;
pub mod render;
pub mod reorder;
pub mod state;
pub mod structured;
pub mod topology;
pub mod transfer;
pub mod walk;

pub use error::MeshError;
pub use mesh::{Association, Field, Mesh};

use camera::Camera;
use frame::{Frame, ImageSize};
use integrate::Shading;
use render::{RayStats, RenderControl, RenderOptions};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use transfer::{ScalarMapping, TransferFunction};
use walk::Scalars;

/// A mesh with its connectivity: everything that does not change from frame to frame.
pub struct Scene {
    pub mesh: Mesh,
    pub topology: topology::Topology,
    /// Time spent building the topology (Prep I without reading).
    pub connectivity_time: Duration,
    /// Zero-volume cells dropped because they shared a face with two or more other cells (see
    /// [`topology::flat_cells_on_shared_faces`]), in the numbering of the mesh given to [`Scene::new`] or
    /// [`Scene::new_reordered`]; usually empty.
    pub dropped_cells: Vec<mesh::CellId>,
    /// The point gradients of the last field a frame lit with smooth normals, kept for the next frames.
    point_gradients: Mutex<Option<CachedGradients>>,
}

/// Point gradients and what they were computed from.
struct CachedGradients {
    revision: u64,
    field: String,
    gradients: Arc<gradients::PointGradients>,
}

/// Everything a frame needs besides the scene.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub camera: Camera,
    pub size: ImageSize,
    /// Field to render; `None` takes the mesh's first field (a mesh without fields is an error).
    pub field: Option<String>,
    pub transfer: TransferFunction,
    /// Scalar range mapped onto the transfer function; `None` uses the field's finite range.
    pub range: Option<(f64, f64)>,
    /// Opacity unit distance; `None` uses the bounding-box diagonal / 100.
    pub unit_distance: Option<f64>,
    pub options: RenderOptions,
}

impl RenderSettings {
    /// Defaults: first field, built-in transfer function, data range, diagonal / 100, exact integrator.
    pub fn new(camera: Camera, size: ImageSize) -> Self {
        RenderSettings {
            camera,
            size,
            field: None,
            transfer: TransferFunction::default_viridis(),
            range: None,
            unit_distance: None,
            options: RenderOptions::default(),
        }
    }
}

/// Timings and sizes of one frame, the figures of the paper's Table 2.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    pub prep2: Duration,
    pub ray_casting: Duration,
    pub rays: RayStats,
    pub visible_boundary_faces: usize,
    pub entry_count: usize,
    pub frame_bytes: usize,
    pub mapping: Option<ScalarMapping>,
    /// Time spent getting the point gradients for this frame: computing them when it lights something
    /// with smooth normals and they were not computed for its field before ([`Scene::point_gradients`]),
    /// next to nothing otherwise.
    pub point_gradients: Duration,
}

/// A rendered frame.
pub struct Rendered {
    pub image: image::Image,
    pub stats: FrameStats,
}

/// Why a frame could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Mesh(#[from] MeshError),
    #[error("the mesh has no scalar field to render")]
    NoField,
    #[error("field '{0}' has no finite values, so it has no range; give one with --range")]
    NoRange(String),
    #[error("scalar range [{0}, {1}] must be finite with low < high")]
    BadRange(f64, f64),
    #[error("opacity unit distance {0} must be finite and > 0")]
    BadUnitDistance(f64),
    #[error("image size {0}x{1} must be at least 1x1 and at most 32768x32768")]
    BadSize(u32, u32),
    #[error(transparent)]
    Cancelled(#[from] render::Cancelled),
    /// The frame needs more memory than is available (checked before it is allocated).
    #[error(transparent)]
    Memory(#[from] memory::OutOfMemory),
}

/// Why Prep I stopped ([`Scene::prepare`]).
#[derive(Debug, thiserror::Error)]
pub enum PrepError {
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// Its arrays need more memory than is available ([`memory::prep_estimate`]).
    #[error(transparent)]
    Memory(#[from] memory::OutOfMemory),
    #[error("Prep I was cancelled")]
    Cancelled(#[from] render::Cancelled),
}

impl PrepError {
    /// The mesh error of a Prep I run without a cancel flag or a memory check, which can fail on nothing
    /// else.
    pub(crate) fn into_mesh_error(self) -> MeshError {
        match self {
            PrepError::Mesh(e) => e,
            other => unreachable!("Prep I without a cancel flag or memory check failed: {other}"),
        }
    }
}

impl Scene {
    /// Prep I: builds the face connectivity. Zero-volume cells that share a face with two or more other
    /// cells (flat tetrahedra pasted onto faces) are dropped first and listed in
    /// [`Scene::dropped_cells`]; cell fields follow the cells that stay. A face shared by three or more
    /// cells of non-zero volume is an error naming them.
    ///
    /// ```
    /// use tetray::{Mesh, Scene};
    ///
    /// // Two tets on the face (0, 1, 2), and a flat one pasted onto it (point 5 lies in its plane).
    /// let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.2, 0.2, 0.0]];
    /// let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [0, 1, 2, 5], [0, 1, 2, 4]]).unwrap();
    /// let scene = Scene::new(mesh).unwrap();
    /// assert_eq!(scene.dropped_cells, [1]);
    /// assert_eq!(scene.mesh.tets(), [[0, 1, 2, 3], [0, 1, 2, 4]]);
    /// ```
    pub fn new(mesh: Mesh) -> Result<Scene, MeshError> {
        Scene::connect(mesh, None).map_err(PrepError::into_mesh_error)
    }

    /// [`Scene::new`], stopping once `cancel` is set.
    fn connect(mesh: Mesh, cancel: Option<&AtomicBool>) -> Result<Scene, PrepError> {
        let start = Instant::now();
        let (mesh, topology, dropped_cells) = match topology::Topology::build_cancellable(&mesh, cancel) {
            Ok(topology) => (mesh, topology, Vec::new()),
            Err(PrepError::Mesh(MeshError::NonManifoldFace { .. })) => {
                let dropped = topology::flat_cells_cancellable(&mesh, cancel)?;
                let mesh = mesh.without_cells(&dropped)?;
                let topology = topology::Topology::build_cancellable(&mesh, cancel)?;
                (mesh, topology, dropped)
            }
            Err(e) => return Err(e),
        };
        let mut scene = Scene::with_topology(mesh, topology, start.elapsed());
        scene.dropped_cells = dropped_cells;
        Ok(scene)
    }

    /// Prep I as the front ends run it: the memory it needs checked first ([`memory::prep_estimate`]),
    /// then the renumbering when `reorder` ([`Scene::new_reordered`], else [`Scene::new`]), then the
    /// connectivity; it stops between chunks of work, with [`PrepError::Cancelled`], soon after `cancel`
    /// is set (a Ctrl-C handler's flag).
    ///
    /// ```
    /// use std::sync::atomic::AtomicBool;
    /// use tetray::{PrepError, Scene};
    ///
    /// let mesh = || tetray::structured::default_dataset_with_size([6, 5, 4]);
    /// let (scene, reordering) = Scene::prepare(mesh(), true, None).unwrap();
    /// assert!(reordering.is_some() && scene.topology.boundary_faces().len() > 0);
    /// let cancelled = AtomicBool::new(true);
    /// assert!(matches!(Scene::prepare(mesh(), true, Some(&cancelled)), Err(PrepError::Cancelled(_))));
    /// ```
    pub fn prepare(
        mesh: Mesh,
        reorder: bool,
        cancel: Option<&AtomicBool>,
    ) -> Result<(Scene, Option<reorder::Reordering>), PrepError> {
        memory::prep_estimate(mesh.points().len(), mesh.tets().len()).check()?;
        if reorder {
            Scene::reordered(mesh, cancel).map(|(scene, reordering)| (scene, Some(reordering)))
        } else {
            Scene::connect(mesh, cancel).map(|scene| (scene, None))
        }
    }

    /// The warning for [`Scene::dropped_cells`] (`None` when none was dropped), naming up to ten of them.
    pub fn dropped_cells_warning(&self) -> Option<String> {
        let n = self.dropped_cells.len();
        if n == 0 {
            return None;
        }
        let mut ids: Vec<String> = self.dropped_cells.iter().take(10).map(|c| c.to_string()).collect();
        if n > 10 {
            ids.push("...".to_string());
        }
        let (cells, share) = if n == 1 { ("cell", "shares") } else { ("cells", "share") };
        Some(format!(
            "dropped {n} zero-volume {cells} that {share} a face with two other cells ({}): at most two cells can \
             share a face",
            ids.join(", ")
        ))
    }

    /// A scene from a mesh and a topology already built for its points and cells (for instance when only
    /// the fields changed), which took `connectivity_time` to build.
    pub fn with_topology(mesh: Mesh, topology: topology::Topology, connectivity_time: Duration) -> Scene {
        Scene { mesh, topology, connectivity_time, dropped_cells: Vec::new(), point_gradients: Mutex::new(None) }
    }

    /// The point gradients of the point field `field` of this scene's mesh ([`gradients`]), computed the
    /// first time and kept for the following calls (one field at a time: 12 bytes per point). A change
    /// to the mesh's fields computes them again.
    ///
    /// ```
    /// use tetray::Scene;
    ///
    /// let scene = Scene::new(tetray::structured::default_dataset_with_size([6, 5, 4])).unwrap();
    /// let field = scene.mesh.field("density").unwrap();
    /// let first = scene.point_gradients(field);
    /// assert!(std::sync::Arc::ptr_eq(&first, &scene.point_gradients(field))); // computed once
    /// assert_eq!(first.as_slice().len(), scene.mesh.points().len());
    /// ```
    pub fn point_gradients(&self, field: &Field) -> Arc<gradients::PointGradients> {
        let revision = self.mesh.revision();
        {
            let cached = self.point_gradients.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(c) = cached.as_ref().filter(|c| c.revision == revision && c.field == field.name) {
                return c.gradients.clone();
            }
        }
        // Computed without the lock held: the computation runs on rayon, whose workers may pick up other
        // frames that want the lock. Two frames arriving together may both compute; they agree.
        let gradients = Arc::new(gradients::PointGradients::compute(&self.mesh, &field.values));
        let mut cached = self.point_gradients.lock().unwrap_or_else(|e| e.into_inner());
        *cached = Some(CachedGradients { revision, field: field.name.clone(), gradients: gradients.clone() });
        gradients
    }

    /// Prep I with the points and cells first renumbered for locality ([`reorder::reorder`]): the walk
    /// then runs faster on meshes whose file order is not spatial. Point and cell ids change; the
    /// returned [`reorder::Reordering`] maps them back; when cells were dropped ([`Scene::dropped_cells`],
    /// then in the given numbering), its `cells` number the given mesh without them.
    ///
    /// ```
    /// use tetray::Scene;
    ///
    /// let mesh = tetray::structured::default_dataset_with_size([6, 5, 4]);
    /// let first_point = mesh.points()[0];
    /// let (scene, reordering) = Scene::new_reordered(mesh).unwrap();
    /// // `reordering.points[new] = old`: the old point 0 is somewhere in the new order.
    /// let new = reordering.points.iter().position(|&old| old == 0).unwrap();
    /// assert_eq!(scene.mesh.points()[new], first_point);
    /// ```
    pub fn new_reordered(mesh: Mesh) -> Result<(Scene, reorder::Reordering), MeshError> {
        Scene::reordered(mesh, None).map_err(PrepError::into_mesh_error)
    }

    /// [`Scene::new_reordered`], stopping once `cancel` is set.
    fn reordered(mesh: Mesh, cancel: Option<&AtomicBool>) -> Result<(Scene, reorder::Reordering), PrepError> {
        let (reordered, mut reordering) = reorder::reorder_cancellable(mesh, cancel)?;
        match Scene::connect(reordered, cancel) {
            Ok(mut scene) => {
                if !scene.dropped_cells.is_empty() {
                    scene.dropped_cells = reordering.drop_cells(&scene.dropped_cells);
                }
                Ok((scene, reordering))
            }
            // Errors name the file's points and cells, not the renumbered ones.
            Err(PrepError::Mesh(e)) => Err(reordering.error_in_original_numbering(e).into()),
            Err(e) => Err(e),
        }
    }

    /// Replaces the scene's fields with `fields`, given in the numbering of the mesh that was prepared (a
    /// later time step of the same points and cells): cells Prep I dropped ([`Scene::dropped_cells`]) are
    /// taken out of cell fields, and both kinds follow `reordering` when Prep I renumbered the mesh (the
    /// [`reorder::Reordering`] that [`Scene::prepare`] returned). Prep I is not repeated: an animation
    /// over steps that share their geometry reads and maps only the new values. A field of the wrong
    /// length is an error and leaves the scene's fields as they were.
    ///
    /// ```
    /// use tetray::{Field, Scene};
    ///
    /// let mesh = tetray::structured::default_dataset_with_size([5, 4, 3]);
    /// let radius = mesh.field("radius").unwrap().clone();
    /// let (mut scene, reordering) = Scene::prepare(mesh.clone(), true, None).unwrap();
    /// // A "later step": the radius doubled, in the file's numbering.
    /// let doubled = Field::point("radius", radius.values.iter().map(|v| 2.0 * v).collect());
    /// scene.replace_fields(vec![doubled], reordering.as_ref()).unwrap();
    /// let reordering = reordering.unwrap();
    /// let new = scene.mesh.field("radius").unwrap();
    /// for (n, &old) in reordering.points.iter().enumerate() {
    ///     assert_eq!(new.values[n], 2.0 * radius.values[old as usize]);
    /// }
    /// assert_eq!(scene.mesh.fields().len(), 1);
    /// ```
    pub fn replace_fields(
        &mut self,
        fields: Vec<Field>,
        reordering: Option<&reorder::Reordering>,
    ) -> Result<(), MeshError> {
        let cells_given = self.mesh.tets().len() + self.dropped_cells.len();
        let mut mapped = Vec::with_capacity(fields.len());
        for field in fields {
            let expected = match field.association {
                Association::Point => self.mesh.points().len(),
                Association::Cell => cells_given,
            };
            if field.values.len() != expected {
                return Err(MeshError::FieldLength {
                    name: field.name,
                    association: field.association,
                    expected,
                    found: field.values.len(),
                });
            }
            let mut field = field;
            if field.association == Association::Cell && !self.dropped_cells.is_empty() {
                let mut keep = vec![true; cells_given];
                for &c in &self.dropped_cells {
                    keep[c as usize] = false;
                }
                field.values = field.values.into_iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| v).collect();
            }
            if let Some(r) = reordering {
                field = r.apply_to_field(field);
            }
            mapped.push(field);
        }
        self.mesh.retain_fields(|_| false);
        for field in mapped {
            // The lengths were checked above against the same counts.
            self.mesh.add_field(field)?;
        }
        Ok(())
    }

    /// Bytes per tetrahedron of the engine's per-mesh structures (mesh arrays and topology).
    pub fn bytes_per_tet(&self) -> f64 {
        (self.mesh.memory_bytes() + self.topology.memory_bytes()) as f64 / self.mesh.tets().len() as f64
    }

    /// The field a frame with these settings renders.
    fn field(&self, settings: &RenderSettings) -> Result<&Field, RenderError> {
        Ok(match &settings.field {
            Some(name) => self.mesh.field(name)?,
            None => self.mesh.default_field().ok_or(RenderError::NoField)?,
        })
    }

    /// The scalar mapping a frame with these settings uses.
    pub fn mapping(&self, settings: &RenderSettings) -> Result<(Scalars<'_>, ScalarMapping), RenderError> {
        let field = self.field(settings)?;
        let (lo, hi) = match settings.range {
            Some((lo, hi)) => {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(RenderError::BadRange(lo, hi));
                }
                (lo, hi)
            }
            None => field.finite_range().ok_or_else(|| RenderError::NoRange(field.name.clone()))?,
        };
        let unit_distance = settings.unit_distance.unwrap_or(self.mesh.bounds().diagonal() / 100.0);
        if !(unit_distance.is_finite() && unit_distance > 0.0) {
            return Err(RenderError::BadUnitDistance(unit_distance));
        }
        Ok((Scalars::from_field(field), ScalarMapping { lo, hi, unit_distance }))
    }

    /// Prep II and ray casting for one view. A frame needing more memory than there is
    /// ([`memory::frame_estimate`], then the image once the entry lists are known) is refused with
    /// [`RenderError::Memory`] before it is allocated.
    pub fn render(&self, settings: &RenderSettings, control: RenderControl<'_>) -> Result<Rendered, RenderError> {
        let ImageSize { width, height } = settings.size;
        if width == 0 || height == 0 || width > 32768 || height > 32768 {
            return Err(RenderError::BadSize(width, height));
        }
        let (scalars, mapping) = self.mapping(settings)?;
        memory::frame_estimate(self.mesh.points().len(), settings.size).check()?;
        let start = Instant::now();
        let point_gradients = match scalars {
            Scalars::Point(_) if settings.options.needs_point_gradients() => {
                Some(self.point_gradients(self.field(settings)?))
            }
            _ => None,
        };
        let point_gradients_time = start.elapsed();
        let start = Instant::now();
        let frame = Frame::try_new(&self.mesh, &self.topology, &settings.camera, settings.size)?;
        let prep2 = start.elapsed();
        let start = Instant::now();
        let shading = Shading { transfer: &settings.transfer, mapping };
        let (image, rays) =
            render::render_frame(&frame, scalars, shading, &settings.options, point_gradients.as_deref(), control)?;
        let stats = FrameStats {
            prep2,
            ray_casting: start.elapsed(),
            rays,
            visible_boundary_faces: frame.visible_boundary_faces,
            entry_count: frame.entry_count(),
            frame_bytes: frame.memory_bytes(),
            mapping: Some(mapping),
            point_gradients: point_gradients_time,
        };
        Ok(Rendered { image, stats })
    }
}
