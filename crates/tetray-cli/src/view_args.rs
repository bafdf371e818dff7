//! The options that describe one view (field, size, camera, transfer function, modes, background,
//! annotations, or a state file), shared by `tetray render` and `tetray view`, and the [`ViewState`]
//! they make: the one form every front end renders, so the viewer's image of a view equals `tetray
//! render`'s.

use crate::tf_args::{choose_field, TransferArgs};
use crate::{fail, CliError};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::defaults::FieldChoice;
use tetray::frame::ImageSize;
use tetray::image::Background;
use tetray::integrate::surfaces::{ClipPlane, Isosurface, Lighting, Normals};
use tetray::integrate::IntegratorKind;
use tetray::presets::TransferFile;
use tetray::render::RenderOptions;
use tetray::state::ViewState;
use tetray::Mesh;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum IntegratorArg {
    /// Exact emission-absorption, split at every transfer-function node (default).
    Exact,
    /// The seed paper's section 2.5 formula, as printed.
    Bunyk,
    /// Maximum intensity projection (exact per cell).
    Mip,
}

/// [`tetray::defaults::BACKGROUND`] as the option writes it (a test holds them equal).
const DEFAULT_BACKGROUND: &str = "0.12,0.12,0.15";

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum NormalsArg {
    /// Point gradients interpolated linearly in each cell (default).
    Smooth,
    /// Each cell's constant gradient: faceted surfaces.
    Flat,
}

/// The options a state file fixes, so that they cannot be given with `--state`.
const STATE_FIXES: [&str; 26] = [
    "scalar",
    "azimuth",
    "elevation",
    "roll",
    "zoom",
    "ortho",
    "view_angle",
    "position",
    "focal",
    "up",
    "tf",
    "tf_preset",
    "colormap",
    "range",
    "log_scale",
    "opacity_scale",
    "unit_distance",
    "integrator",
    "early_termination",
    "iso",
    "shade",
    "normals",
    "clip",
    "colorbar",
    "outline",
    "background",
];

/// What one view shows, as options: shared by `tetray render` and `tetray view`, and turned into a
/// [`ViewState`] (the form a state file, the viewer and Python share) by [`ViewOptions::state`].
#[derive(Args, Debug)]
pub struct ViewOptions {
    /// Field to render (default: the mesh's first field; PLOT3D: density).
    #[arg(long, value_name = "NAME")]
    pub scalar: Option<String>,
    /// Image size, WIDTHxHEIGHT or a single number for a square (default 512x512, or the state's).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<ImageSize>,
    /// Start from the view a state file describes (written by `tetray view`, `--save-state` or the
    /// Python package): camera, field, transfer function, modes, background and annotations. `--size`
    /// may change its size; the options it fixes cannot be given with it.
    #[arg(long, value_name = "FILE", conflicts_with_all = STATE_FIXES)]
    pub state: Option<PathBuf>,
    /// Camera azimuth about the view-up axis, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Camera elevation, degrees.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Camera roll about the view direction, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub roll: f64,
    /// Zoom factor (> 1 magnifies).
    #[arg(long, default_value_t = 1.0)]
    pub zoom: f64,
    /// Orthographic instead of perspective projection.
    #[arg(long)]
    pub ortho: bool,
    /// Perspective view angle (full, vertical), degrees.
    #[arg(long, default_value_t = 30.0)]
    pub view_angle: f64,
    /// Explicit camera position X,Y,Z (needs --focal; overrides azimuth/elevation/roll).
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub position: Option<[f64; 3]>,
    /// Explicit focal point X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub focal: Option<[f64; 3]>,
    /// Explicit view-up vector X,Y,Z (default 0,1,0).
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub up: Option<[f64; 3]>,
    #[command(flatten)]
    pub transfer: TransferArgs,
    /// Opacity unit distance in world units (default: bounding-box diagonal / 100).
    #[arg(long)]
    pub unit_distance: Option<f64>,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Exact)]
    pub integrator: IntegratorArg,
    /// Stop each ray once its opacity reaches T (default 0.999 when given without a value).
    #[arg(long, value_name = "T", num_args = 0..=1, default_missing_value = "0.999")]
    pub early_termination: Option<f64>,
    /// An isosurface VALUE[:R,G,B[:OPACITY]] (data units; colour in [0, 1], default white; opacity in [0, 1],
    /// default 0.5), lit with the normal at the crossing (see --normals) and composited in depth order with the
    /// volume. Repeatable.
    #[arg(long, value_name = "SPEC", value_parser = parse_iso, allow_negative_numbers = true)]
    pub iso: Vec<Isosurface>,
    /// Gradient lighting of the volume with a headlight (shaded volume rendering).
    #[arg(long)]
    pub shade: bool,
    /// Normals of isosurfaces and --shade: smooth (point gradients interpolated in each cell) or flat (each
    /// cell's own gradient).
    #[arg(long, value_enum, default_value_t = NormalsArg::Smooth)]
    pub normals: NormalsArg,
    /// A clipping plane PX,PY,PZ:NX,NY,NZ (a point and a normal, world coordinates); the side the normal
    /// points to is kept. Repeatable.
    #[arg(long, value_name = "PLANE", value_parser = parse_plane, allow_negative_numbers = true)]
    pub clip: Vec<ClipPlane>,
    /// Draw a colour bar with the scalar range and the field's name into the PNG (the default when
    /// tetray chooses the transfer function, i.e. without --tf).
    #[arg(long)]
    pub colorbar: bool,
    /// No colour bar, also when tetray chooses the transfer function.
    #[arg(long, conflicts_with_all = ["colorbar", "state"])]
    pub no_colorbar: bool,
    /// Draw the mesh's bounding box into the PNG.
    #[arg(long)]
    pub outline: bool,
    /// Background colour R,G,B in [0, 1], or `transparent` for a PNG with alpha (default: tetray's dark
    /// slate).
    #[arg(long, default_value = DEFAULT_BACKGROUND, value_parser = parse_background)]
    pub background: Background,
}

/// A view's options made ready before the mesh is read: the state file read, the transfer function
/// loaded (bad files fail early).
pub struct LoadedView {
    pub from_file: Option<ViewState>,
    pub transfer: TransferFile,
    /// tetray chooses the transfer function (no `--tf`, no state): [`ViewOptions::choose_transfer`]
    /// makes it from the histogram once the scene exists, and the PNG gets a colour bar by default.
    pub chosen: bool,
}

impl ViewOptions {
    /// Checks the options against each other and reads the state and transfer-function files.
    pub fn load(&self) -> Result<LoadedView, CliError> {
        if let Some(t) = self.early_termination {
            if !(t > 0.0 && t <= 1.0) {
                return Err(fail(format!("--early-termination {t} must be in (0, 1]")));
            }
        }
        if matches!(self.integrator, IntegratorArg::Mip) && !self.iso.is_empty() {
            return Err(fail("--iso composites surfaces with the volume; it does not combine with --integrator mip"));
        }
        if self.position.is_some() != self.focal.is_some() {
            return Err(fail("--position and --focal go together"));
        }
        let from_file = self.state.as_deref().map(read_state).transpose()?;
        let transfer = match &from_file {
            Some(s) => s.transfer.clone(),
            None => self.transfer.load()?.0,
        };
        let chosen = from_file.is_none() && self.transfer.is_default();
        Ok(LoadedView { from_file, transfer, chosen })
    }

    /// The field these options render on `mesh`: the state's, `--scalar`, or the default rule
    /// ([`tetray::defaults::choose_field`], which may give the uniform medium of a mesh without a field
    /// that varies).
    pub fn field_choice(&self, loaded: &LoadedView, mesh: &Mesh, mesh_name: &str) -> Result<FieldChoice, CliError> {
        let scalar = match &loaded.from_file {
            Some(s) => s.field.as_deref(),
            None => self.scalar.as_deref(),
        };
        match scalar {
            Some(_) => Ok(FieldChoice::Field { name: choose_field(mesh, scalar, mesh_name)?.name.clone(), note: None }),
            None => tetray::defaults::choose_field(mesh, None).map_err(|e| fail(format!("{mesh_name}: {e}"))),
        }
    }

    /// Makes tetray's transfer function for `choice` once the scene exists, when the options leave it to
    /// tetray (or when the field is the uniform medium, which has no value to map), over `range` when
    /// given and `--range` is not (an animation's range over all its steps), else the field's.
    pub fn choose_transfer(
        &self,
        loaded: &mut LoadedView,
        scene: &tetray::Scene,
        choice: &FieldChoice,
        range: Option<(f64, f64)>,
        mesh_name: &str,
    ) -> Result<(), CliError> {
        let uniform = matches!(choice, FieldChoice::Uniform { .. });
        if loaded.chosen || (uniform && loaded.from_file.is_none()) {
            loaded.transfer = self.transfer.chosen(scene, choice, self.unit_distance, range, mesh_name)?;
            loaded.chosen = !uniform;
        }
        Ok(())
    }

    /// Whether the 8-bit image gets a colour bar or outline.
    pub fn annotated(&self, loaded: &LoadedView) -> bool {
        match &loaded.from_file {
            Some(s) => s.colorbar || s.outline,
            None => self.colorbar || self.outline,
        }
    }

    /// The camera, turned `extra_azimuth` degrees further (an orbit's frames), or its explicit placement.
    pub fn camera(&self, bounds: &tetray::mesh::Bounds, extra_azimuth: f64) -> Result<Camera, CliError> {
        let args = self;
        Ok(match (args.position, args.focal) {
            (Some(position), Some(focal)) => {
                let projection = if args.ortho {
                    Projection::Orthographic { parallel_scale: 0.5 * bounds.diagonal() / args.zoom }
                } else {
                    Projection::Perspective { view_angle_deg: args.view_angle }
                };
                Camera::look_at(position, focal, args.up.unwrap_or([0.0, 1.0, 0.0]), projection)?
            }
            _ => {
                let orbit = Orbit {
                    azimuth_deg: args.azimuth + extra_azimuth,
                    elevation_deg: args.elevation,
                    roll_deg: args.roll,
                    zoom: args.zoom,
                    orthographic: args.ortho,
                    view_angle_deg: args.view_angle,
                };
                Camera::orbit(bounds, &orbit)?
            }
        })
    }

    /// The state to render: the state file's (with `--size`), or the one the options describe, with the
    /// camera turned `extra_azimuth` degrees.
    pub fn state(
        &self,
        loaded: &LoadedView,
        field: &str,
        bounds: &tetray::mesh::Bounds,
        extra_azimuth: f64,
    ) -> Result<ViewState, CliError> {
        let args = self;
        if let Some(state) = &loaded.from_file {
            let mut state = state.clone();
            if let Some(size) = args.size {
                state.size = size;
            }
            return Ok(state);
        }
        Ok(ViewState {
            field: Some(field.to_string()),
            size: args.size.unwrap_or(ImageSize { width: 512, height: 512 }),
            camera: args.camera(bounds, extra_azimuth)?,
            transfer: loaded.transfer.clone(),
            unit_distance: args.unit_distance,
            options: RenderOptions {
                integrator: match args.integrator {
                    IntegratorArg::Exact => IntegratorKind::Exact,
                    IntegratorArg::Bunyk => IntegratorKind::Bunyk,
                    IntegratorArg::Mip => IntegratorKind::Mip,
                },
                isosurfaces: args.iso.clone(),
                lighting: args.shade.then(Lighting::default),
                normals: match args.normals {
                    NormalsArg::Smooth => Normals::Smooth,
                    NormalsArg::Flat => Normals::Flat,
                },
                clip_planes: args.clip.clone(),
                early_termination: args.early_termination,
                ..RenderOptions::default()
            },
            background: args.background,
            colorbar: args.colorbar || (loaded.chosen && !args.no_colorbar),
            outline: args.outline,
            ui: serde_json::Value::Null,
        })
    }
}

/// Reads a state file; errors name the file and the place in it.
fn read_state(path: &Path) -> Result<ViewState, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read {}: {e}", path.display())))?;
    ViewState::parse(&text).map_err(|e| fail(format!("{}: {e}", path.display())))
}

fn parse_size(s: &str) -> Result<ImageSize, String> {
    let parse = |t: &str| t.trim().parse::<u32>().map_err(|_| format!("'{t}' is not a whole number of pixels"));
    let (w, h) = match s.split_once(['x', 'X']) {
        Some((w, h)) => (parse(w)?, parse(h)?),
        None => {
            let n = parse(s)?;
            (n, n)
        }
    };
    if w == 0 || h == 0 || w > 32768 || h > 32768 {
        return Err(format!("image size {w}x{h} must be between 1x1 and 32768x32768"));
    }
    Ok(ImageSize { width: w, height: h })
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, z] = parts[..] else { return Err(format!("'{s}' is not X,Y,Z")) };
    let p =
        |t: &str| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or(format!("'{t}' is not a finite number"));
    Ok([p(x)?, p(y)?, p(z)?])
}

fn parse_iso(s: &str) -> Result<Isosurface, String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.is_empty() || parts.len() > 3 {
        return Err(format!("'{s}' is not VALUE[:R,G,B[:OPACITY]]"));
    }
    let value = parts[0]
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or(format!("'{}' is not a finite iso-value", parts[0]))?;
    let rgb = match parts.get(1) {
        Some(c) => parse_vec3(c)?,
        None => [1.0; 3],
    };
    if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(format!("isosurface colour in '{s}' must have components in [0, 1]"));
    }
    let opacity = match parts.get(2) {
        Some(o) => o.trim().parse::<f64>().map_err(|_| format!("'{o}' is not a number"))?,
        None => 0.5,
    };
    if !(0.0..=1.0).contains(&opacity) {
        return Err(format!("isosurface opacity {opacity} must be in [0, 1]"));
    }
    Ok(Isosurface { value, rgb, opacity })
}

fn parse_plane(s: &str) -> Result<ClipPlane, String> {
    let Some((point, normal)) = s.split_once(':') else { return Err(format!("'{s}' is not PX,PY,PZ:NX,NY,NZ")) };
    let (point, normal) = (parse_vec3(point)?, parse_vec3(normal)?);
    if normal == [0.0; 3] {
        return Err(format!("clip plane '{s}' has a zero normal"));
    }
    Ok(ClipPlane { point, normal })
}

fn parse_background(s: &str) -> Result<Background, String> {
    if s.eq_ignore_ascii_case("transparent") {
        return Ok(Background::Transparent);
    }
    let c = parse_vec3(s)?;
    if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(format!("background '{s}' must have components in [0, 1]"));
    }
    Ok(Background::Color(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_background_is_the_engine_default() {
        assert_eq!(parse_background(DEFAULT_BACKGROUND).unwrap(), Background::Color(tetray::defaults::BACKGROUND));
    }

    #[test]
    fn sizes_and_vectors_parse_or_explain() {
        assert_eq!(parse_size("640x480").unwrap(), ImageSize { width: 640, height: 480 });
        assert_eq!(parse_size("128").unwrap(), ImageSize { width: 128, height: 128 });
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("axb").unwrap_err().contains("'a'"));
        assert_eq!(parse_vec3("1,-2,3.5").unwrap(), [1.0, -2.0, 3.5]);
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,2,nan").is_err());
        assert_eq!(parse_background("transparent").unwrap(), Background::Transparent);
        assert_eq!(parse_iso("0.5").unwrap(), Isosurface { value: 0.5, rgb: [1.0; 3], opacity: 0.5 });
        assert_eq!(parse_iso("-2:1,0,0:1").unwrap(), Isosurface { value: -2.0, rgb: [1.0, 0.0, 0.0], opacity: 1.0 });
        assert!(parse_iso("1:2,0,0").is_err() && parse_iso("1:1,0,0:1.5").is_err() && parse_iso("x").is_err());
        assert_eq!(
            parse_plane("0,0,1:0,0,-1").unwrap(),
            ClipPlane { point: [0.0, 0.0, 1.0], normal: [0.0, 0.0, -1.0] }
        );
        assert!(parse_plane("0,0,1").is_err() && parse_plane("0,0,1:0,0,0").is_err());
        assert!(parse_background("2,0,0").is_err());
    }
}
