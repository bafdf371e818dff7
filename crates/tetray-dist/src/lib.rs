//! # tetray-dist: one image from many ranks, composited exactly
//!
//! Data-parallel rendering for meshes spread over processes, as simulations leave them: each rank holds
//! its own cells ([`partition`] makes parts from one mesh for tests and benchmarks), walks every pixel's
//! ray through them only, and emits one [`fragment::Fragment`] per contiguous run (where it starts and
//! ends, its light integrated from nothing). The runs of a ray through a conforming mesh never overlap,
//! and the emission-absorption integral composes over consecutive runs, so sorting a pixel's fragments
//! by depth and compositing them front to back gives the single-process image, whatever the shape of the
//! partition: compact parts, interleaved or striped ones that a ray enters many times, parts that are not
//! convex (IceT needs one visibility order of the ranks per view, which such partitions do not have).
//!
//! Fragments go to the rank that owns their pixel's tile (direct send, [`render`]), which composites
//! them; rank 0 gathers the image. The ranks talk through a [`comm::Communicator`]: [`comm::InProcess`]
//! runs them as threads (the tests), and `mpi_comm::Mpi` (the `mpi` feature: rsmpi over OpenMPI or MPICH)
//! implements the same trait over MPI. [`input`] (feature `io`, on by default) gives each rank its mesh
//! from a file and the figures the ranks agree on. `mpiexec -n N tetray render --distributed` (the CLI
//! with its `mpi` feature) renders one image with every option of `tetray render`; the `tetray-mpi`
//! program, with the engine's defaults, serves this crate's tests and benchmarks.
//!
//! ```
//! use tetray::camera::{Camera, Orbit};
//! use tetray::frame::ImageSize;
//! use tetray::{RenderSettings, Scene};
//! use tetray_dist::comm::{Communicator, InProcess};
//! use tetray_dist::partition::{extract, partition, Scheme};
//!
//! let mesh = tetray::structured::default_dataset_with_size([8, 7, 6]);
//! let camera = Camera::orbit(&mesh.bounds(), &Orbit::default()).unwrap();
//! let settings = RenderSettings::new(camera, ImageSize { width: 24, height: 24 });
//! let owner = partition(&mesh, 3, Scheme::SpaceFillingCurve);
//! let images = InProcess::run(3, |comm| {
//!     let scene = Scene::new(extract(&mesh, &owner, comm.rank() as u32).unwrap()).unwrap();
//!     tetray_dist::render(comm, &scene, &settings).unwrap().0
//! });
//! let whole = Scene::new(mesh.clone()).unwrap().render(&settings, Default::default()).unwrap().image;
//! let image = images[0].as_ref().unwrap();
//! let error = image.pixels.iter().zip(&whole.pixels).flat_map(|(a, b)| (0..4).map(move |k| (a[k] - b[k]).abs()));
//! assert!(error.fold(0.0, f32::max) < 1e-6);
//! ```

pub mod comm;
pub mod fragment;
#[cfg(feature = "io")]
pub mod input;
#[cfg(feature = "mpi")]
pub mod mpi_comm;
pub mod partition;
pub mod render;

pub use render::{render, render_with, Compositor, DistError, RankStats};
