//! A view's whole description as JSON: what an interactive session has found, in a form that renders
//! again exactly.
//!
//! A [`ViewState`] holds everything that decides an image besides the mesh: the field, the image size,
//! the camera, the transfer function with its range and log setting, the unit distance, the integrator
//! and its modes (isosurfaces, shading, clipping, early termination), the background and the
//! annotations. `tetray render --state FILE`, the Python package and the viewer all go through
//! [`ViewState::resolve`], so the same state gives the same pixels, bit for bit, wherever it is rendered.
//!
//! The JSON form (every key but `tetray_state` and `camera` optional; defaults are `tetray render`'s):
//!
//! ```json
//! {
//!   "tetray_state": 1,
//!   "field": "density",
//!   "size": [1024, 768],
//!   "camera": {"position": [0, 0, 5], "focal_point": [0, 0, 0], "view_up": [0, 1, 0],
//!              "projection": "perspective", "view_angle": 30},
//!   "transfer": {"colormap": "viridis", "opacity": [[0, 0], [1, 4]], "range": [0, 1], "log": false},
//!   "unit_distance": null,
//!   "integrator": "exact",
//!   "early_termination": null,
//!   "isosurfaces": [{"value": 0.5, "color": [1, 1, 1], "opacity": 0.5}],
//!   "shade": false,
//!   "normals": "smooth",
//!   "clip_planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]}],
//!   "background": [0, 0, 0],
//!   "colorbar": true,
//!   "outline": false,
//!   "ui": {}
//! }
//! ```
//!
//! * `camera.projection` is `"perspective"` with `view_angle` (degrees, full vertical) or
//!   `"orthographic"` with `parallel_scale` (half the image height, world units).
//! * `transfer` is tetray's transfer-function JSON ([`crate::presets::parse_json`]); without `range` the
//!   field's finite range is used.
//! * `field` absent or null takes the default field ([`choose_field`]).
//! * `background` is `[r, g, b]` or `"transparent"`; `integrator` is `"exact"`, `"bunyk"` or `"mip"`.
//! * `normals` (of isosurfaces and shading) is `"smooth"` (interpolated point gradients) or `"flat"`
//!   (each cell's gradient); states written before it existed read as `"smooth"`.
//! * `ui` is kept and written back untouched (a viewer's own settings); nothing here reads it.
//!
//! Unknown keys are errors, and every error names the place in the JSON (`camera.position[2]: ...`).
//!
//! ```
//! use tetray::state::ViewState;
//! use tetray::frame::ImageSize;
//!
//! let scene = tetray::Scene::new(tetray::structured::default_dataset_with_size([6, 5, 4])).unwrap();
//! let state = ViewState::initial(&scene, ImageSize { width: 32, height: 24 }).unwrap();
//! let again = ViewState::parse(&state.to_json()).unwrap();
//! assert_eq!(again, state);
//! let resolved = again.resolve(&scene.mesh).unwrap();
//! assert_eq!(resolved.field, "density");
//! ```

use crate::annotate;
use crate::camera::{Camera, Orbit, Projection};
use crate::defaults;
use crate::frame::ImageSize;
use crate::histogram::LogScale;
use crate::image::Background;
use crate::integrate::surfaces::{ClipPlane, Isosurface, Lighting, Normals};
use crate::integrate::IntegratorKind;
use crate::mesh::{Bounds, Field, Mesh};
use crate::presets::{self, TransferFile};
use crate::render::RenderOptions;
use crate::transfer::TransferFunction;
use crate::{RenderSettings, Scene};
use serde_json::{json, Map, Value};
use std::fmt;

/// The version written as `tetray_state`; a state of another version is refused.
pub const STATE_VERSION: u64 = 1;

/// The largest image side a state may ask for (the engine's limit).
pub const MAX_SIDE: u32 = 32768;

/// Everything that decides an image besides the mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewState {
    /// The field to render; `None`: `density` when there is one, else the first ([`choose_field`]).
    pub field: Option<String>,
    pub size: ImageSize,
    pub camera: Camera,
    /// The transfer function with its range (`None`: the field's) and log setting.
    pub transfer: TransferFile,
    /// Opacity unit distance; `None`: the bounding-box diagonal / 100.
    pub unit_distance: Option<f64>,
    /// Integrator, early termination, isosurfaces, lighting and clip planes. `tile_size`, `progressive`
    /// and `degenerate_fix` are not part of a state: they never change the image (the last one is the
    /// paper's comparison remedy, left to the command line).
    pub options: RenderOptions,
    pub background: Background,
    /// Draw a colour bar into the 8-bit image.
    pub colorbar: bool,
    /// Draw the bounding box into the 8-bit image.
    pub outline: bool,
    /// A viewer's own settings, kept and written back untouched (JSON `null` when absent).
    pub ui: Value,
}

/// A state made ready for one mesh: the engine's settings plus what a colour bar shows.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The engine's settings: the field named, the range fixed, a log transfer function resampled.
    pub settings: RenderSettings,
    pub field: String,
    pub range: (f64, f64),
    /// The transfer function as given (over logarithmic `u` when `log`), for colour bars and editors.
    pub display: TransferFunction,
    pub log: bool,
}

/// Why a state was refused: where in the JSON (when it came from JSON) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct StateError {
    /// JSON path such as `camera.position[2]`; `None` for errors about the state as a whole.
    pub path: Option<String>,
    pub message: String,
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.path {
            Some(path) => write!(f, "{path}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}
impl std::error::Error for StateError {}

fn at(path: &str, message: impl Into<String>) -> StateError {
    StateError { path: Some(path.to_string()), message: message.into() }
}
fn whole(message: impl Into<String>) -> StateError {
    StateError { path: None, message: message.into() }
}

/// The field to render: `name`, else the default rule ([`defaults::choose_field`]: `density` when it
/// varies, else the first field that varies, else a constant one for the uniform medium).
pub fn choose_field<'a>(mesh: &'a Mesh, name: Option<&str>) -> Result<&'a Field, StateError> {
    if mesh.fields().is_empty() {
        return Err(whole("the mesh has no scalar field"));
    }
    match name {
        Some(name) => mesh.field(name).map_err(|e| whole(e.to_string())),
        None => {
            let choice = defaults::choose_field(mesh, None)?;
            mesh.field(choice.field()).map_err(|_| whole("the mesh has no scalar field"))
        }
    }
}

/// The range to map: `given` (checked), else the field's finite range; positive when `log`.
pub fn resolve_range(given: Option<(f64, f64)>, log: bool, field: &Field) -> Result<(f64, f64), StateError> {
    let (lo, hi) = match given {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(whole(format!("scalar range [{lo}, {hi}] must be finite with low < high")));
            }
            (lo, hi)
        }
        None => {
            let (lo, hi) = field.finite_range().ok_or_else(|| {
                whole(format!("field '{}' has no finite values, so it has no range; give one with --range", field.name))
            })?;
            if lo >= hi {
                return Err(whole(format!(
                    "field '{}' is constant ({lo}), so its range is empty; give one with --range LO HI",
                    field.name
                )));
            }
            (lo, hi)
        }
    };
    if log && lo <= 0.0 {
        let smallest = field.values.iter().cloned().filter(|v| v.is_finite() && *v > 0.0).fold(f64::INFINITY, f64::min);
        let hint = if smallest.is_finite() && smallest < hi {
            format!(" (the smallest positive value of '{}' is {smallest})", field.name)
        } else {
            String::new()
        };
        let whose = if given.is_some() { "the range".to_string() } else { format!("field '{}' has range", field.name) };
        return Err(whole(format!(
            "a logarithmic scale needs a positive range, and {whose} [{lo}, {hi}]; give one with --range LO HI{hint}"
        )));
    }
    Ok((lo, hi))
}

impl ViewState {
    /// The state a render of `scene` starts from when nothing is chosen ([`crate::defaults`]): the
    /// default orbit camera, the default field with the transfer function made from its histogram, the
    /// exact integrator, the default background and a colour bar (none for the uniform medium of a mesh
    /// whose fields are all constant). A mesh without any field needs [`defaults::uniform_field`] before
    /// its Prep I.
    pub fn initial(scene: &Scene, size: ImageSize) -> Result<ViewState, StateError> {
        let mesh = &scene.mesh;
        let camera = Camera::orbit(&mesh.bounds(), &Orbit::default()).map_err(|e| whole(format!("camera: {e}")))?;
        let choice = defaults::choose_field(mesh, None)?;
        choose_field(mesh, Some(choice.field()))?;
        let transfer = defaults::transfer(scene, &choice, &defaults::TransferRequest::default())?;
        Ok(ViewState {
            field: Some(choice.field().to_string()),
            size,
            camera,
            transfer,
            unit_distance: None,
            options: RenderOptions::default(),
            background: Background::default(),
            colorbar: matches!(choice, defaults::FieldChoice::Field { .. }),
            outline: false,
            ui: Value::Null,
        })
    }

    /// Checks what does not depend on the mesh: size, early termination, integrator and modes together.
    pub fn validate(&self) -> Result<(), StateError> {
        let ImageSize { width, height } = self.size;
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(at("size", format!("{width}x{height} must be between 1x1 and {MAX_SIDE}x{MAX_SIDE}")));
        }
        if let Some(t) = self.options.early_termination {
            if !(t > 0.0 && t <= 1.0) {
                return Err(at("early_termination", format!("{t} must be in (0, 1]")));
            }
        }
        if let Some(d) = self.unit_distance {
            if !(d.is_finite() && d > 0.0) {
                return Err(at("unit_distance", format!("{d} must be finite and > 0")));
            }
        }
        if self.options.integrator == IntegratorKind::Mip && !self.options.isosurfaces.is_empty() {
            return Err(at(
                "isosurfaces",
                "isosurfaces are composited with the volume; they do not combine with the mip integrator",
            ));
        }
        Camera::look_at(self.camera.position, self.camera.focal_point, self.camera.view_up, self.camera.projection)
            .map_err(|e| at("camera", e.to_string()))?;
        Ok(())
    }

    /// Makes the state ready for `mesh`: chooses the field, resolves the range and resamples a
    /// logarithmic transfer function onto the linear mapping the engine integrates.
    pub fn resolve(&self, mesh: &Mesh) -> Result<Resolved, StateError> {
        self.validate()?;
        let field = choose_field(mesh, self.field.as_deref())?;
        let log = self.transfer.log;
        let range = resolve_range(self.transfer.range, log, field)?;
        let engine = if log {
            LogScale::new(range.0, range.1)
                .map_err(|e| at("transfer.range", e.to_string()))?
                .linear_transfer_function(&self.transfer.transfer)
        } else {
            self.transfer.transfer.clone()
        };
        let settings = RenderSettings {
            camera: self.camera,
            size: self.size,
            field: Some(field.name.clone()),
            transfer: engine,
            range: Some(range),
            unit_distance: self.unit_distance,
            options: self.options.clone(),
        };
        Ok(Resolved { settings, field: field.name.clone(), range, display: self.transfer.transfer.clone(), log })
    }

    /// Reads a state from its JSON text.
    pub fn parse(text: &str) -> Result<ViewState, StateError> {
        let value: Value = serde_json::from_str(text).map_err(|e| whole(format!("not valid JSON: {e}")))?;
        ViewState::from_value(&value)
    }

    /// Reads a state from a parsed JSON value.
    pub fn from_value(value: &Value) -> Result<ViewState, StateError> {
        let obj = value.as_object().ok_or_else(|| whole("a view state is a JSON object"))?;
        const KEYS: [&str; 16] = [
            "tetray_state",
            "field",
            "size",
            "camera",
            "transfer",
            "unit_distance",
            "integrator",
            "early_termination",
            "isosurfaces",
            "shade",
            "normals",
            "clip_planes",
            "background",
            "colorbar",
            "outline",
            "ui",
        ];
        if let Some(k) = obj.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(at(k, format!("unknown key (expected one of {})", KEYS.join(", "))));
        }
        match obj.get("tetray_state") {
            Some(v) if v.as_u64() == Some(STATE_VERSION) => {}
            Some(v) => {
                return Err(at("tetray_state", format!("version {v} is not one this tetray reads ({STATE_VERSION})")))
            }
            None => return Err(whole(format!("not a tetray view state: no \"tetray_state\": {STATE_VERSION}"))),
        }
        let field = match obj.get("field") {
            None | Some(Value::Null) => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(v) => return Err(at("field", format!("expected a field name, found {v}"))),
        };
        let size = match obj.get("size") {
            None => ImageSize { width: 512, height: 512 },
            Some(v) => {
                let items = v
                    .as_array()
                    .filter(|a| a.len() == 2)
                    .ok_or_else(|| at("size", format!("expected [width, height], found {v}")))?;
                let side = |i: usize| -> Result<u32, StateError> {
                    let path = format!("size[{i}]");
                    let n = items[i]
                        .as_u64()
                        .ok_or_else(|| at(&path, format!("expected a whole number, found {}", items[i])))?;
                    u32::try_from(n).map_err(|_| at(&path, format!("{n} is too large")))
                };
                ImageSize { width: side(0)?, height: side(1)? }
            }
        };
        let camera = camera_from_value(obj.get("camera").ok_or_else(|| whole("a view state needs a \"camera\""))?)?;
        let transfer = match obj.get("transfer") {
            None => TransferFile::new(TransferFunction::default_viridis()),
            Some(v) => presets::tetray_from_value(v).map_err(|e| at("transfer", e.to_string()))?,
        };
        let unit_distance = optional_number(obj, "unit_distance")?;
        let integrator = match obj.get("integrator") {
            None => IntegratorKind::Exact,
            Some(Value::String(s)) => match s.as_str() {
                "exact" => IntegratorKind::Exact,
                "bunyk" => IntegratorKind::Bunyk,
                "mip" => IntegratorKind::Mip,
                _ => return Err(at("integrator", format!("'{s}' is not exact, bunyk or mip"))),
            },
            Some(v) => return Err(at("integrator", format!("expected \"exact\", \"bunyk\" or \"mip\", found {v}"))),
        };
        let early_termination = optional_number(obj, "early_termination")?;
        let isosurfaces = match obj.get("isosurfaces") {
            None | Some(Value::Null) => Vec::new(),
            Some(v) => list(v, "isosurfaces")?
                .iter()
                .enumerate()
                .map(|(i, item)| isosurface_from_value(item, &format!("isosurfaces[{i}]")))
                .collect::<Result<_, _>>()?,
        };
        let clip_planes = match obj.get("clip_planes") {
            None | Some(Value::Null) => Vec::new(),
            Some(v) => list(v, "clip_planes")?
                .iter()
                .enumerate()
                .map(|(i, item)| clip_plane_from_value(item, &format!("clip_planes[{i}]")))
                .collect::<Result<_, _>>()?,
        };
        let shade = flag(obj, "shade")?;
        let normals = match obj.get("normals") {
            None => Normals::Smooth,
            Some(Value::String(s)) if s == "smooth" => Normals::Smooth,
            Some(Value::String(s)) if s == "flat" => Normals::Flat,
            Some(v) => return Err(at("normals", format!("expected \"smooth\" or \"flat\", found {v}"))),
        };
        let background = match obj.get("background") {
            None => Background::default(),
            Some(Value::String(s)) if s == "transparent" => Background::Transparent,
            Some(v) => {
                let rgb = vec3(v, "background")?;
                if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
                    return Err(at("background", format!("{v} must have components in [0, 1]")));
                }
                Background::Color(rgb)
            }
        };
        let state = ViewState {
            field,
            size,
            camera,
            transfer,
            unit_distance,
            options: RenderOptions {
                integrator,
                early_termination,
                isosurfaces,
                lighting: shade.then(Lighting::default),
                normals,
                clip_planes,
                ..RenderOptions::default()
            },
            background,
            colorbar: flag(obj, "colorbar")?,
            outline: flag(obj, "outline")?,
            ui: obj.get("ui").cloned().unwrap_or(Value::Null),
        };
        state.validate()?;
        Ok(state)
    }

    /// The JSON value of the state; [`ViewState::from_value`] reads it back to an equal state.
    pub fn to_value(&self) -> Value {
        let c = &self.camera;
        let mut camera = json!({"position": c.position, "focal_point": c.focal_point, "view_up": c.view_up});
        match c.projection {
            Projection::Perspective { view_angle_deg } => {
                camera["projection"] = json!("perspective");
                camera["view_angle"] = json!(view_angle_deg);
            }
            Projection::Orthographic { parallel_scale } => {
                camera["projection"] = json!("orthographic");
                camera["parallel_scale"] = json!(parallel_scale);
            }
        }
        // `to_json` writes every number so that it reads back exactly; the text is ours, so it parses.
        let transfer: Value =
            serde_json::from_str(&presets::to_json(&self.transfer)).expect("presets::to_json writes valid JSON");
        let o = &self.options;
        let mut state = Map::new();
        state.insert("tetray_state".into(), json!(STATE_VERSION));
        state.insert("field".into(), json!(self.field));
        state.insert("size".into(), json!([self.size.width, self.size.height]));
        state.insert("camera".into(), camera);
        state.insert("transfer".into(), transfer);
        state.insert("unit_distance".into(), json!(self.unit_distance));
        state.insert(
            "integrator".into(),
            json!(match o.integrator {
                IntegratorKind::Exact => "exact",
                IntegratorKind::Bunyk => "bunyk",
                IntegratorKind::Mip => "mip",
            }),
        );
        state.insert("early_termination".into(), json!(o.early_termination));
        let isos: Vec<Value> =
            o.isosurfaces.iter().map(|s| json!({"value": s.value, "color": s.rgb, "opacity": s.opacity})).collect();
        state.insert("isosurfaces".into(), Value::Array(isos));
        state.insert("shade".into(), json!(o.lighting.is_some()));
        let normals = match o.normals {
            Normals::Smooth => "smooth",
            Normals::Flat => "flat",
        };
        state.insert("normals".into(), json!(normals));
        let planes: Vec<Value> = o.clip_planes.iter().map(|p| json!({"point": p.point, "normal": p.normal})).collect();
        state.insert("clip_planes".into(), Value::Array(planes));
        state.insert(
            "background".into(),
            match self.background {
                Background::Transparent => json!("transparent"),
                Background::Color(rgb) => json!(rgb),
            },
        );
        state.insert("colorbar".into(), json!(self.colorbar));
        state.insert("outline".into(), json!(self.outline));
        if !self.ui.is_null() {
            state.insert("ui".into(), self.ui.clone());
        }
        Value::Object(state)
    }

    /// The state as pretty-printed JSON text.
    pub fn to_json(&self) -> String {
        // Serialising a `Value` cannot fail.
        let mut text = serde_json::to_string_pretty(&self.to_value()).expect("a JSON value serialises");
        text.push('\n');
        text
    }

    /// The 8-bit image of `image` as this state shows it: composited over its background, with the colour
    /// bar and bounding box when it asks for them (as `tetray render` writes its PNG).
    pub fn rgba8(&self, image: &crate::image::Image, resolved: &Resolved, bounds: &Bounds) -> Vec<u8> {
        let mut rgba = image.to_rgba8(self.background);
        annotate_rgba8(&mut rgba, image.width, image.height, self, resolved, bounds);
        rgba
    }
}

/// Draws the state's bounding box and colour bar into an 8-bit image of the state's view.
pub fn annotate_rgba8(
    rgba: &mut [u8],
    width: u32,
    height: u32,
    state: &ViewState,
    resolved: &Resolved,
    bounds: &Bounds,
) {
    if state.outline {
        annotate::draw_bounds(rgba, width, height, &state.camera, bounds, [255, 255, 255, 160]);
    }
    if state.colorbar {
        annotate::draw_colorbar(rgba, width, height, &resolved.display, resolved.range, resolved.log, &resolved.field);
    }
}

fn finite(v: &Value, path: &str) -> Result<f64, StateError> {
    v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| at(path, format!("expected a finite number, found {v}")))
}

fn vec3(v: &Value, path: &str) -> Result<[f64; 3], StateError> {
    let items =
        v.as_array().filter(|a| a.len() == 3).ok_or_else(|| at(path, format!("expected [x, y, z], found {v}")))?;
    Ok([
        finite(&items[0], &format!("{path}[0]"))?,
        finite(&items[1], &format!("{path}[1]"))?,
        finite(&items[2], &format!("{path}[2]"))?,
    ])
}

fn list<'a>(v: &'a Value, path: &str) -> Result<&'a Vec<Value>, StateError> {
    v.as_array().ok_or_else(|| at(path, format!("expected a list, found {v}")))
}

fn object<'a>(v: &'a Value, path: &str, keys: &[&str]) -> Result<&'a Map<String, Value>, StateError> {
    let obj = v.as_object().ok_or_else(|| at(path, format!("expected an object, found {v}")))?;
    if let Some(k) = obj.keys().find(|k| !keys.contains(&k.as_str())) {
        return Err(at(&format!("{path}.{k}"), format!("unknown key (expected one of {})", keys.join(", "))));
    }
    Ok(obj)
}

fn field<'a>(obj: &'a Map<String, Value>, path: &str, key: &str) -> Result<&'a Value, StateError> {
    obj.get(key).ok_or_else(|| at(path, format!("missing \"{key}\"")))
}

fn optional_number(obj: &Map<String, Value>, key: &str) -> Result<Option<f64>, StateError> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => finite(v, key).map(Some),
    }
}

fn flag(obj: &Map<String, Value>, key: &str) -> Result<bool, StateError> {
    match obj.get(key) {
        None => Ok(false),
        Some(Value::Bool(b)) => Ok(*b),
        Some(v) => Err(at(key, format!("expected true or false, found {v}"))),
    }
}

fn camera_from_value(v: &Value) -> Result<Camera, StateError> {
    let keys = ["position", "focal_point", "view_up", "projection", "view_angle", "parallel_scale"];
    let obj = object(v, "camera", &keys)?;
    let position = vec3(field(obj, "camera", "position")?, "camera.position")?;
    let focal_point = vec3(field(obj, "camera", "focal_point")?, "camera.focal_point")?;
    let view_up = match obj.get("view_up") {
        None => [0.0, 1.0, 0.0],
        Some(v) => vec3(v, "camera.view_up")?,
    };
    let projection = match obj.get("projection").and_then(Value::as_str).unwrap_or("perspective") {
        "perspective" => {
            if obj.contains_key("parallel_scale") {
                return Err(at("camera.parallel_scale", "a perspective camera has a view_angle, not a parallel_scale"));
            }
            let angle = match obj.get("view_angle") {
                None => 30.0,
                Some(v) => finite(v, "camera.view_angle")?,
            };
            Projection::Perspective { view_angle_deg: angle }
        }
        "orthographic" => {
            if obj.contains_key("view_angle") {
                return Err(at("camera.view_angle", "an orthographic camera has a parallel_scale, not a view_angle"));
            }
            Projection::Orthographic {
                parallel_scale: finite(field(obj, "camera", "parallel_scale")?, "camera.parallel_scale")?,
            }
        }
        other => {
            return Err(at("camera.projection", format!("'{other}' is not \"perspective\" or \"orthographic\"")));
        }
    };
    if let Some(p) = obj.get("projection").filter(|p| !p.is_string()) {
        return Err(at("camera.projection", format!("expected \"perspective\" or \"orthographic\", found {p}")));
    }
    Camera::look_at(position, focal_point, view_up, projection).map_err(|e| at("camera", e.to_string()))
}

fn isosurface_from_value(v: &Value, path: &str) -> Result<Isosurface, StateError> {
    let obj = object(v, path, &["value", "color", "opacity"])?;
    let value = finite(field(obj, path, "value")?, &format!("{path}.value"))?;
    let rgb = match obj.get("color") {
        None => [1.0; 3],
        Some(c) => vec3(c, &format!("{path}.color"))?,
    };
    if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(at(&format!("{path}.color"), format!("{rgb:?} must have components in [0, 1]")));
    }
    let opacity = match obj.get("opacity") {
        None => 0.5,
        Some(o) => finite(o, &format!("{path}.opacity"))?,
    };
    if !(0.0..=1.0).contains(&opacity) {
        return Err(at(&format!("{path}.opacity"), format!("{opacity} must be in [0, 1]")));
    }
    Ok(Isosurface { value, rgb, opacity })
}

fn clip_plane_from_value(v: &Value, path: &str) -> Result<ClipPlane, StateError> {
    let obj = object(v, path, &["point", "normal"])?;
    let point = vec3(field(obj, path, "point")?, &format!("{path}.point"))?;
    let normal = vec3(field(obj, path, "normal")?, &format!("{path}.normal"))?;
    if normal == [0.0; 3] {
        return Err(at(&format!("{path}.normal"), "a clip plane needs a non-zero normal"));
    }
    Ok(ClipPlane { point, normal })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> Mesh {
        crate::structured::default_dataset_with_size([5, 4, 3])
    }

    fn full_state() -> ViewState {
        let mut s = ViewState::initial(&Scene::new(mesh()).unwrap(), ImageSize { width: 40, height: 30 }).unwrap();
        s.field = Some("radius".into());
        s.camera.projection = Projection::Orthographic { parallel_scale: 0.1 + 0.2 };
        s.transfer.range = Some((0.1, 0.7));
        s.transfer.log = true;
        s.unit_distance = Some(1.0 / 3.0);
        s.options.integrator = IntegratorKind::Bunyk;
        s.options.early_termination = Some(0.99);
        s.options.isosurfaces = vec![Isosurface { value: 0.3, rgb: [1.0, 0.5, 0.25], opacity: 0.75 }];
        s.options.lighting = Some(Lighting::default());
        s.options.normals = Normals::Flat;
        s.options.clip_planes = vec![ClipPlane { point: [0.1, 0.2, 0.3], normal: [0.0, -1.0, 1e-3] }];
        s.background = Background::Transparent;
        s.colorbar = true;
        s.outline = true;
        s.ui = json!({"histogram_log": true});
        s
    }

    #[test]
    fn every_setting_round_trips_exactly() {
        let state = full_state();
        assert_eq!(ViewState::parse(&state.to_json()).unwrap(), state);
        let initial = ViewState::initial(&Scene::new(mesh()).unwrap(), ImageSize { width: 7, height: 9 }).unwrap();
        assert_eq!(ViewState::parse(&initial.to_json()).unwrap(), initial);
    }

    #[test]
    fn a_minimal_state_takes_the_defaults() {
        let state =
            ViewState::parse(r#"{"tetray_state": 1, "camera": {"position": [0, 0, 5], "focal_point": [0, 0, 0]}}"#)
                .unwrap();
        assert_eq!(state.size, ImageSize { width: 512, height: 512 });
        assert_eq!(state.camera.view_up, [0.0, 1.0, 0.0]);
        assert_eq!(state.camera.projection, Projection::Perspective { view_angle_deg: 30.0 });
        assert_eq!(state.transfer.transfer, TransferFunction::default_viridis());
        assert_eq!(state.options, RenderOptions::default());
        assert_eq!(state.options.normals, Normals::Smooth, "a state without normals reads as smooth");
        assert_eq!(state.background, Background::Color(defaults::BACKGROUND));
        let resolved = state.resolve(&mesh()).unwrap();
        assert_eq!(resolved.field, "density");
        assert_eq!(Some(resolved.range), mesh().field("density").unwrap().finite_range());
    }

    #[test]
    fn errors_name_the_place_in_the_json() {
        let base = full_state().to_value();
        let cases: Vec<(&str, Value, &str)> = vec![
            ("/camera/position/2", json!("x"), "camera.position[2]: expected a finite number"),
            ("/size/0", json!(0), "size: 0x30 must be between"),
            ("/size", json!([1, 2, 3]), "size: expected [width, height]"),
            ("/integrator", json!("fast"), "integrator: 'fast' is not"),
            ("/isosurfaces/0/opacity", json!(2), "isosurfaces[0].opacity: 2 must be in [0, 1]"),
            ("/clip_planes/0/normal", json!([0, 0, 0]), "clip_planes[0].normal: a clip plane needs"),
            ("/transfer/opacity", json!([[0, -1]]), "transfer: opacity[0]: opacity -1 must be >= 0"),
            ("/background", json!([2, 0, 0]), "background: [2,0,0] must have"),
            ("/early_termination", json!(1.5), "early_termination: 1.5 must be in (0, 1]"),
            ("/tetray_state", json!(2), "tetray_state: version 2"),
            ("/camera/focal_point", base["camera"]["position"].clone(), "camera: the camera position and focal"),
            ("/camera/projection", json!("fisheye"), "camera.projection: 'fisheye'"),
            ("/shade", json!("yes"), "shade: expected true or false"),
            ("/normals", json!("phong"), "normals: expected \"smooth\" or \"flat\", found \"phong\""),
        ];
        for (pointer, value, expected) in cases {
            let mut v = base.clone();
            *v.pointer_mut(pointer).unwrap() = value;
            let e = ViewState::from_value(&v).unwrap_err().to_string();
            assert!(e.starts_with(expected), "{pointer}: {e}");
        }
        let mut v = base.clone();
        v["zoom"] = json!(2);
        assert!(ViewState::from_value(&v).unwrap_err().to_string().starts_with("zoom: unknown key"));
        let mut v = base.clone();
        v["camera"]["fov"] = json!(2);
        assert!(ViewState::from_value(&v).unwrap_err().to_string().starts_with("camera.fov: unknown key"));
        let mut v = base;
        v["integrator"] = json!("mip");
        assert!(ViewState::from_value(&v).unwrap_err().to_string().contains("do not combine with the mip"));
        assert!(ViewState::parse("{").unwrap_err().to_string().starts_with("not valid JSON"));
        assert!(ViewState::parse("{}").unwrap_err().to_string().contains("not a tetray view state"));
    }

    #[test]
    fn resolving_checks_the_mesh_and_resamples_a_log_transfer_function() {
        let state = full_state();
        let resolved = state.resolve(&mesh()).unwrap();
        assert_eq!((resolved.field.as_str(), resolved.range, resolved.log), ("radius", (0.1, 0.7), true));
        assert_eq!(resolved.display, state.transfer.transfer);
        assert_ne!(resolved.settings.transfer, resolved.display, "a log transfer function is resampled");
        assert_eq!(resolved.settings.range, Some((0.1, 0.7)));
        assert_eq!(resolved.settings.options.integrator, IntegratorKind::Bunyk);
        let mut missing = state.clone();
        missing.field = Some("nope".into());
        assert!(missing.resolve(&mesh()).unwrap_err().to_string().contains("no field named 'nope'"));
        let mut negative = state;
        negative.transfer.range = Some((-1.0, 1.0));
        assert!(negative.resolve(&mesh()).unwrap_err().to_string().contains("logarithmic scale needs a positive"));
    }

    #[test]
    fn the_ui_settings_come_back_untouched() {
        let mut v = full_state().to_value();
        v["ui"] = json!({"panels": ["tf", "modes"], "nested": {"x": 1.5}});
        let state = ViewState::from_value(&v).unwrap();
        assert_eq!(state.to_value()["ui"], v["ui"]);
    }
}
