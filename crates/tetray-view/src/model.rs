//! The loaded mesh that every session shares: the scene (renumbered for locality exactly as
//! `tetray render` renumbers it, so frames are bit-identical to its images), the mesh's name and metadata,
//! the initial view, and the histograms and mean chord that the transfer-function editor asks for,
//! computed once and cached.

use crate::frames::Frames;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};
use tetray::histogram::{self, Histogram};
use tetray::render::RenderControl;
use tetray::state::ViewState;
use tetray::{Association, Mesh, RenderError, RenderSettings, Rendered, Scene};

/// Histograms kept per model; past this many the cache starts over (each is a few KiB, but a client
/// could ask for any number of distinct ranges).
const MAX_CACHED_HISTOGRAMS: usize = 64;

/// Why a model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{name}: {source}")]
    Mesh {
        name: String,
        #[source]
        source: tetray::MeshError,
    },
    #[error("{name}: the initial view: {source}")]
    State {
        name: String,
        #[source]
        source: tetray::state::StateError,
    },
}

#[derive(Clone, PartialEq, Eq, Hash)]
struct HistogramKey {
    field: String,
    bins: usize,
    log: bool,
    range: (u64, u64),
}

/// A mesh ready to be viewed by any number of sessions.
pub struct Model {
    scene: Arc<Scene>,
    name: String,
    initial: ViewState,
    meta: Value,
    histograms: Mutex<HashMap<HistogramKey, Arc<Histogram>>>,
    mean_chord: OnceLock<f64>,
    /// Who renders its frames (`None`: the CPU engine).
    frames: Option<Arc<dyn Frames>>,
}

impl Model {
    /// Prep I (renumbering, then connectivity) of `mesh`, named `name` in the page and in errors, with
    /// the view sessions start from. `initial` must resolve on the mesh (a field to show, a range).
    pub fn new(mesh: Mesh, name: impl Into<String>, initial: ViewState) -> Result<Model, ModelError> {
        let name = name.into();
        let (scene, _) =
            Scene::new_reordered(mesh).map_err(|source| ModelError::Mesh { name: name.clone(), source })?;
        Model::from_scene(Arc::new(scene), name, initial)
    }

    /// A model over a scene that already exists (the Python mesh's): no second copy, no Prep I, and
    /// frames are the pixels of any other render of that scene.
    pub fn from_scene(scene: Arc<Scene>, name: impl Into<String>, initial: ViewState) -> Result<Model, ModelError> {
        let name = name.into();
        initial.resolve(&scene.mesh).map_err(|source| ModelError::State { name: name.clone(), source })?;
        let meta = metadata(&scene.mesh, &name);
        Ok(Model {
            scene,
            name,
            initial,
            meta,
            histograms: Mutex::new(HashMap::new()),
            mean_chord: OnceLock::new(),
            frames: None,
        })
    }

    /// [`Model::new`] with [`ViewState::initial`] at `size`: tetray's default view (camera, field and the
    /// transfer function made from its histogram).
    pub fn with_default_view(
        mesh: Mesh,
        name: impl Into<String>,
        size: tetray::frame::ImageSize,
    ) -> Result<Model, ModelError> {
        let name = name.into();
        let (scene, _) =
            Scene::new_reordered(mesh).map_err(|source| ModelError::Mesh { name: name.clone(), source })?;
        let initial =
            ViewState::initial(&scene, size).map_err(|source| ModelError::State { name: name.clone(), source })?;
        Model::from_scene(Arc::new(scene), name, initial)
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The model with its frames rendered by `frames` (made for this model's scene), the CPU engine
    /// taking those it declines.
    pub fn with_frames(mut self, frames: Arc<dyn Frames>) -> Model {
        self.frames = Some(frames);
        self
    }

    /// One frame of the scene: by the model's [`Frames`] back end where it has one that renders it, else
    /// by the CPU engine ([`Scene::render`]).
    pub fn render(&self, settings: &RenderSettings, control: RenderControl<'_>) -> Result<Rendered, RenderError> {
        if let Some(result) = self.frames.as_ref().and_then(|f| f.render(&self.scene, settings, control)) {
            return result;
        }
        self.scene.render(settings, control)
    }

    pub fn mesh(&self) -> &Mesh {
        &self.scene.mesh
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The view every new session starts from.
    pub fn initial_state(&self) -> &ViewState {
        &self.initial
    }

    /// `{name, points, tets, bounds: {min, max}, fields: [{name, association, range, constant}],
    /// default_field, colormaps, times}` (the answer of `GET /api/meta` and the `meta` of `hello`).
    pub fn meta(&self) -> &Value {
        &self.meta
    }

    /// The volume histogram of `field` ([`Histogram::of_field`]) over `range` (default: the field's finite
    /// range, checked positive when `log`), cached.
    pub fn histogram(
        &self,
        field: &str,
        bins: usize,
        log: bool,
        range: Option<(f64, f64)>,
    ) -> Result<Arc<Histogram>, String> {
        let mesh = self.mesh();
        let field = mesh.field(field).map_err(|e| e.to_string())?;
        let range = tetray::state::resolve_range(range, log, field).map_err(|e| e.to_string())?;
        let key = HistogramKey { field: field.name.clone(), bins, log, range: (range.0.to_bits(), range.1.to_bits()) };
        if let Some(h) = self.histograms.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return Ok(h.clone());
        }
        // Computed outside the lock: a large mesh takes a while, and other sessions' requests go on.
        let h = Arc::new(Histogram::of_field(mesh, field, range, bins, log).map_err(|e| e.to_string())?);
        let mut cache = self.histograms.lock().unwrap_or_else(|e| e.into_inner());
        if cache.len() >= MAX_CACHED_HISTOGRAMS {
            cache.clear();
        }
        cache.insert(key, h.clone());
        Ok(h)
    }

    /// The mean chord length of rays through the mesh ([`histogram::mean_chord`]), in world units, cached.
    pub fn mean_chord(&self) -> f64 {
        *self.mean_chord.get_or_init(|| histogram::mean_chord(&self.scene.mesh, &self.scene.topology))
    }
}

fn metadata(mesh: &Mesh, name: &str) -> Value {
    let bounds = mesh.bounds();
    let fields: Vec<Value> = mesh
        .fields()
        .iter()
        .map(|f| {
            let range = f.finite_range();
            json!({
                "name": f.name,
                "association": match f.association { Association::Point => "point", Association::Cell => "cell" },
                "range": range.map(|(lo, hi)| json!([lo, hi])),
                "constant": range.is_some_and(|(lo, hi)| lo == hi),
            })
        })
        .collect();
    json!({
        "name": name,
        "points": mesh.points().len(),
        "tets": mesh.tets().len(),
        "bounds": {"min": bounds.min, "max": bounds.max},
        "fields": fields,
        "default_field": tetray::state::choose_field(mesh, None).ok().map(|f| f.name.clone()),
        "colormaps": tetray::presets::names(),
        "times": null,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use tetray::frame::ImageSize;

    /// A back end that renders MIP frames (by the CPU engine, with its pixels marked) and declines the rest.
    struct MipOnly {
        calls: AtomicUsize,
    }

    impl Frames for MipOnly {
        fn render(
            &self,
            scene: &Scene,
            settings: &RenderSettings,
            control: RenderControl<'_>,
        ) -> Option<Result<Rendered, RenderError>> {
            self.calls.fetch_add(1, Ordering::Relaxed);
            if settings.options.integrator != tetray::integrate::IntegratorKind::Mip {
                return None;
            }
            Some(scene.render(settings, control).map(|mut r| {
                r.image.pixels[0] = [7.0; 4];
                r
            }))
        }

        fn name(&self) -> String {
            "mip only".into()
        }
    }

    #[test]
    fn frames_go_to_the_back_end_and_what_it_declines_to_the_cpu() {
        let mesh = tetray::structured::default_dataset_with_size([8, 6, 5]);
        let model = Model::with_default_view(mesh, "grid", ImageSize { width: 16, height: 12 }).unwrap();
        let frames = Arc::new(MipOnly { calls: AtomicUsize::new(0) });
        let model = model.with_frames(frames.clone());
        let mut settings = model.initial_state().resolve(model.mesh()).unwrap().settings;
        let cpu = model.scene().render(&settings, Default::default()).unwrap();
        let declined = model.render(&settings, Default::default()).unwrap();
        assert_eq!(declined.image.pixels, cpu.image.pixels);
        settings.options.integrator = tetray::integrate::IntegratorKind::Mip;
        let taken = model.render(&settings, Default::default()).unwrap();
        assert_eq!(taken.image.pixels[0], [7.0; 4]);
        assert_eq!(frames.calls.load(Ordering::Relaxed), 2);
    }
}
