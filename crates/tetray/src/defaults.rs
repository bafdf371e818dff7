//! What tetray chooses when the user does not: the field, the transfer function and the background of a
//! render given nothing but a mesh. Every front end (the CLI, the viewer, Python) takes its defaults from
//! here, so a mesh renders the same wherever nothing is chosen.
//!
//! * **Field.** The named one; else `density` when it varies (PLOT3D solutions have it), else the first
//!   field that varies, with a note saying which was taken when another was passed over. A mesh with no
//!   field at all, or only constant ones, renders its **shape** as a uniform translucent medium
//!   ([`FieldChoice::Uniform`]), instead of stopping on an empty range.
//! * **Transfer function.** Made from the field's histogram by
//!   [`auto_transfer`](crate::histogram::auto_transfer) (clear where most of the volume is, opaque where
//!   values are rare: fronts, boundary layers, tails), in the [`COLORMAP`] colours, scaled to an optical
//!   depth of [`DEPTH`] along a mean chord through the mesh, so that structure shows on any mesh at any
//!   scale. It is made once, into explicit nodes, so a saved state reproduces it exactly.
//! * **Background.** [`BACKGROUND`], a dark slate: emission shows against it as on black, and a dark
//!   colour map end stays distinguishable from empty space.
//!
//! ```
//! use tetray::defaults::{self, FieldChoice};
//! let mesh = tetray::structured::default_dataset_with_size([12, 10, 8]);
//! let scene = tetray::Scene::new(mesh).unwrap();
//! let choice = defaults::choose_field(&scene.mesh, None).unwrap();
//! assert_eq!(choice, FieldChoice::Field { name: "density".into(), note: None });
//! let tf = defaults::transfer(&scene, &choice, &defaults::TransferRequest::default()).unwrap();
//! assert!(tf.range.is_some() && !tf.log);
//! ```

use crate::histogram::{self, AutoOptions, Histogram, HistogramError};
use crate::mesh::{Association, Field, Mesh};
use crate::presets::{self, TransferFile};
use crate::state::{resolve_range, StateError};
use crate::transfer::{ColorNode, OpacityNode, TransferFunction};
use crate::Scene;
use std::sync::atomic::AtomicBool;

/// The default background, linear RGB in [0, 1]: a dark slate.
pub const BACKGROUND: [f64; 3] = [0.12, 0.12, 0.15];
/// The colour map of the default transfer function (Moreland's diverging map: both ends bright and
/// distinct from the background, the middle near white).
pub const COLORMAP: &str = "cool-warm";
/// The optical depth the default transfer function gives a mean chord through the mesh.
pub const DEPTH: f64 = 3.0;
/// The name of the field [`uniform_field`] adds to a mesh that has none worth rendering.
pub const UNIFORM_FIELD: &str = "uniform";
/// The colour of the uniform medium: a pale blue.
pub const UNIFORM_COLOR: [f64; 3] = [0.62, 0.76, 1.0];
/// The optical depth of the uniform medium along a mean chord: translucent, so the inside shows.
pub const UNIFORM_DEPTH: f64 = 1.5;

/// Which field a render shows.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldChoice {
    /// A field of the mesh; `note` says why it was taken when the rule passed over another.
    Field { name: String, note: Option<String> },
    /// No field varies: the shape as a uniform medium, with a note saying so. `field` is a constant field
    /// to carry it, or `None` when the mesh has no field at all (then [`uniform_field`] adds one). (A
    /// mesh whose fields have no finite value at all gets its first field, and that field's range error.)
    Uniform { field: Option<String>, note: String },
}

impl FieldChoice {
    /// The field to render ([`UNIFORM_FIELD`] for a mesh without fields).
    pub fn field(&self) -> &str {
        match self {
            FieldChoice::Field { name, .. } => name,
            FieldChoice::Uniform { field, .. } => field.as_deref().unwrap_or(UNIFORM_FIELD),
        }
    }

    /// What the rule passed over, if anything.
    pub fn note(&self) -> Option<&str> {
        match self {
            FieldChoice::Field { note, .. } => note.as_deref(),
            FieldChoice::Uniform { note, .. } => Some(note),
        }
    }
}

/// Whether a field has at least two different finite values.
pub fn varies(field: &Field) -> bool {
    matches!(field.finite_range(), Some((lo, hi)) if lo < hi)
}

/// The field to render: `named` (checked), else the default rule of the module documentation.
pub fn choose_field(mesh: &Mesh, named: Option<&str>) -> Result<FieldChoice, StateError> {
    if let Some(name) = named {
        return crate::state::choose_field(mesh, Some(name))
            .map(|f| FieldChoice::Field { name: f.name.clone(), note: None });
    }
    let fields = mesh.fields();
    let preferred = mesh.field("density").ok().or(fields.first());
    let Some(preferred) = preferred else {
        return Ok(FieldChoice::Uniform {
            field: None,
            note: "the mesh has no field: rendering its shape as a uniform medium".into(),
        });
    };
    if varies(preferred) {
        return Ok(FieldChoice::Field { name: preferred.name.clone(), note: None });
    }
    let what = |f: &Field| match f.finite_range() {
        Some((lo, _)) => format!("'{}' is constant ({lo})", f.name),
        None => format!("'{}' has no finite value", f.name),
    };
    match fields.iter().find(|f| varies(f)) {
        Some(f) => Ok(FieldChoice::Field {
            name: f.name.clone(),
            note: Some(format!("field {}: rendering '{}', the first field that varies", what(preferred), f.name)),
        }),
        None => match fields.iter().find(|f| f.finite_range().is_some()) {
            Some(constant) => {
                let list: Vec<String> = fields.iter().map(what).collect();
                Ok(FieldChoice::Uniform {
                    field: Some(constant.name.clone()),
                    note: format!("no field varies ({}): rendering the shape as a uniform medium", list.join(", ")),
                })
            }
            // Every value is NaN: rendering it is transparent, and its range error says so.
            None => Ok(FieldChoice::Field { name: preferred.name.clone(), note: None }),
        },
    }
}

/// Adds the constant point field [`UNIFORM_FIELD`] (zeros) to `mesh` for [`FieldChoice::Uniform`], unless
/// it is there.
pub fn uniform_field(mesh: &mut Mesh) -> Result<(), crate::MeshError> {
    if mesh.field(UNIFORM_FIELD).is_err() {
        mesh.add_field(Field::point(UNIFORM_FIELD, vec![0.0; mesh.points().len()]))?;
    }
    Ok(())
}

/// What the user did choose of the transfer function, which the default keeps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransferRequest {
    /// Colours (default [`COLORMAP`]).
    pub colormap: Option<Vec<ColorNode>>,
    /// Scalar range (default: the field's finite range).
    pub range: Option<(f64, f64)>,
    /// Logarithmic mapping.
    pub log: bool,
    /// Opacity unit distance (default: the bounding-box diagonal / 100, as the renderer's).
    pub unit_distance: Option<f64>,
}

fn problem(message: impl Into<String>) -> StateError {
    StateError { path: None, message: message.into() }
}

/// The mean chord through the scene in opacity unit distances (40 when the mesh has no volume).
fn mean_chord_units(scene: &Scene, unit_distance: Option<f64>) -> f64 {
    let unit = unit_distance.unwrap_or(scene.mesh.bounds().diagonal() / 100.0);
    let chord = histogram::mean_chord(&scene.mesh, &scene.topology) / unit;
    if chord.is_finite() && chord > 0.0 {
        chord
    } else {
        40.0
    }
}

/// The default transfer function for the field `choice` names in `scene` (see the module
/// documentation), with its range and log setting, as explicit nodes; the uniform medium for
/// [`FieldChoice::Uniform`] (whatever `request` says: there is no value to map).
pub fn transfer(scene: &Scene, choice: &FieldChoice, request: &TransferRequest) -> Result<TransferFile, StateError> {
    transfer_cancellable(scene, choice, request, None)
}

/// [`transfer`], stopping soon after `cancel` is set (the histogram of a large mesh takes a while) with
/// the error "cancelled".
pub fn transfer_cancellable(
    scene: &Scene,
    choice: &FieldChoice,
    request: &TransferRequest,
    cancel: Option<&AtomicBool>,
) -> Result<TransferFile, StateError> {
    let chord = mean_chord_units(scene, request.unit_distance);
    if let FieldChoice::Uniform { .. } = choice {
        // A range around the constant value (or 0, the added field's), wide enough for any magnitude.
        let value = scene.mesh.field(choice.field()).ok().and_then(|f| f.finite_range()).map_or(0.0, |r| r.0);
        let half = value.abs().max(1.0);
        let opacity = UNIFORM_DEPTH / chord;
        let tf = TransferFunction::new(
            vec![ColorNode { u: 0.0, rgb: UNIFORM_COLOR }],
            vec![OpacityNode { u: 0.0, opacity }],
        )
        .map_err(|e| problem(e.to_string()))?;
        return Ok(TransferFile {
            transfer: tf,
            range: Some((value - half, value + half)),
            log: false,
            description: Some("tetray's uniform medium (no field varies)".into()),
        });
    }
    let field = crate::state::choose_field(&scene.mesh, Some(choice.field()))?;
    let range = resolve_range(request.range, request.log, field)?;
    let histogram = Histogram::of_field_cancellable(&scene.mesh, field, range, 256, request.log, cancel)
        .map_err(|e| problem(format!("field '{}': {e}", field.name)))?;
    let colormap = match &request.colormap {
        Some(c) => c.clone(),
        None => presets::colormap(COLORMAP).expect("the default colour map is built in"),
    };
    let options = AutoOptions { colormap, target_depth: DEPTH, mean_chord: chord, ..AutoOptions::default() };
    let made = match histogram::auto_transfer(&histogram, &options) {
        Ok(made) => Some(made),
        // No volume in the range (a range beside the data, or values all NaN): nothing to shape.
        Err(HistogramError::Empty(..)) => None,
        Err(e) => return Err(problem(format!("field '{}': {e}", field.name))),
    };
    let cell = if field.association == Association::Cell { " (cell data)" } else { "" };
    // A field of a few values (a block id, a 0/1 flag) has only dominant modes, all of which the
    // histogram's rule makes clear: then a uniform opacity, coloured by value, shows the parts.
    let Some(made) = made.filter(|m| m.expected_depth >= 0.1 * DEPTH) else {
        let tf = TransferFunction::new(options.colormap, vec![OpacityNode { u: 0.0, opacity: DEPTH / chord }])
            .map_err(|e| problem(e.to_string()))?;
        return Ok(TransferFile {
            transfer: tf,
            range: Some(range),
            log: request.log,
            description: Some(format!(
                "tetray's default for '{}'{cell} over [{}, {}]: its histogram has no rare values (or none in the \
                 range), so a uniform opacity (optical depth {DEPTH} along a mean chord) coloured by value",
                field.name, range.0, range.1
            )),
        });
    };
    Ok(TransferFile {
        transfer: made.transfer,
        range: Some(range),
        log: request.log,
        description: Some(format!(
            "tetray's default: tf auto of '{}'{cell} over [{}, {}], optical depth {DEPTH} along a mean chord",
            field.name, range.0, range.1
        )),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh_with(fields: Vec<Field>) -> Mesh {
        let mut m = crate::structured::default_dataset_with_size([6, 5, 4]);
        m.retain_fields(|_| false);
        for f in fields {
            m.add_field(f).unwrap();
        }
        m
    }

    #[test]
    fn the_first_varying_field_is_taken_and_the_note_says_which_was_passed_over() {
        let n = crate::structured::default_dataset_with_size([6, 5, 4]).points().len();
        let m = mesh_with(vec![
            Field::point("density", vec![1.0; n]),
            Field::point("flat", vec![2.0; n]),
            Field::point("p", (0..n).map(|i| i as f64).collect()),
        ]);
        match choose_field(&m, None).unwrap() {
            FieldChoice::Field { name, note: Some(note) } => {
                assert_eq!(name, "p");
                assert!(note.contains("'density' is constant (1)") && note.contains("'p'"), "{note}");
            }
            other => panic!("{other:?}"),
        }
        // A named field is taken as named, constant or not.
        assert_eq!(choose_field(&m, Some("flat")).unwrap(), FieldChoice::Field { name: "flat".into(), note: None });
        assert!(choose_field(&m, Some("nope")).is_err());
    }

    #[test]
    fn no_field_or_only_constant_ones_give_the_uniform_medium() {
        let n = crate::structured::default_dataset_with_size([6, 5, 4]).points().len();
        assert!(matches!(choose_field(&mesh_with(vec![]), None).unwrap(), FieldChoice::Uniform { .. }));
        let m = mesh_with(vec![Field::point("material", vec![3.0; n]), Field::point("nan", vec![f64::NAN; n])]);
        match choose_field(&m, None).unwrap() {
            FieldChoice::Uniform { field, note } => {
                assert_eq!(field.as_deref(), Some("material"));
                assert!(
                    note.contains("'material' is constant (3)") && note.contains("'nan' has no finite value"),
                    "{note}"
                )
            }
            other => panic!("{other:?}"),
        }
        let scene = Scene::new(m).unwrap();
        let choice = choose_field(&scene.mesh, None).unwrap();
        let tf = transfer(&scene, &choice, &TransferRequest::default()).unwrap();
        assert_eq!(tf.range, Some((0.0, 6.0)));
        let mut m = mesh_with(vec![]);
        uniform_field(&mut m).unwrap();
        uniform_field(&mut m).unwrap();
        assert_eq!(m.fields().len(), 1);
        let scene = Scene::new(m).unwrap();
        let choice = FieldChoice::Uniform { field: None, note: String::new() };
        assert_eq!(choice.field(), UNIFORM_FIELD);
        let tf = transfer(&scene, &choice, &TransferRequest::default()).unwrap();
        // Uniform: one colour, one opacity, giving the stated depth along the mean chord.
        let (c, o) = tf.transfer.sample(0.5, false);
        assert_eq!(c, UNIFORM_COLOR);
        let chord = mean_chord_units(&scene, None);
        assert!((o * chord - UNIFORM_DEPTH).abs() < 1e-12, "{o} {chord}");
    }

    #[test]
    fn a_field_of_few_values_gets_a_uniform_opacity_not_an_empty_picture() {
        let mut mesh = crate::structured::default_dataset_with_size([10, 8, 6]);
        let odd: Vec<f64> = (0..mesh.tets().len()).map(|c| (c % 2) as f64).collect();
        mesh.add_field(Field::cell("odd", odd)).unwrap();
        let scene = Scene::new(mesh).unwrap();
        let choice = FieldChoice::Field { name: "odd".into(), note: None };
        let tf = transfer(&scene, &choice, &TransferRequest::default()).unwrap();
        let opacity: Vec<f64> = tf.transfer.opacity_nodes().iter().map(|n| n.opacity).collect();
        assert_eq!(opacity.len(), 1);
        assert!((opacity[0] * mean_chord_units(&scene, None) - DEPTH).abs() < 1e-9, "{opacity:?}");
    }

    #[test]
    fn the_default_transfer_function_is_the_same_whatever_the_cell_order() {
        let mesh = crate::structured::default_dataset_with_size([10, 8, 6]);
        let mut tets = mesh.tets().to_vec();
        tets.reverse();
        let mut reversed = Mesh::new(mesh.points().to_vec(), tets).unwrap();
        reversed.add_field(mesh.field("density").unwrap().clone()).unwrap();
        let choice = FieldChoice::Field { name: "density".into(), note: None };
        let a = transfer(&Scene::new(mesh).unwrap(), &choice, &TransferRequest::default()).unwrap();
        let b = transfer(&Scene::new(reversed).unwrap(), &choice, &TransferRequest::default()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn the_default_transfer_function_keeps_what_the_user_chose() {
        let scene = Scene::new(crate::structured::default_dataset_with_size([10, 8, 6])).unwrap();
        let density = FieldChoice::Field { name: "density".into(), note: None };
        let plain = transfer(&scene, &density, &TransferRequest::default()).unwrap();
        let field = scene.mesh.field("density").unwrap();
        assert_eq!(plain.range, field.finite_range());
        let cool_warm = presets::colormap(COLORMAP).unwrap();
        assert_eq!(plain.transfer.color_nodes(), &cool_warm[..]);
        let viridis = presets::colormap("viridis").unwrap();
        let request =
            TransferRequest { colormap: Some(viridis.clone()), range: Some((0.2, 0.9)), ..Default::default() };
        let chosen = transfer(&scene, &density, &request).unwrap();
        assert_eq!(chosen.range, Some((0.2, 0.9)));
        assert_eq!(chosen.transfer.color_nodes(), &viridis[..]);
        // Opaque somewhere, clear somewhere: it is the histogram's transfer function, not a constant.
        let opacities: Vec<f64> = chosen.transfer.opacity_nodes().iter().map(|n| n.opacity).collect();
        assert!(opacities.iter().any(|&o| o == 0.0) && opacities.iter().any(|&o| o > 0.0), "{opacities:?}");
        let radius = FieldChoice::Field { name: "radius".into(), note: None };
        assert!(transfer(&scene, &radius, &TransferRequest { range: Some((1.0, 1.0)), ..Default::default() }).is_err());
    }
}
