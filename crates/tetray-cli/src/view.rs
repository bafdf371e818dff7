//! `tetray view`: the interactive viewer. Reads the mesh, does Prep I once, and serves the page of
//! `tetray-view` on the loopback interface until the process is stopped (Ctrl-C).

use crate::view_args::ViewOptions;
use crate::{fail, CliError};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Mesh file (.vtk, .vtu, .msh, .node/.ele, .off, or a PLOT3D grid with --q), or example:NAME for a
    /// dataset of `tetray fetch --list`. Without one, the built-in default dataset.
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    /// The view to start from (the page then sizes the image to its window).
    #[command(flatten)]
    pub view: ViewOptions,
    /// Address to listen on. Anything but loopback (127.0.0.1, ::1) lets other machines reach the viewer,
    /// protected by the token alone.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// A further name the page may be reached by (the `Host` header other machines send), e.g. this
    /// machine's full DNS name or its IP address with `--host 0.0.0.0`; repeatable. Bound to 0.0.0.0 or
    /// ::, the machine's host name is allowed without it.
    #[arg(long = "allow-host", value_name = "NAME")]
    pub allow_host: Vec<String>,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// Print the address without starting a browser.
    #[arg(long)]
    pub no_browser: bool,
    /// Worker threads for rendering (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Where frames are rendered: cpu (the exact engine) or gpu (the walk on a GPU through wgpu, uncertain
    /// rays on the CPU, and on the CPU too every frame the GPU does not render: lighting, isosurfaces,
    /// the bunyk integrator; a build with the `gpu` feature).
    #[arg(long, value_enum, default_value_t = crate::render::BackendArg::Cpu)]
    pub backend: crate::render::BackendArg,
}

#[cfg(not(feature = "view"))]
pub fn run(_: &ViewArgs) -> Result<(), CliError> {
    Err(fail(
        "this tetray was built without the viewer (cargo's --no-default-features); build it with the default \
         features: cargo install --path crates/tetray-cli",
    ))
}

#[cfg(feature = "view")]
pub fn run(args: &ViewArgs) -> Result<(), CliError> {
    use crate::render::load_mesh;
    use std::sync::Arc;
    use tetray::frame::ImageSize;
    use tetray_view::{Model, ServerConfig};

    let loaded = args.view.load()?;
    if let Some(n) = args.threads {
        if n == 0 {
            return Err(fail("--threads must be at least 1"));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| fail(format!("cannot start {n} threads: {e}")))?;
    }
    let (mut mesh, name, _, _) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let choice = args.view.field_choice(&loaded, &mesh, &name)?;
    if let Some(note) = choice.note() {
        eprintln!("{name}: {note}{}", crate::render::plot3d_hint(args.mesh.as_deref(), args.q.as_deref(), &mesh));
    }
    if choice.field() == tetray::defaults::UNIFORM_FIELD {
        tetray::defaults::uniform_field(&mut mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    // Every field stays: the page switches between them. Prep I runs once, here.
    eprintln!(
        "tetray view: {name}: {} points, {} tetrahedra; building the connectivity",
        mesh.points().len(),
        mesh.tets().len()
    );
    let bounds = mesh.bounds();
    let (scene, _) = tetray::Scene::new_reordered(mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    let mut loaded = loaded;
    args.view.choose_transfer(&mut loaded, &scene, &choice, None, &name)?;
    let mut state = args.view.state(&loaded, choice.field(), &bounds, 0.0)?;
    if args.view.size.is_none() && loaded.from_file.is_none() {
        state.size = ImageSize { width: 960, height: 720 };
    }
    if let Some(warning) = scene.dropped_cells_warning() {
        eprintln!("warning: {name}: {warning}");
    }
    let scene = Arc::new(scene);
    let model = Model::from_scene(scene.clone(), name, state)?;
    let model =
        match args.backend {
            crate::render::BackendArg::Cpu => model,
            #[cfg(feature = "gpu")]
            crate::render::BackendArg::Gpu => {
                let frames = tetray_view::GpuFrames::new(&scene).map_err(|e| fail(format!("--backend gpu: {e}")))?;
                eprintln!("tetray view: frames on {}", tetray_view::Frames::name(&frames));
                model.with_frames(Arc::new(frames))
            }
            #[cfg(not(feature = "gpu"))]
            crate::render::BackendArg::Gpu => return Err(fail(
                "this tetray was built without the GPU back end: build it with `cargo build --release -p tetray-cli \
                 --features gpu`",
            )),
        };
    let config = ServerConfig {
        host: args.host.clone(),
        port: args.port,
        allowed_hosts: args.allow_host.clone(),
        open_browser: !args.no_browser,
        ..ServerConfig::default()
    };
    tetray_view::serve(Arc::new(model), config)?;
    Ok(())
}
