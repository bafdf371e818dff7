//! `tetray tf`: make, convert and list transfer functions.
//!
//! * `tetray tf auto [MESH] [--q Q] [--scalar NAME] -o tf.txt|tf.json [--histogram hist.png]` builds a
//!   transfer function from the field's histogram (`tetray::histogram::auto_transfer`) and writes it in
//!   the paper's format or tetray JSON (by extension), with the range it was made for.
//! * `tetray tf convert IN -o OUT` reads any transfer-function file (paper format, tetray JSON, ParaView
//!   preset) and writes the paper's format or tetray JSON.
//! * `tetray tf plot [MESH] [--tf FILE ...] -o plot.png` draws a transfer function (chosen with the
//!   options `tetray render` takes, [`TransferArgs`]) over the field's histogram.
//! * `tetray tf list [FILE]` lists the built-in colour maps, or the presets in a ParaView file.

use crate::render::load_mesh;
use crate::tf_args::{choose_field, resolve_range, TransferArgs};
use crate::{fail, CliError};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use tetray::histogram::{self, AutoOptions, Histogram};
use tetray::presets::{self, TransferFile};
use tetray::topology::Topology;

#[derive(Args, Debug)]
pub struct TfArgs {
    #[command(subcommand)]
    pub command: TfCommand,
}

#[derive(Subcommand, Debug)]
pub enum TfCommand {
    /// Make a transfer function from a field's histogram: clear where most of the volume is, opaque where
    /// the data is rare (fronts, boundary layers, tails).
    Auto(AutoArgs),
    /// Convert a transfer function or ParaView preset to the paper's format (.txt, .tf, ...) or tetray JSON.
    Convert(ConvertArgs),
    /// Draw a transfer function over a field's histogram (log of the volume per bin).
    Plot(PlotArgs),
    /// List the built-in colour maps, or the presets in a ParaView preset file.
    List(ListArgs),
}

#[derive(Args, Debug)]
pub struct AutoArgs {
    /// Mesh file (.vtk, .vtu, .off, or a PLOT3D grid with --q). Without one, the built-in default dataset.
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    /// Field (default: density when there is one, else the mesh's first field).
    #[arg(long, value_name = "NAME")]
    pub scalar: Option<String>,
    /// Output transfer function: tetray JSON for .json, the paper's format otherwise.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Also draw the histogram (log of the volume per bin) with the opacity curve and colours to this PNG.
    #[arg(long, value_name = "PNG")]
    pub histogram: Option<PathBuf>,
    /// Colour map over the range.
    #[arg(long, default_value = "viridis", value_name = "NAME")]
    pub colormap: String,
    /// Histogram bins.
    #[arg(long, default_value_t = 256)]
    pub bins: usize,
    /// Scalar range (default: the field's finite range).
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Logarithmic scalar mapping (the range must be positive).
    #[arg(long)]
    pub log_scale: bool,
    /// Expected optical depth along a mean chord through the mesh (larger is more opaque).
    #[arg(long, default_value_t = 1.0, value_name = "D")]
    pub depth: f64,
    /// Opacity unit distance the transfer function is meant for (default: bounding-box diagonal / 100, as
    /// `tetray render` uses).
    #[arg(long, value_name = "L")]
    pub unit_distance: Option<f64>,
    /// Histogram the values themselves, each once, instead of the volume of the mesh at each value.
    #[arg(long)]
    pub by_count: bool,
    /// No summary on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input: the paper's format, tetray JSON, or a ParaView preset file.
    pub input: PathBuf,
    /// Output: tetray JSON for .json, the paper's format otherwise.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// The preset to take from a ParaView file that holds several.
    #[arg(long, value_name = "NAME")]
    pub tf_preset: Option<String>,
    /// Replace the colours by a built-in colour map.
    #[arg(long, value_name = "NAME")]
    pub colormap: Option<String>,
    /// Record this scalar range in the output.
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Record a logarithmic mapping in the output.
    #[arg(long)]
    pub log_scale: bool,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Mesh file (without one, the built-in default dataset).
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    /// Field (default: density when there is one, else the mesh's first field).
    #[arg(long, value_name = "NAME")]
    pub scalar: Option<String>,
    #[command(flatten)]
    pub transfer: TransferArgs,
    /// Output PNG.
    #[arg(short, long, value_name = "PNG")]
    pub output: PathBuf,
    /// Histogram bins.
    #[arg(long, default_value_t = 256)]
    pub bins: usize,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "640x320", value_parser = parse_plot_size)]
    pub size: (u32, u32),
}

fn parse_plot_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let parse = |t: &str| t.trim().parse::<u32>().ok().filter(|&n| (64..=8192).contains(&n));
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("'{s}': width and height must be whole numbers from 64 to 8192")),
    }
}

#[derive(Args, Debug)]
pub struct ListArgs {
    /// A ParaView preset file (without one: the built-in colour maps).
    pub file: Option<PathBuf>,
}

pub fn run(args: &TfArgs) -> Result<(), CliError> {
    match &args.command {
        TfCommand::Auto(a) => auto(a),
        TfCommand::Convert(a) => convert(a),
        TfCommand::Plot(a) => plot(a),
        TfCommand::List(a) => list(a),
    }
}

fn check_output_dir(path: &Path) -> Result<(), CliError> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) if !dir.is_dir() => Err(fail(format!("output directory {} does not exist", dir.display()))),
        _ => Ok(()),
    }
}

fn auto(args: &AutoArgs) -> Result<(), CliError> {
    check_output_dir(&args.output)?;
    if let Some(h) = &args.histogram {
        check_output_dir(h)?;
    }
    if args.bins == 0 || args.bins > 1 << 16 {
        return Err(fail(format!("--bins {} must be between 1 and 65536", args.bins)));
    }
    if !(args.depth.is_finite() && args.depth > 0.0) {
        return Err(fail(format!("--depth {} must be finite and > 0", args.depth)));
    }
    let colormap = presets::colormap(&args.colormap).ok_or_else(|| {
        fail(format!(
            "--colormap {}: not a built-in colour map (built in: {})",
            args.colormap,
            presets::names().join(", ")
        ))
    })?;
    let (mesh, name, _, _) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let field = choose_field(&mesh, args.scalar.as_deref(), &name)?;
    let range = resolve_range(args.range.as_ref().map(|r| (r[0], r[1])), args.log_scale, field)?;
    let hist = if args.by_count {
        Histogram::new(&field.values, None, range, args.bins, args.log_scale)?
    } else {
        Histogram::of_field(&mesh, field, range, args.bins, args.log_scale)?
    };
    let topology = Topology::build(&mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    let unit = args.unit_distance.unwrap_or(mesh.bounds().diagonal() / 100.0);
    if !(unit.is_finite() && unit > 0.0) {
        return Err(fail(format!("opacity unit distance {unit} must be finite and > 0")));
    }
    let chord = histogram::mean_chord(&mesh, &topology) / unit;
    let options = AutoOptions {
        colormap,
        target_depth: args.depth,
        mean_chord: if chord > 0.0 { chord } else { 40.0 },
        ..AutoOptions::default()
    };
    let made =
        histogram::auto_transfer(&hist, &options).map_err(|e| fail(format!("{name}, field '{}': {e}", field.name)))?;
    let scale = if args.log_scale { "logarithmic" } else { "linear" };
    let description = format!(
        "tetray tf auto: {name}, field '{}' over [{}, {}] ({scale}), {} bins by {}, colour map {}",
        field.name,
        range.0,
        range.1,
        args.bins,
        if args.by_count { "count" } else { "volume" },
        args.colormap
    );
    let file = TransferFile {
        transfer: made.transfer.clone(),
        range: Some(range),
        log: args.log_scale,
        description: Some(description),
    };
    presets::write_transfer_file(&args.output, &file)?;
    if let Some(path) = &args.histogram {
        let (w, h) = (640, 320);
        let label = format!("{} [{}]", field.name, name);
        let rgba = tetray::annotate::histogram_plot(&hist, &made.transfer, &label, w, h);
        tetray::annotate::write_png(path, &rgba, w, h)?;
    }
    if !args.quiet {
        let mode = if args.log_scale {
            histogram::LogScale::new(range.0, range.1)?.value(made.mode_u)
        } else {
            range.0 + made.mode_u * (range.1 - range.0)
        };
        let max = made.transfer.opacity_nodes().iter().map(|n| n.opacity).fold(0.0, f64::max);
        eprintln!(
            "wrote {}: '{}' over [{}, {}], clear at the mode {mode:.6} (u = {:.3}), {} opacity nodes up to {max:.3}, \
             expected optical depth {:.2} along a mean chord of {chord:.1} unit distances",
            args.output.display(),
            field.name,
            range.0,
            range.1,
            made.mode_u,
            made.transfer.opacity_nodes().len(),
            made.expected_depth,
        );
        if let Some(path) = &args.histogram {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

fn convert(args: &ConvertArgs) -> Result<(), CliError> {
    check_output_dir(&args.output)?;
    let mut file = presets::read_transfer_file(&args.input, args.tf_preset.as_deref())?;
    if let Some(name) = &args.colormap {
        let colors = presets::colormap(name).ok_or_else(|| {
            fail(format!("--colormap {name}: not a built-in colour map (built in: {})", presets::names().join(", ")))
        })?;
        file.transfer = tetray::transfer::TransferFunction::new(colors, file.transfer.opacity_nodes().to_vec())?;
    }
    if let Some(r) = &args.range {
        file.range = Some((r[0], r[1]));
    }
    file.log |= args.log_scale;
    if let Some((lo, hi)) = file.range {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) || (file.log && lo <= 0.0) {
            return Err(fail(format!(
                "range [{lo}, {hi}] must be finite with low < high{}",
                if file.log { " and positive for a logarithmic mapping" } else { "" }
            )));
        }
    }
    presets::write_transfer_file(&args.output, &file)?;
    Ok(())
}

fn plot(args: &PlotArgs) -> Result<(), CliError> {
    check_output_dir(&args.output)?;
    if args.bins == 0 || args.bins > 1 << 16 {
        return Err(fail(format!("--bins {} must be between 1 and 65536", args.bins)));
    }
    let (mesh, name, _, _) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let field = choose_field(&mesh, args.scalar.as_deref(), &name)?;
    let built = args.transfer.build(field)?;
    let hist = Histogram::of_field(&mesh, field, built.range, args.bins, built.log)?;
    let (w, h) = args.size;
    let label = format!("{} [{}], {}", field.name, name, built.source);
    let rgba = tetray::annotate::histogram_plot(&hist, &built.display, &label, w, h);
    tetray::annotate::write_png(&args.output, &rgba, w, h)?;
    Ok(())
}

fn list(args: &ListArgs) -> Result<(), CliError> {
    match &args.file {
        None => {
            println!("built-in colour maps (--colormap NAME):");
            for name in presets::names() {
                let nodes = presets::colormap(name).expect("listed maps exist");
                println!("  {name:<10} {} nodes", nodes.len());
            }
        }
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read {}: {e}", path.display())))?;
            let all = presets::parse_paraview(&text).map_err(|e| fail(format!("{}: {e}", path.display())))?;
            println!("{}: {} preset(s) (--tf-preset NAME)", path.display(), all.len());
            for p in all {
                let (lo, hi) = p.range();
                println!(
                    "  {:<40} {:<11} {:>4} colour points over [{lo}, {hi}]{}",
                    p.name,
                    p.color_space.paraview_name(),
                    p.rgb_points.len(),
                    if p.opacity_points.is_empty() {
                        String::new()
                    } else {
                        format!(", {} opacity points", p.opacity_points.len())
                    }
                );
            }
        }
    }
    Ok(())
}
