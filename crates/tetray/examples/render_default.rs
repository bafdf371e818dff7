//! Renders the built-in default dataset with the library API and prints the frame's statistics.
//!
//! `cargo run --release -p tetray --example render_default -- out.png`

use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::image::Background;
use tetray::{RenderSettings, Scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "default.png".to_string());
    let scene = Scene::new(tetray::structured::default_dataset())?;
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default())?;
    let settings = RenderSettings::new(camera, ImageSize { width: 512, height: 512 });
    let rendered = scene.render(&settings, Default::default())?;
    rendered.image.save(out.as_ref(), Background::default())?;
    let s = &rendered.stats;
    println!(
        "prep I {:.3?}, prep II {:.3?}, ray casting {:.3?}, active pixels {}, steps {}, failed {}",
        scene.connectivity_time, s.prep2, s.ray_casting, s.rays.active_pixels, s.rays.cell_steps, s.rays.failed_rays
    );
    Ok(())
}
