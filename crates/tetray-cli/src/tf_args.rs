//! The transfer-function options of `tetray render` (and of anything else that renders): which transfer
//! function, which colours, which scalar range, linear or logarithmic.
//!
//! `tetray render` flattens [`TransferArgs`] into its arguments and calls [`TransferArgs::build`] with the
//! field it renders; the result says what to give the engine ([`BuiltTransfer::engine`] and
//! [`BuiltTransfer::range`]) and what to show in a colour bar ([`BuiltTransfer::display`]).
//!
//! Precedence: `--range` over the file's `range` over the field's finite range; `--colormap` replaces the
//! colours of the file's (or the default) transfer function and keeps its opacity; `--log-scale` or the
//! file's `log: true` makes the mapping logarithmic.

use crate::{fail, CliError};
use clap::Args;
use std::path::PathBuf;
use tetray::histogram::LogScale;
use tetray::presets::{self, TransferFile};
use tetray::transfer::{OpacityNode, TransferFunction};
use tetray::{Field, Mesh};

#[derive(Args, Debug, Clone, Default)]
pub struct TransferArgs {
    /// Transfer function file: the paper's format (`scalar r g b opacity` per line, scalar in 0..255),
    /// tetray JSON (.json), or a ParaView colour-map preset file (.json).
    #[arg(long, value_name = "FILE")]
    pub tf: Option<PathBuf>,
    /// The preset to take from a ParaView file that holds several.
    #[arg(long, value_name = "NAME", requires = "tf")]
    pub tf_preset: Option<String>,
    /// Colours from a built-in map (viridis, inferno, magma, plasma, cool-warm), keeping the opacity.
    #[arg(long, value_name = "NAME")]
    pub colormap: Option<String>,
    /// Scalar range mapped onto the transfer function (default: the file's range, else the field's).
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Logarithmic mapping, u = (log10 s - log10 LO) / (log10 HI - log10 LO); the range must be positive.
    #[arg(long)]
    pub log_scale: bool,
    /// Multiply every opacity by F.
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub opacity_scale: Option<f64>,
}

/// A transfer function ready to render.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltTransfer {
    /// For `RenderSettings::transfer`: over linear `u` of `range` (resampled when `log`).
    pub engine: TransferFunction,
    /// For `RenderSettings::range`.
    pub range: (f64, f64),
    /// The transfer function as the user gave it (over logarithmic `u` when `log`): for colour bars and
    /// plots, with `range` and `log`.
    pub display: TransferFunction,
    pub log: bool,
    /// Where it came from, for messages: "default", a file name, "ParaView preset 'X'", a colour map.
    pub source: String,
}

impl TransferArgs {
    /// The transfer function and mapping settings named by the options, before any field is known.
    pub fn load(&self) -> Result<(TransferFile, String), CliError> {
        let (mut file, mut source) = match &self.tf {
            None => (TransferFile::new(TransferFunction::default_viridis()), "default".to_string()),
            Some(path) => {
                let file = presets::read_transfer_file(path, self.tf_preset.as_deref())?;
                let source = match &file.description {
                    Some(d) if d.starts_with("ParaView preset") => format!("{} ({d})", path.display()),
                    _ => path.display().to_string(),
                };
                (file, source)
            }
        };
        if let Some(name) = &self.colormap {
            let colors = presets::colormap(name).ok_or_else(|| {
                fail(format!(
                    "--colormap {name}: not a built-in colour map (built in: {})",
                    presets::names().join(", ")
                ))
            })?;
            file.transfer = TransferFunction::new(colors, file.transfer.opacity_nodes().to_vec())?;
            source += &format!(" with colour map {name}");
        }
        if let Some(f) = self.opacity_scale {
            if !(f.is_finite() && f >= 0.0) {
                return Err(fail(format!("--opacity-scale {f} must be finite and >= 0")));
            }
            let opacity: Vec<OpacityNode> =
                file.transfer.opacity_nodes().iter().map(|n| OpacityNode { u: n.u, opacity: n.opacity * f }).collect();
            file.transfer = TransferFunction::new(file.transfer.color_nodes().to_vec(), opacity)?;
        }
        if let Some(r) = &self.range {
            file.range = Some((r[0], r[1]));
        }
        file.log |= self.log_scale;
        Ok((file, source))
    }

    /// Whether tetray chooses the transfer function (no `--tf`): then it is made from the field's
    /// histogram once the scene exists ([`TransferArgs::chosen`]).
    pub fn is_default(&self) -> bool {
        self.tf.is_none()
    }

    /// tetray's transfer function for `choice` in `scene` ([`tetray::defaults::transfer`]), keeping what
    /// these options choose: `--colormap`, `--range` (else `range`, an animation's range over all its
    /// steps, when given), `--log-scale`, `--opacity-scale`.
    pub fn chosen(
        &self,
        scene: &tetray::Scene,
        choice: &tetray::defaults::FieldChoice,
        unit_distance: Option<f64>,
        range: Option<(f64, f64)>,
        mesh_name: &str,
    ) -> Result<TransferFile, CliError> {
        let colormap = match &self.colormap {
            Some(name) => {
                Some(presets::colormap(name).ok_or_else(|| fail(format!("--colormap {name}: not built in")))?)
            }
            None => None,
        };
        let request = tetray::defaults::TransferRequest {
            colormap,
            range: self.range.as_ref().map(|r| (r[0], r[1])).or(range),
            log: self.log_scale,
            unit_distance,
        };
        let cancel = Some(&crate::interrupt::INTERRUPTED);
        let mut file = match tetray::defaults::transfer_cancellable(scene, choice, &request, cancel) {
            Err(_) if crate::interrupt::interrupted() => return Err(Box::new(crate::interrupt::Interrupted)),
            made => made.map_err(|e| fail(format!("{mesh_name}: {e}")))?,
        };
        if let Some(f) = self.opacity_scale {
            let opacity: Vec<OpacityNode> =
                file.transfer.opacity_nodes().iter().map(|n| OpacityNode { u: n.u, opacity: n.opacity * f }).collect();
            file.transfer = TransferFunction::new(file.transfer.color_nodes().to_vec(), opacity)?;
        }
        Ok(file)
    }

    /// Everything a render needs for `field`: see [`BuiltTransfer`].
    pub fn build(&self, field: &Field) -> Result<BuiltTransfer, CliError> {
        let (file, source) = self.load()?;
        let range = resolve_range(file.range, file.log, field)?;
        let engine = if file.log {
            LogScale::new(range.0, range.1)?.linear_transfer_function(&file.transfer)
        } else {
            file.transfer.clone()
        };
        Ok(BuiltTransfer { engine, range, display: file.transfer, log: file.log, source })
    }
}

/// The range to map: the given one (checked), else the field's finite range; positive when `log`
/// ([`tetray::state::resolve_range`], the rule every front end shares).
pub fn resolve_range(given: Option<(f64, f64)>, log: bool, field: &Field) -> Result<(f64, f64), CliError> {
    Ok(tetray::state::resolve_range(given, log, field)?)
}

/// The field to render: `--scalar NAME`, else `density` when there is one (PLOT3D), else the first
/// ([`tetray::state::choose_field`]); errors name the mesh.
pub fn choose_field<'a>(mesh: &'a Mesh, scalar: Option<&str>, mesh_name: &str) -> Result<&'a Field, CliError> {
    if mesh.fields().is_empty() && scalar.is_some() {
        return Err(fail(format!(
            "{mesh_name}: the mesh has no scalar field (a PLOT3D grid needs its solution file: --q FILE)"
        )));
    }
    tetray::state::choose_field(mesh, scalar).map_err(|e| fail(format!("{mesh_name}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        transfer: TransferArgs,
    }

    fn args(line: &[&str]) -> TransferArgs {
        Cli::try_parse_from(std::iter::once("t").chain(line.iter().copied())).unwrap().transfer
    }

    #[test]
    fn defaults_are_the_engine_default_over_the_field_range() {
        let field = Field::point("p", vec![2.0, 5.0, f64::NAN, 3.0]);
        let built = args(&[]).build(&field).unwrap();
        assert_eq!(built.engine, TransferFunction::default_viridis());
        assert_eq!(built.display, built.engine);
        assert_eq!((built.range, built.log, built.source.as_str()), ((2.0, 5.0), false, "default"));
    }

    #[test]
    fn colormap_range_and_opacity_scale_apply() {
        let field = Field::point("p", vec![2.0, 5.0]);
        let built = args(&["--colormap", "magma", "--range", "-1", "1", "--opacity-scale", "2"]).build(&field).unwrap();
        assert_eq!(built.range, (-1.0, 1.0));
        assert_eq!(built.engine.color_nodes(), &presets::colormap("magma").unwrap()[..]);
        assert_eq!(built.engine.opacity_at(1.0), 12.0);
        assert!(built.source.contains("magma"));
        let e = args(&["--colormap", "rainbow"]).build(&field).unwrap_err().to_string();
        assert!(e.contains("rainbow") && e.contains("viridis"), "{e}");
        assert!(args(&["--opacity-scale", "-1"]).build(&field).is_err());
        assert!(args(&["--range", "3", "1"]).build(&field).is_err());
    }

    #[test]
    fn log_scale_resamples_for_the_engine_and_explains_bad_ranges() {
        let field = Field::point("p", vec![0.01, 1.0, 100.0]);
        let built = args(&["--log-scale"]).build(&field).unwrap();
        assert!(built.log);
        assert_eq!(built.range, (0.01, 100.0));
        assert_eq!(built.display, TransferFunction::default_viridis());
        // u = 0.5 of the logarithmic function is s = 1, linear u = 0.99 / 99.99.
        let x = (1.0 - 0.01) / (100.0 - 0.01);
        let (a, b) = (built.engine.color_at(x), built.display.color_at(0.5));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() <= presets::SAMPLING_TOLERANCE), "{a:?} {b:?}");
        let signed = Field::point("p", vec![-1.0, 0.5, 10.0]);
        let e = args(&["--log-scale"]).build(&signed).unwrap_err().to_string();
        assert!(e.contains("positive range") && e.contains("[-1, 10]") && e.contains("0.5"), "{e}");
        let e = args(&["--log-scale", "--range", "0", "1"]).build(&signed).unwrap_err().to_string();
        assert!(e.contains("the range [0, 1]"), "{e}");
        assert!(args(&["--log-scale", "--range", "0.5", "10"]).build(&signed).is_ok());
    }

    #[test]
    fn the_field_is_chosen_like_render_chooses_it() {
        let mesh = tetray::structured::default_dataset_with_size([3, 3, 3]);
        assert_eq!(choose_field(&mesh, None, "m").unwrap().name, "density");
        assert_eq!(choose_field(&mesh, Some("radius"), "m").unwrap().name, "radius");
        let e = choose_field(&mesh, Some("nope"), "m").unwrap_err().to_string();
        assert!(e.starts_with("m: ") && e.contains("nope"), "{e}");
        let constant = Field::point("c", vec![1.0, 1.0]);
        assert!(args(&[]).build(&constant).unwrap_err().to_string().contains("constant"));
    }
}
