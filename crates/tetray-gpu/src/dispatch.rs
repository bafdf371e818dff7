//! A frame's walk on the GPU: the buffers its chunks share, and the rounds of dispatches that take each
//! chunk's rays to their ends (every ray resuming where the last round left it).

use crate::layout::{chunk_records, FrameParams};
use crate::{check_cancel, Gpu, GpuError, GpuMesh, GpuStats};
use std::time::Duration;
use tetray::frame::Frame;
use tetray::render::{RayShader, RenderControl};

/// Bytes of state per ray (walk.wgsl, STATE_VEC4S).
pub(crate) const STATE_BYTES: u64 = 160;

/// One ray's record in a chunk: the walk's status, steps, hash, largest scalar; its light.
pub(crate) type RayResult = ([u32; 4], [f32; 4]);

/// One frame on the GPU: the scene's cells, what the frame uploaded, and the buffers its chunks reuse.
pub(crate) struct Walk<'m> {
    pub(crate) params: FrameParams,
    /// Non-empty parts of the points.
    pub(crate) point_parts: usize,
    pub(crate) mesh: &'m GpuMesh,
    pub(crate) points: Vec<wgpu::Buffer>,
    pub(crate) cell_values: wgpu::Buffer,
    pub(crate) breakpoints: wgpu::Buffer,
    pub(crate) intervals: wgpu::Buffer,
    pub(crate) pixels: wgpu::Buffer,
    pub(crate) entries: wgpu::Buffer,
    pub(crate) out: wgpu::Buffer,
    pub(crate) out_readback: wgpu::Buffer,
    pub(crate) state: wgpu::Buffer,
    pub(crate) pending: wgpu::Buffer,
    pub(crate) small_readback: wgpu::Buffer,
    pub(crate) timestamps: Option<(wgpu::QuerySet, wgpu::Buffer)>,
}

impl Walk<'_> {
    /// Walks the rays of `pixels` (at most a chunk) to their ends, round after round.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run(
        &mut self,
        gpu: &Gpu,
        frame: &Frame<'_>,
        pixels: &[u32],
        shader: Option<&RayShader<'_>>,
        control: RenderControl<'_>,
        stats: &mut GpuStats,
    ) -> Result<Vec<RayResult>, GpuError> {
        let n = pixels.len() as u32;
        let (records, entries) = chunk_records(frame, pixels, shader);
        gpu.queue.write_buffer(&self.pixels, 0, bytemuck::cast_slice(&records));
        if !entries.is_empty() {
            gpu.queue.write_buffer(&self.entries, 0, bytemuck::cast_slice(&entries));
        }
        let params = gpu.params(frame, &self.params, n);
        let mut group = vec![wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }];
        for (k, b) in self.mesh.cells.iter().enumerate() {
            group.push(wgpu::BindGroupEntry { binding: 1 + k as u32, resource: b.as_entire_binding() });
        }
        for (k, b) in self.points.iter().enumerate() {
            group.push(wgpu::BindGroupEntry { binding: 5 + k as u32, resource: b.as_entire_binding() });
        }
        for (binding, b) in [
            (9, &self.cell_values),
            (10, &self.mesh.boundary),
            (11, &self.pixels),
            (12, &self.entries),
            (13, &self.breakpoints),
            (14, &self.intervals),
            (16, &self.out),
            (17, &self.state),
            (18, &self.pending),
        ] {
            group.push(wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() });
        }
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("walk"),
            layout: &gpu.walk.get_bind_group_layout(0),
            entries: &group,
        });
        stats.chunks += 1;
        // A ray takes at most max_steps steps, so at most this many rounds (and one to see it finished).
        let most_rounds = (frame.mesh.tets().len() as u64 + 1).div_ceil(u64::from(gpu.options.step_budget)) + 2;
        let mut round = 0u32;
        loop {
            let words = self.params.words(frame, n, round, gpu.options.step_budget);
            gpu.queue.write_buffer(&params, 0, bytemuck::cast_slice(&words));
            gpu.queue.write_buffer(&self.pending, 0, &[0; 4]);
            let mut encoder =
                gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("walk") });
            {
                let timestamp_writes = self.timestamps.as_ref().map(|(set, _)| wgpu::ComputePassTimestampWrites {
                    query_set: set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                });
                let mut pass =
                    encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("walk"), timestamp_writes });
                pass.set_pipeline(&gpu.walk);
                pass.set_bind_group(0, &bind_group, &[]);
                pass.dispatch_workgroups(n.div_ceil(64), 1, 1);
            }
            if let Some((set, resolve)) = &self.timestamps {
                encoder.resolve_query_set(set, 0..2, resolve, 0);
                encoder.copy_buffer_to_buffer(resolve, 0, &self.small_readback, 0, 16);
            }
            encoder.copy_buffer_to_buffer(&self.pending, 0, &self.small_readback, 16, 4);
            gpu.queue.submit([encoder.finish()]);
            let small: Vec<u32> = gpu.read_back(&self.small_readback)?;
            stats.dispatches += 1;
            if self.timestamps.is_some() {
                let begin = u64::from(small[0]) | u64::from(small[1]) << 32;
                let end = u64::from(small[2]) | u64::from(small[3]) << 32;
                let ns = end.saturating_sub(begin) as f64 * f64::from(gpu.queue.get_timestamp_period());
                *stats.pass_time.get_or_insert(Duration::ZERO) += Duration::from_nanos(ns as u64);
            }
            if small[4] == 0 {
                break;
            }
            check_cancel(control)?;
            round += 1;
            if u64::from(round) > most_rounds {
                return Err(GpuError::Failed(format!("{} rays still walking after {round} rounds", small[4])));
            }
        }
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let bytes = u64::from(n) * 32;
        encoder.copy_buffer_to_buffer(&self.out, 0, &self.out_readback, 0, bytes);
        gpu.queue.submit([encoder.finish()]);
        let words: Vec<u32> = gpu.read_back_range(&self.out_readback, bytes)?;
        Ok(words
            .chunks_exact(8)
            .map(|c| ([c[0], c[1], c[2], c[3]], [c[4], c[5], c[6], c[7]].map(f32::from_bits)))
            .collect())
    }
}
