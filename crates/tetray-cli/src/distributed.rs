//! `mpiexec -n N tetray render --distributed ...`: one image from the N ranks of an MPI job (the CLI built
//! with its `mpi` feature; `tetray_dist` does the work).
//!
//! **Where each rank's cells come from.** A file in as many pieces as there are ranks (a `.pvtu` of N
//! pieces, as a solver run on N ranks writes), or a pattern matching N files (`'part_%d.vtu'`,
//! `'rank_*.vtk'`, in their numbers' order), gives each rank its own piece. Anything else is read whole
//! by every rank, and each keeps the cells that `--partition` gives it (a space-filling curve by default,
//! METIS's graph partition with `metis`; `random` and `striped` are the adversarial partitions of the tests).
//!
//! **What the ranks agree on.** Rank 0 chooses the field and makes the view state (camera, transfer
//! function, range) exactly as `tetray render` does, and every rank renders that state: the range is the
//! field's over all ranks, the camera is placed on the bounds of all ranks, the unit distance is the
//! diagonal of those bounds / 100. With one file read whole, tetray's own transfer function comes from
//! the whole mesh's histogram (rank 0 prepares the whole mesh for it), so the image is the single-process
//! one within float rounding of the re-associated compositing sums. With one piece per rank it comes
//! from rank 0's piece (over the range of all): give `--tf`, `--preset` or `--state` for the
//! single-process colours.
//!
//! **What it does not do yet** (refused with the reason): orbits and series (`--frames`, `--time`),
//! animations, the bunyk integrator, early termination, the paper's degenerate-pixel remedies. Clipping,
//! isosurfaces and lighting are applied as on one process (smooth normals from point gradients whose
//! sums the ranks share at their common points). Rank 0 writes the image (PNG, `.npy` or `.pfm`) and `--stats-json` (every
//! rank's figures); `--stats` prints each rank's figures on stderr. A rank that fails ends the whole job
//! (`MPI_Abort`), after saying which rank and why, so that no rank waits forever.

use crate::render::{load_mesh, output_size, prepare, DegenerateArg, PartitionArg, RenderArgs};
use crate::{fail, CliError};
use std::time::Instant;
use tetray::annotate;
use tetray::state::ViewState;
use tetray_anim::OutputFormat;
use tetray_dist::comm::Communicator;
use tetray_dist::input::{from_rank0, global_bounds, global_range, own_piece};
use tetray_dist::mpi_comm::Mpi;
use tetray_dist::partition::{extract, partition, Scheme};

/// Runs this rank's part of a distributed render.
pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    refuse_unsupported(args)?;
    let Some((_universe, comm)) = Mpi::world() else { return Err(fail("MPI could not be initialised")) };
    match run_rank(&comm, args) {
        Ok(()) => Ok(()),
        Err(e) if comm.size() == 1 => Err(e),
        Err(e) => {
            // One write, so that the ranks' messages do not interleave.
            use std::io::Write;
            std::io::stderr().write_all(format!("tetray: error: rank {}: {e}\n", comm.rank()).as_bytes()).ok();
            comm.abort(1)
        }
    }
}

/// What a distributed render refuses before MPI starts (every rank sees the same arguments).
fn refuse_unsupported(args: &RenderArgs) -> Result<(), CliError> {
    let refused = [
        (args.frames > 1, "--frames (orbits)"),
        (args.time.is_some(), "--time (series)"),
        (args.piece.is_some(), "--piece"),
        (!matches!(args.degenerate_fix, DegenerateArg::None), "--degenerate-fix"),
        (args.progressive, "--progressive"),
    ];
    if let Some((_, what)) = refused.iter().find(|(used, _)| *used) {
        return Err(fail(format!("--distributed does not take {what} yet")));
    }
    let format = OutputFormat::choose(&args.output, args.format)?;
    if format.is_single_file() {
        return Err(fail("--distributed writes one image: give -o a .png, .npy or .pfm file"));
    }
    Ok(())
}

fn run_rank(comm: &Mpi, args: &RenderArgs) -> Result<(), CliError> {
    let (ranks, rank) = (comm.size(), comm.rank());
    let format = OutputFormat::choose(&args.output, args.format)?;
    let mut loaded = args.view.load()?;
    output_size(args, &loaded, format)?;
    let start = Instant::now();
    let piece = match &args.mesh {
        Some(path) => own_piece(comm, path, args.q.as_deref())?,
        None => None,
    };
    let own_pieces = piece.is_some();
    let (mut mesh, name) = match piece {
        Some(piece) => (piece, format!("{} (piece {rank})", args.mesh.as_ref().expect("a piece's file").display())),
        None => {
            let (mesh, name, _, _) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
            (mesh, name)
        }
    };
    let read_s = start.elapsed().as_secs_f64();
    // Rank 0's field, for every rank.
    let choice = args.view.field_choice(&loaded, &mesh, &name)?;
    let field = String::from_utf8_lossy(&from_rank0(comm, choice.field().as_bytes().to_vec())).into_owned();
    if field == tetray::defaults::UNIFORM_FIELD {
        tetray::defaults::uniform_field(&mut mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    mesh.retain_fields(|f| f.name == field);
    let bounds = if own_pieces { global_bounds(comm, mesh.bounds()) } else { mesh.bounds() };
    // The range over all ranks, unless given (one file read whole: the whole mesh's, as on one process).
    let given = match &loaded.from_file {
        Some(state) => state.transfer.range,
        None => loaded.transfer.range,
    };
    let range = match given {
        Some(range) => Some(range),
        None => global_range(comm, &mesh, &field),
    };

    // This rank's cells, prepared (Prep I). Rank 0 keeps the whole mesh only to make tetray's own transfer
    // function from it, as on one process.
    let own_transfer = loaded.chosen || matches!(choice, tetray::defaults::FieldChoice::Uniform { .. });
    let (part, whole) = if own_pieces {
        (mesh, None)
    } else {
        let scheme = match args.partition {
            PartitionArg::Sfc => Scheme::SpaceFillingCurve,
            PartitionArg::Random => Scheme::Random { seed: 11 },
            PartitionArg::Striped => Scheme::Striped { stripes: 5 },
            PartitionArg::Metis => Scheme::Metis,
        };
        let owner = partition(&mesh, ranks, scheme);
        let part = extract(&mesh, &owner, rank as u32).map_err(|e| fail(format!("{name}: rank {rank}'s part: {e}")))?;
        (part, (rank == 0 && own_transfer && ranks > 1).then_some(mesh))
    };
    let (scene, _) = prepare(part, args.no_reorder, &name)?;

    // Rank 0's view state, made as `tetray render` makes it, for every rank.
    let json = if rank == 0 {
        if own_transfer {
            // tetray's own transfer function: from the whole mesh where every rank has it, else rank 0's piece.
            let whole_scene = match whole {
                Some(whole) => Some(prepare(whole, args.no_reorder, &name)?.0),
                None => None,
            };
            let histogram_of = whole_scene.as_ref().unwrap_or(&scene);
            args.view.choose_transfer(&mut loaded, histogram_of, &choice, range, &name)?;
        }
        let mut state = args.view.state(&loaded, &field, &bounds, 0.0)?;
        if state.transfer.range.is_none() {
            state.transfer.range = range;
        }
        state.to_json()
    } else {
        String::new()
    };
    let json = String::from_utf8_lossy(&from_rank0(comm, json.into_bytes())).into_owned();
    let state = ViewState::parse(&json).map_err(|e| fail(format!("rank 0's view state: {e}")))?;
    if rank == 0 {
        if let Some(path) = &args.save_state {
            tetray::image::write_atomically(path, json.as_bytes())?;
        }
    }
    let resolved = state.resolve(&scene.mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    let compositor = match args.radix_k {
        Some(radix) => tetray_dist::Compositor::RadixK { radix: radix as usize },
        None => tetray_dist::Compositor::DirectSend,
    };
    let (image, stats) =
        tetray_dist::render_with(comm, &scene, &resolved.settings, compositor).map_err(|e| fail(e.to_string()))?;

    let mut figures = stats.figures(scene.mesh.tets().len());
    figures.insert(1, ("read_s", format!("{read_s:.6}")));
    if args.stats {
        let line: Vec<String> = figures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        use std::io::Write;
        std::io::stderr().write_all(format!("{}\n", line.join(", ")).as_bytes()).ok();
    }
    let json: Vec<String> = figures.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect();
    let all = comm.gather(format!("{{{}}}", json.join(", ")).into_bytes());
    let (Some(image), Some(all)) = (image, all) else { return Ok(()) };
    if state.colorbar || state.outline {
        let rgba = state.rgba8(&image, &resolved, &bounds);
        annotate::write_png(&args.output, &rgba, image.width, image.height)?;
    } else {
        image.save(&args.output, state.background)?;
    }
    if let Some(path) = &args.float_output {
        image.save(path, state.background)?;
    }
    if let Some(path) = &args.stats_json {
        let ranks: Vec<String> = all.iter().map(|b| String::from_utf8_lossy(b).into_owned()).collect();
        let dataset = args.mesh.as_ref().map_or("default dataset".to_string(), |p| p.display().to_string());
        let text = format!(
            "{{\"dataset\": {}, \"ranks\": [\n  {}\n]}}\n",
            serde_json::Value::String(dataset),
            ranks.join(",\n  ")
        );
        tetray::image::write_atomically(path, text.as_bytes())?;
    }
    if !args.quiet {
        eprintln!("wrote {} ({ranks} ranks)", args.output.display());
    }
    Ok(())
}
