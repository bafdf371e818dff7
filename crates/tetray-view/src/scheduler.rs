//! One render thread per session: the latest state wins, a new state cancels the frame in flight, an
//! interacting state gets one coarse frame, a still state the full image refined pass by pass and then
//! its exact final frame; and flow control, at most [`MAX_UNACKNOWLEDGED`] frames on the wire.
//!
//! "The latest state wins" holds wherever a frame waits, not only while it renders: a frame of a state
//! that a newer one has superseded (see [`Currency`]) is dropped by the encoder and by the outbox, so a
//! final frame that finished just before the next state came is never sent after it.
//!
//! Three stages, each on its own thread so that none waits on another's work:
//!
//! * [`Scheduler::submit`] (the caller's thread, e.g. the WebSocket reader) replaces the pending job and
//!   raises the cancel flag of the frame in flight;
//! * the render thread takes the newest job and calls [`tetray::Scene::render`] on the rayon pool; for a
//!   still state the progress callback collects the pixels of the coarse passes (strides 8, 4, 2) and
//!   hands each finished pass to the encoder;
//! * the encoder thread turns pixels into JPEG / PNG / rgba32f payloads in order (so a refining frame never
//!   overtakes its state's final frame) and offers them to the [`Outbox`], which sends or holds them.
//!
//! Only std threads and locks: no async runtime, so the Python widget can use it unchanged.

use crate::encode;
use crate::model::Model;
use crate::protocol::Outgoing;
use serde_json::{json, Map, Value};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tetray::frame::ImageSize;
use tetray::image::{Background, Image};
use tetray::render::{RenderControl, TileReport};
use tetray::{RenderError, RenderSettings, Rendered};

/// Frames sent but not yet acknowledged, at most.
pub const MAX_UNACKNOWLEDGED: usize = 2;

/// The time a coarse frame (Prep II + ray casting) should take while the user drags.
pub const COARSE_BUDGET: Duration = Duration::from_millis(30);

/// Coarse strides, finest first.
pub const COARSE_STRIDES: [u32; 3] = [4, 8, 16];

/// The stride of the first coarse frame, before any frame has been timed.
pub const FIRST_COARSE_STRIDE: u32 = 8;

/// Strides of the refining frames, one after each progressive pass but the last.
const PASS_STRIDES: [u32; 3] = [8, 4, 2];

/// How a final frame is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FinalFormat {
    /// 8-bit PNG composited over the state's background (the default).
    Png,
    /// Raw little-endian premultiplied `f32` RGBA: exactly the engine's floats.
    Rgba32f,
}

impl FinalFormat {
    pub fn name(self) -> &'static str {
        match self {
            FinalFormat::Png => "png",
            FinalFormat::Rgba32f => "rgba32f",
        }
    }
}

/// How coarse and refining frames are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressFormat {
    /// 8-bit JPEG over the state's background (the default): small, fast, approximate.
    Jpeg,
    /// Raw `f32` RGBA, the engine's own values (for clients that analyse progress, and the tests).
    Rgba32f,
}

impl ProgressFormat {
    pub fn name(self) -> &'static str {
        match self {
            ProgressFormat::Jpeg => "jpeg",
            ProgressFormat::Rgba32f => "rgba32f",
        }
    }
}

/// How a session wants its frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formats {
    pub final_format: FinalFormat,
    pub progress_format: ProgressFormat,
}

impl Default for Formats {
    fn default() -> Self {
        Formats { final_format: FinalFormat::Png, progress_format: ProgressFormat::Jpeg }
    }
}

/// One state to render.
#[derive(Clone, Debug)]
pub struct Job {
    /// The `seq` of the state message.
    pub state_seq: u64,
    /// The resolved engine settings at the state's full size.
    pub settings: RenderSettings,
    pub background: Background,
    /// True while the user drags: one coarse frame only.
    pub interacting: bool,
    /// When the state message arrived (for `latency_ms`).
    pub received: Instant,
}

/// Which submission a frame belongs to.
#[derive(Clone, Copy, Debug)]
struct Ticket {
    /// 1 for the first state submitted, then one more for each.
    generation: u64,
    interacting: bool,
}

/// The newest submissions, which tell a frame still worth sending from a superseded one.
#[derive(Debug, Default)]
struct Currency {
    newest: AtomicU64,
    newest_still: AtomicU64,
}

impl Currency {
    /// The ticket of the state submitted now (submissions are serialised by the scheduler's lock).
    fn issue(&self, interacting: bool) -> Ticket {
        let generation = self.newest.fetch_add(1, Ordering::SeqCst) + 1;
        if !interacting {
            self.newest_still.store(generation, Ordering::SeqCst);
        }
        Ticket { generation, interacting }
    }

    /// A still state's frames are current until any newer state comes. An interacting state's coarse
    /// frame is current until a newer still state: the moves of one drag let each other's coarse frames
    /// finish (see [`Scheduler::submit`]), and what finishes is shown.
    fn is_current(&self, ticket: Ticket) -> bool {
        if ticket.interacting {
            ticket.generation > self.newest_still.load(Ordering::SeqCst)
        } else {
            ticket.generation == self.newest.load(Ordering::SeqCst)
        }
    }
}

/// A frame ready to be sent: its header (without `seq` and `latency_ms`, set when it goes out) and payload.
struct Frame {
    header: Map<String, Value>,
    payload: Vec<u8>,
    received: Instant,
    ticket: Ticket,
}

/// Flow control: frames go out while fewer than [`MAX_UNACKNOWLEDGED`] wait for an `ack`; meanwhile only
/// the newest frame is kept (frames come in state order, so a kept final frame is only replaced by a
/// frame of a newer state), and it is dropped if a newer state supersedes it before there is room.
pub struct Outbox {
    inner: Mutex<OutboxInner>,
    sink: Arc<dyn Fn(Outgoing) + Send + Sync>,
    currency: Currency,
}

struct OutboxInner {
    next_seq: u64,
    in_flight: VecDeque<u64>,
    held: Option<Frame>,
}

impl Outbox {
    fn new(sink: Arc<dyn Fn(Outgoing) + Send + Sync>) -> Outbox {
        Outbox {
            inner: Mutex::new(OutboxInner { next_seq: 1, in_flight: VecDeque::new(), held: None }),
            sink,
            currency: Currency::default(),
        }
    }

    fn offer(&self, frame: Frame) {
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        if !self.currency.is_current(frame.ticket) {
            return;
        }
        if inner.in_flight.len() < MAX_UNACKNOWLEDGED {
            self.send(&mut inner, frame);
        } else {
            inner.held = Some(frame);
        }
    }

    /// Sends under the lock, so that sequence numbers go out in order.
    fn send(&self, inner: &mut OutboxInner, mut frame: Frame) {
        let seq = inner.next_seq;
        inner.next_seq += 1;
        inner.in_flight.push_back(seq);
        frame.header.insert("seq".into(), json!(seq));
        frame.header.insert("latency_ms".into(), json!(ms(frame.received.elapsed())));
        (self.sink)(Outgoing::Binary(encode::envelope(&Value::Object(frame.header), &frame.payload)));
    }

    /// Sends a binary message outside flow control (a screenshot, which the client asked for): it takes
    /// the next `seq`, so that every binary message can be acknowledged alike, but it is never held and
    /// never counts against [`MAX_UNACKNOWLEDGED`].
    pub fn send_now(&self, mut header: Map<String, Value>, payload: &[u8]) {
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        header.insert("seq".into(), json!(inner.next_seq));
        inner.next_seq += 1;
        (self.sink)(Outgoing::Binary(encode::envelope(&Value::Object(header), payload)));
    }

    /// Acknowledges every frame up to `seq` (acknowledgements are cumulative, so a lost one costs nothing)
    /// and sends the held frame if there is room now.
    pub fn ack(&self, seq: u64) -> Result<(), String> {
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        if seq >= inner.next_seq {
            return Err(format!(
                "ack {seq}: no frame with that seq has been sent (the last is {})",
                inner.next_seq - 1
            ));
        }
        while inner.in_flight.front().is_some_and(|&s| s <= seq) {
            inner.in_flight.pop_front();
        }
        if inner.in_flight.len() < MAX_UNACKNOWLEDGED {
            if let Some(frame) = inner.held.take().filter(|f| self.currency.is_current(f.ticket)) {
                self.send(&mut inner, frame);
            }
        }
        Ok(())
    }

    /// Frames sent and not acknowledged.
    pub fn unacknowledged(&self) -> usize {
        self.inner.lock().unwrap_or_else(|e| e.into_inner()).in_flight.len()
    }
}

fn ms(d: Duration) -> f64 {
    (d.as_secs_f64() * 1e6).round() / 1e3
}

/// What the render thread knows of the time a ray takes, from the frames it has finished.
#[derive(Clone, Copy, Debug, Default)]
struct Cost {
    /// Wall-clock ray casting time per ray (all threads working), seconds.
    per_ray: Option<f64>,
    /// Prep II of the last coarse frame, seconds.
    coarse_prep2: Option<f64>,
    /// Whether `per_ray` was measured on a full frame (else on a coarse one).
    from_full_frame: bool,
}

impl Cost {
    fn learn(&mut self, rendered: &Rendered, coarse: bool) {
        let s = &rendered.stats;
        // The cost per ray comes from full frames: a coarse frame has so few rays that the fixed costs of
        // a frame (threads, tiles) would count as ray cost, and the stride would stay coarse for good.
        // Until a full frame has been timed, a coarse frame's figure is an upper bound to start from.
        if s.rays.rays > 0 && (!coarse || self.per_ray.is_none()) {
            let per_ray = s.ray_casting.as_secs_f64() / s.rays.rays as f64;
            self.per_ray = Some(match self.per_ray {
                // Halfway towards the newest figure: follows a change of view quickly, smooths noise.
                Some(old) if self.from_full_frame => 0.5 * (old + per_ray),
                // The first figure, or the first full frame's replacing a coarse frame's.
                _ => per_ray,
            });
            self.from_full_frame |= !coarse;
        }
        if coarse {
            self.coarse_prep2 = Some(s.prep2.as_secs_f64());
        }
    }

    /// The finest stride whose predicted frame time is under the budget.
    fn stride(&self, size: ImageSize) -> u32 {
        let Some(per_ray) = self.per_ray else { return FIRST_COARSE_STRIDE };
        let prep2 = self.coarse_prep2.unwrap_or(0.0);
        for s in COARSE_STRIDES {
            let rays = size.width.div_ceil(s) as f64 * size.height.div_ceil(s) as f64;
            if prep2 + rays * per_ray <= COARSE_BUDGET.as_secs_f64() {
                return s;
            }
        }
        COARSE_STRIDES[COARSE_STRIDES.len() - 1]
    }
}

struct InFlight {
    cancel: Arc<AtomicBool>,
    interacting: bool,
}

struct Control {
    pending: Option<(Job, Ticket)>,
    in_flight: Option<InFlight>,
    formats: Formats,
    shutdown: bool,
}

struct Shared {
    control: Mutex<Control>,
    wake: Condvar,
}

/// What the encoder thread turns into a frame.
struct EncodeJob {
    header: Map<String, Value>,
    image: Image,
    format: &'static str,
    background: Background,
    received: Instant,
    /// Dropped unencoded once superseded (e.g. a refining frame of a cancelled render).
    ticket: Ticket,
}

/// A session's render and encoder threads and its outbox.
pub struct Scheduler {
    shared: Arc<Shared>,
    outbox: Arc<Outbox>,
    render_thread: Option<JoinHandle<()>>,
    encode_thread: Option<JoinHandle<()>>,
}

impl Scheduler {
    /// Starts the threads; frames go to `sink` as [`Outgoing::Binary`] envelopes, render errors as
    /// [`Outgoing::Text`] `error` messages.
    pub fn new(model: Arc<Model>, sink: Arc<dyn Fn(Outgoing) + Send + Sync>) -> Scheduler {
        let shared = Arc::new(Shared {
            control: Mutex::new(Control {
                pending: None,
                in_flight: None,
                formats: Formats::default(),
                shutdown: false,
            }),
            wake: Condvar::new(),
        });
        let outbox = Arc::new(Outbox::new(sink.clone()));
        let (to_encoder, jobs) = mpsc::channel::<EncodeJob>();
        let encode_thread = {
            let (outbox, sink) = (outbox.clone(), sink.clone());
            std::thread::Builder::new()
                .name("tetray-view encode".into())
                .spawn(move || encode_loop(jobs, &outbox, &*sink))
                .expect("spawning the encoder thread")
        };
        let render_thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("tetray-view render".into())
                .spawn(move || render_loop(&shared, &model, &to_encoder, &*sink))
                .expect("spawning the render thread")
        };
        Scheduler { shared, outbox, render_thread: Some(render_thread), encode_thread: Some(encode_thread) }
    }

    /// Makes `job` the next to render (replacing a pending one) and cancels the frame in flight, except a
    /// coarse frame when `job` is interacting too: mouse moves come faster than coarse frames, and
    /// cancelling each as the next move arrives would show nothing while dragging (a slow mesh's coarse
    /// frames would never finish). The newest move waits for it, the ones between are dropped.
    pub fn submit(&self, job: Job) {
        let mut control = self.shared.control.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(f) = &control.in_flight {
            if !(f.interacting && job.interacting) {
                f.cancel.store(true, Ordering::Relaxed);
            }
        }
        let ticket = self.outbox.currency.issue(job.interacting);
        control.pending = Some((job, ticket));
        self.shared.wake.notify_all();
    }

    /// The encodings of the frames of the next states.
    pub fn set_formats(&self, formats: Formats) {
        self.shared.control.lock().unwrap_or_else(|e| e.into_inner()).formats = formats;
    }

    pub fn formats(&self) -> Formats {
        self.shared.control.lock().unwrap_or_else(|e| e.into_inner()).formats
    }

    /// See [`Outbox::ack`].
    pub fn ack(&self, seq: u64) -> Result<(), String> {
        self.outbox.ack(seq)
    }

    pub fn unacknowledged(&self) -> usize {
        self.outbox.unacknowledged()
    }

    /// Where this session's binary messages go out.
    pub fn outbox(&self) -> &Arc<Outbox> {
        &self.outbox
    }
}

impl Drop for Scheduler {
    fn drop(&mut self) {
        {
            let mut control = self.shared.control.lock().unwrap_or_else(|e| e.into_inner());
            control.shutdown = true;
            control.pending = None;
            if let Some(f) = &control.in_flight {
                f.cancel.store(true, Ordering::Relaxed);
            }
            self.shared.wake.notify_all();
        }
        // The render thread stops at the engine's next tile; then the encoder's channel closes.
        for thread in [self.render_thread.take(), self.encode_thread.take()].into_iter().flatten() {
            let _ = thread.join();
        }
    }
}

fn render_loop(shared: &Shared, model: &Model, encoder: &mpsc::Sender<EncodeJob>, sink: &(dyn Fn(Outgoing) + Sync)) {
    let mut cost = Cost::default();
    loop {
        let (job, ticket, cancel, formats) = {
            let mut control = shared.control.lock().unwrap_or_else(|e| e.into_inner());
            control.in_flight = None;
            loop {
                if control.shutdown {
                    return;
                }
                if let Some((job, ticket)) = control.pending.take() {
                    // Taken and marked in flight under one lock: a state submitted from now on cancels it.
                    let cancel = Arc::new(AtomicBool::new(false));
                    control.in_flight = Some(InFlight { cancel: cancel.clone(), interacting: job.interacting });
                    break (job, ticket, cancel, control.formats);
                }
                control = shared.wake.wait(control).unwrap_or_else(|e| e.into_inner());
            }
        };
        // A panic is a bug, but it must not leave the page waiting forever on a dead render thread: it is
        // reported like an error and the next state renders.
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            if job.interacting {
                render_coarse(model, &job, ticket, &cancel, formats, &mut cost, encoder)
            } else {
                render_still(model, &job, ticket, &cancel, formats, &mut cost, encoder)
            }
        }));
        let message = match result {
            Ok(Ok(())) | Ok(Err(RenderError::Cancelled(_))) => continue,
            Ok(Err(e)) => format!("{}: {e}", model.name()),
            Err(panic) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".to_string());
                format!("{}: the renderer failed (a bug; please report it): {what}", model.name())
            }
        };
        sink(Outgoing::Text(json!({"type": "error", "seq": job.state_seq, "message": message}).to_string()));
    }
}

fn header(job: &Job, quality: &str, stride: u32, is_final: bool, render: Duration) -> Map<String, Value> {
    let ImageSize { width, height } = job.settings.size;
    let mut h = Map::new();
    h.insert("kind".into(), json!("frame"));
    h.insert("state_seq".into(), json!(job.state_seq));
    h.insert("stride".into(), json!(stride));
    h.insert("final".into(), json!(is_final));
    h.insert("quality".into(), json!(quality));
    h.insert("image_width".into(), json!(width));
    h.insert("image_height".into(), json!(height));
    h.insert("render_ms".into(), json!(ms(render)));
    h
}

/// The coarse frame of an interacting state: the same camera at ceil(W/s) x ceil(H/s) pixels.
fn render_coarse(
    model: &Model,
    job: &Job,
    ticket: Ticket,
    cancel: &AtomicBool,
    formats: Formats,
    cost: &mut Cost,
    encoder: &mpsc::Sender<EncodeJob>,
) -> Result<(), RenderError> {
    let stride = cost.stride(job.settings.size);
    let mut settings = job.settings.clone();
    settings.size = coarse_size(job.settings.size, stride);
    settings.options.progressive = false;
    let rendered = model.render(&settings, RenderControl { cancel: Some(cancel), on_tile: None })?;
    cost.learn(&rendered, true);
    let render = rendered.stats.prep2 + rendered.stats.ray_casting;
    let _ = encoder.send(EncodeJob {
        header: header(job, "coarse", stride, false, render),
        image: rendered.image,
        format: formats.progress_format.name(),
        background: job.background,
        received: job.received,
        ticket,
    });
    Ok(())
}

/// The size of a coarse frame at `stride`.
pub fn coarse_size(size: ImageSize, stride: u32) -> ImageSize {
    ImageSize { width: size.width.div_ceil(stride), height: size.height.div_ceil(stride) }
}

/// The pixels of the passes done so far, on the grid of stride 2 (the last pass computes the rest).
struct PassGrid {
    width: u32,
    pixels: Vec<[f32; 4]>,
    tiles_done: [usize; 3],
}

/// A still state: the progressive render, a refining frame after each of its first three passes, then
/// the final frame.
fn render_still(
    model: &Model,
    job: &Job,
    ticket: Ticket,
    cancel: &AtomicBool,
    formats: Formats,
    cost: &mut Cost,
    encoder: &mpsc::Sender<EncodeJob>,
) -> Result<(), RenderError> {
    let ImageSize { width, height } = job.settings.size;
    let mut settings = job.settings.clone();
    settings.options.progressive = true;
    let grid_width = width.div_ceil(2);
    let grid = Mutex::new(PassGrid {
        width: grid_width,
        pixels: vec![[0.0; 4]; grid_width as usize * height.div_ceil(2) as usize],
        tiles_done: [0; 3],
    });
    let start = Instant::now();
    let on_tile = |t: &TileReport<'_>| {
        if t.pass >= PASS_STRIDES.len() {
            return;
        }
        let mut g = grid.lock().unwrap_or_else(|e| e.into_inner());
        for &(index, rgba) in t.pixels {
            let (x, y) = (index % width, index / width);
            // Passes 0..2 compute exactly the pixels with even x and y.
            let i = (y / 2 * g.width + x / 2) as usize;
            g.pixels[i] = rgba;
        }
        // Counted under the lock after the pixels are in: the tile that completes a pass sees them all.
        g.tiles_done[t.pass] += 1;
        if g.tiles_done[t.pass] == t.tiles_total / t.passes {
            let stride = PASS_STRIDES[t.pass];
            let (pixels, w, h) = encode::subsample(&g.pixels, g.width, height.div_ceil(2), stride / 2);
            drop(g);
            let _ = encoder.send(EncodeJob {
                header: header(job, "refining", stride, false, start.elapsed()),
                image: Image { width: w, height: h, pixels },
                format: formats.progress_format.name(),
                background: job.background,
                received: job.received,
                ticket,
            });
        }
    };
    let rendered = model.render(&settings, RenderControl { cancel: Some(cancel), on_tile: Some(&on_tile) })?;
    drop(grid);
    cost.learn(&rendered, false);
    let s = &rendered.stats;
    let mut header = header(job, "exact", 1, true, s.prep2 + s.ray_casting);
    header.insert("stats".into(), stats_json(&rendered));
    let _ = encoder.send(EncodeJob {
        header,
        image: rendered.image,
        format: formats.final_format.name(),
        background: job.background,
        received: job.received,
        ticket,
    });
    Ok(())
}

/// The figures of the paper's Table 2 for one frame, as `tetray render --stats-json` names them.
pub fn stats_json(rendered: &Rendered) -> Value {
    let s = &rendered.stats;
    let threads = rayon::current_num_threads();
    let ray_casting = s.ray_casting.as_secs_f64();
    json!({
        "prep2_s": s.prep2.as_secs_f64(),
        "ray_casting_s": ray_casting,
        "rays": s.rays.rays,
        "active_pixels": s.rays.active_pixels,
        "cell_steps": s.rays.cell_steps,
        "steps_per_second_per_core": s.rays.cell_steps as f64 / ray_casting.max(1e-9) / threads as f64,
        "exact_rays": s.rays.exact_rays,
        "tie_rays": s.rays.tie_rays,
        "planar_rays": s.rays.planar_rays,
        "failed_rays": s.rays.failed_rays,
        "nan_segments": s.rays.nan_segments,
        "visible_boundary_faces": s.visible_boundary_faces,
        "entries": s.entry_count,
        "frame_bytes": s.frame_bytes,
        "threads": threads,
        "range": s.mapping.map(|m| json!([m.lo, m.hi])),
        "unit_distance": s.mapping.map(|m| m.unit_distance),
    })
}

/// The background an 8-bit frame is composited over. JPEG has no alpha: over a transparent background
/// it shows the premultiplied colour over black (the un-premultiplied colour a transparent PNG holds
/// would light up every faint pixel at full strength).
fn background_for(format: &str, background: Background) -> Background {
    match (format, background) {
        ("jpeg", Background::Transparent) => Background::Color([0.0; 3]),
        (_, b) => b,
    }
}

fn encode_loop(jobs: mpsc::Receiver<EncodeJob>, outbox: &Outbox, sink: &(dyn Fn(Outgoing) + Sync)) {
    for job in jobs {
        if !outbox.currency.is_current(job.ticket) {
            continue;
        }
        let Image { width, height, .. } = job.image;
        let payload = match job.format {
            "rgba32f" => Ok(encode::rgba32f(&job.image.pixels)),
            format => {
                let rgba = job.image.to_rgba8(background_for(format, job.background));
                if format == "png" {
                    encode::png(&rgba, width, height)
                } else {
                    encode::jpeg(&rgba, width, height, encode::JPEG_QUALITY)
                }
            }
        };
        let mut header = job.header;
        let payload = match payload {
            Ok(p) => p,
            Err(e) => {
                let seq = header.get("state_seq").cloned().unwrap_or(Value::Null);
                sink(Outgoing::Text(json!({"type": "error", "seq": seq, "message": e.to_string()}).to_string()));
                continue;
            }
        };
        header.insert("format".into(), json!(job.format));
        header.insert("width".into(), json!(width));
        header.insert("height".into(), json!(height));
        outbox.offer(Frame { header, payload, received: job.received, ticket: job.ticket });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_coarse_stride_is_the_finest_predicted_under_budget() {
        let size = ImageSize { width: 1024, height: 768 };
        assert_eq!(Cost::default().stride(size), FIRST_COARSE_STRIDE);
        // 1 us a ray: stride 4 is 49152 rays (49 ms), stride 8 is 12288 (12 ms).
        let cost = Cost { per_ray: Some(1e-6), coarse_prep2: None, from_full_frame: true };
        assert_eq!(cost.stride(size), 8);
        assert_eq!(Cost { per_ray: Some(1e-7), coarse_prep2: None, from_full_frame: true }.stride(size), 4);
        // Prep II alone over budget: the coarsest.
        assert_eq!(Cost { per_ray: Some(1e-9), coarse_prep2: Some(0.05), from_full_frame: true }.stride(size), 16);
        assert_eq!(Cost { per_ray: Some(1e-6), coarse_prep2: Some(0.02), from_full_frame: true }.stride(size), 16);
        assert_eq!(coarse_size(ImageSize { width: 17, height: 8 }, 8), ImageSize { width: 3, height: 1 });
    }

    #[test]
    fn jpeg_frames_of_a_transparent_view_show_premultiplied_colour_over_black() {
        assert_eq!(background_for("jpeg", Background::Transparent), Background::Color([0.0; 3]));
        assert_eq!(background_for("png", Background::Transparent), Background::Transparent);
        let grey = Background::Color([0.5; 3]);
        assert_eq!(background_for("jpeg", grey), grey);
        // A faint red pixel: over black it stays faint; un-premultiplied it would be full red.
        let mut faint = Image::new(1, 1);
        faint.pixels[0] = [0.02, 0.0, 0.0, 0.02];
        assert_eq!(faint.to_rgba8(background_for("jpeg", Background::Transparent))[0], 5);
        assert_eq!(faint.to_rgba8(Background::Transparent)[0], 255);
    }

    #[test]
    fn the_cost_per_ray_comes_from_full_frames_once_there_is_one() {
        let frame = |rays: u64, ms: u64, prep2_ms: u64| {
            let mut stats = tetray::FrameStats::default();
            stats.rays.rays = rays;
            stats.ray_casting = Duration::from_millis(ms);
            stats.prep2 = Duration::from_millis(prep2_ms);
            Rendered { image: tetray::image::Image::new(1, 1), stats }
        };
        let mut cost = Cost::default();
        // A coarse frame first: 4096 rays in 8 ms, fixed costs included (2 us a ray).
        cost.learn(&frame(4096, 8, 5), true);
        assert_eq!((cost.per_ray, cost.coarse_prep2), (Some(8e-3 / 4096.0), Some(5e-3)));
        // A full frame replaces it (1 us a ray), and later coarse frames no longer move it.
        cost.learn(&frame(1_000_000, 1000, 50), false);
        assert_eq!(cost.per_ray, Some(1e-6));
        cost.learn(&frame(4096, 8, 4), true);
        assert_eq!((cost.per_ray, cost.coarse_prep2), (Some(1e-6), Some(4e-3)));
        // Full frames are averaged.
        cost.learn(&frame(1_000_000, 2000, 50), false);
        assert_eq!(cost.per_ray, Some(1.5e-6));
    }

    fn frame(ticket: Ticket, state_seq: u64, is_final: bool) -> Frame {
        let mut header = Map::new();
        header.insert("state_seq".into(), json!(state_seq));
        header.insert("final".into(), json!(is_final));
        Frame { header, payload: Vec::new(), received: Instant::now(), ticket }
    }

    type SentLog = Arc<Mutex<Vec<Value>>>;

    /// An outbox whose sink records the headers of the binary messages it sends.
    fn recording_outbox() -> (Outbox, SentLog) {
        let sent = Arc::new(Mutex::new(Vec::<Value>::new()));
        let log = sent.clone();
        let outbox = Outbox::new(Arc::new(move |m| {
            if let Outgoing::Binary(b) = m {
                log.lock().unwrap().push(encode::open_envelope(&b).unwrap().0);
            }
        }));
        (outbox, sent)
    }

    /// (seq, state_seq) of each message sent.
    fn seqs(sent: &Mutex<Vec<Value>>) -> Vec<(u64, u64)> {
        sent.lock().unwrap().iter().map(|h| (h["seq"].as_u64().unwrap(), h["state_seq"].as_u64().unwrap())).collect()
    }

    #[test]
    fn the_outbox_holds_only_the_newest_frame_while_two_wait() {
        let (outbox, sent) = recording_outbox();
        let t1 = outbox.currency.issue(false);
        outbox.offer(frame(t1, 1, false));
        outbox.offer(frame(t1, 1, false));
        outbox.offer(frame(t1, 1, false));
        outbox.offer(frame(t1, 1, true));
        assert_eq!(seqs(&sent), vec![(1, 1), (2, 1)]);
        assert_eq!(outbox.unacknowledged(), 2);
        outbox.ack(1).unwrap();
        // The held frame is the final one; the refining frame before it was dropped.
        assert_eq!(seqs(&sent), vec![(1, 1), (2, 1), (3, 1)]);
        assert_eq!(sent.lock().unwrap()[2]["final"], true);
        let t2 = outbox.currency.issue(false);
        outbox.offer(frame(t2, 2, false));
        assert_eq!(outbox.unacknowledged(), 2);
        outbox.send_now(frame(t2, 0, false).header, &[]);
        assert_eq!(outbox.unacknowledged(), 2, "screenshots never count");
        assert_eq!(seqs(&sent)[3], (4, 0));
        assert!(outbox.ack(5).is_err());
        outbox.ack(4).unwrap();
        assert_eq!(seqs(&sent)[4], (5, 2), "the held frame goes out after the screenshot");
        assert_eq!(outbox.unacknowledged(), 1);
    }

    #[test]
    fn a_frame_superseded_while_held_or_before_it_is_offered_is_never_sent() {
        let (outbox, sent) = recording_outbox();
        let t1 = outbox.currency.issue(false);
        outbox.offer(frame(t1, 1, false));
        outbox.offer(frame(t1, 1, false));
        outbox.offer(frame(t1, 1, true));
        // State 2 comes while state 1's final frame is held: the ack makes room, and nothing of 1 goes out.
        let t2 = outbox.currency.issue(false);
        outbox.ack(2).unwrap();
        assert_eq!(seqs(&sent), vec![(1, 1), (2, 1)]);
        // Nor does a frame of state 1 offered late (one the encoder had in hand).
        outbox.offer(frame(t1, 1, true));
        outbox.offer(frame(t2, 2, true));
        assert_eq!(seqs(&sent), vec![(1, 1), (2, 1), (3, 2)]);
    }

    #[test]
    fn coarse_frames_of_a_drag_stay_current_until_a_still_state_comes() {
        let currency = Currency::default();
        let still = currency.issue(false);
        let move1 = currency.issue(true);
        assert!(!currency.is_current(still), "a move supersedes the still state before it");
        let move2 = currency.issue(true);
        assert!(currency.is_current(move1) && currency.is_current(move2), "the moves of one drag show each other");
        let release = currency.issue(false);
        assert!(!currency.is_current(move1) && !currency.is_current(move2) && currency.is_current(release));
    }
}
