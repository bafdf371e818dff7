//! Who renders a model's frames: the CPU engine, unless a [`Frames`] back end is handed to the model
//! ([`crate::Model::with_frames`]). `tetray view --backend gpu` hands in [`GpuFrames`] (feature `gpu`):
//! the walk on a GPU, every ray it cannot certify on the CPU, and every frame it does not render
//! (lighting, isosurfaces, the bunyk integrator) by the CPU engine, so the viewer shows every
//! state it did before.

use tetray::render::RenderControl;
use tetray::{RenderError, RenderSettings, Rendered, Scene};

/// A back end for a model's frames.
pub trait Frames: Send + Sync {
    /// The frame of `settings` on `scene` (the model's), progressive, reported and cancellable through
    /// `control` as the CPU engine's; `None` where this back end does not render it, and the CPU engine
    /// then does.
    fn render(
        &self,
        scene: &Scene,
        settings: &RenderSettings,
        control: RenderControl<'_>,
    ) -> Option<Result<Rendered, RenderError>>;
    /// What renders (for the log).
    fn name(&self) -> String;
}

/// The GPU back end's frames ([`tetray_gpu`]) for one scene, whose cells go up once.
#[cfg(feature = "gpu")]
pub struct GpuFrames {
    gpu: tetray_gpu::Gpu,
    mesh: tetray_gpu::GpuMesh,
    /// The first failure of the GPU (not a refusal) is logged; its frames go to the CPU engine.
    warned: std::sync::atomic::AtomicBool,
}

#[cfg(feature = "gpu")]
impl GpuFrames {
    /// The first adapter wgpu finds, and `scene`'s cells on it. Hand it to the model of that scene only.
    pub fn new(scene: &Scene) -> Result<GpuFrames, tetray_gpu::GpuError> {
        let gpu = tetray_gpu::Gpu::new()?;
        let mesh = gpu.upload(scene)?;
        Ok(GpuFrames { gpu, mesh, warned: Default::default() })
    }
}

#[cfg(feature = "gpu")]
impl Frames for GpuFrames {
    fn render(
        &self,
        scene: &Scene,
        settings: &RenderSettings,
        control: RenderControl<'_>,
    ) -> Option<Result<Rendered, RenderError>> {
        use tetray_gpu::GpuError;
        match self.gpu.render_frame(&self.mesh, scene, settings, control) {
            Ok((rendered, _)) => Some(Ok(rendered)),
            Err(GpuError::Render(e)) => Some(Err(e)),
            Err(GpuError::Unsupported(_)) => None,
            Err(e) => {
                if !self.warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                    eprintln!("tetray view: the GPU failed ({e}); its frames go to the CPU engine");
                }
                None
            }
        }
    }

    fn name(&self) -> String {
        format!("the GPU ({})", self.gpu.adapter())
    }
}
