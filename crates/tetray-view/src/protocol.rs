//! The session: JSON text messages in, text and binary messages out, independent of the transport.
//!
//! A transport (the WebSocket pump in `server`, the Jupyter widget in `tetray-py`) creates one
//! [`Session`] per client with a sink that forwards [`Outgoing`] messages, calls
//! [`Session::handle_text`] for every text message it receives, and drops the session when the client
//! goes away. The message table is in the crate documentation.

use crate::encode;
use crate::model::Model;
use crate::scheduler::{FinalFormat, Job, ProgressFormat, Scheduler, MAX_UNACKNOWLEDGED};
use serde_json::{json, Map, Value};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::histogram::{self, AutoOptions};
use tetray::presets::{self, TransferFile};
use tetray::render::RenderControl;
use tetray::state::ViewState;

/// A message from the session to its client.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outgoing {
    /// A JSON text message (`hello`, replies, `error`).
    Text(String),
    /// A frame or screenshot: `[u32 LE N][N bytes JSON header][payload]` ([`encode::open_envelope`]).
    Binary(Vec<u8>),
}

/// Where a session's messages go. Called from the session's threads (render, encoder, screenshot) and
/// from the thread calling [`Session::handle_text`], sometimes while a session lock is held (frames are
/// sent under the flow-control lock so that their `seq` go out in order): it must not block on the
/// session itself. Queue the message and return (a channel send, a `pyo3` callback with the GIL released
/// elsewhere while the session is called).
pub type Sink = Box<dyn Fn(Outgoing) + Send + Sync>;

/// The version of this protocol, sent in `hello`.
pub const PROTOCOL_VERSION: u64 = 1;

/// Memory a frame of one pixel needs, estimated: the float image (16 B), the 8-bit copy and its PNG
/// (about 8), the refining grid (4), Prep II's entry lists (about two 16-byte entries per covered pixel,
/// plus offsets: 36). Screenshots and states are refused above [`Limits::max_render_bytes`] by this figure.
pub const BYTES_PER_PIXEL_ESTIMATE: u64 = 64;

/// What a session accepts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Text messages longer than this get an `error` (the transport may close above a hard cap of its
    /// own, twice this in `server`).
    pub max_message_bytes: usize,
    /// A screenshot side, at most.
    pub max_screenshot_side: u32,
    /// Screenshot (and state) pixels, at most.
    pub max_screenshot_pixels: u64,
    /// Memory one render may need ([`BYTES_PER_PIXEL_ESTIMATE`] a pixel), at most.
    pub max_render_bytes: u64,
}

impl Default for Limits {
    /// 1 MiB messages, 16384-pixel sides, 8192² pixels, and half the memory available now
    /// ([`tetray::memory::available_bytes`]: free memory, `ulimit -v`, the cgroup's limit; 8 GiB when
    /// that is unknown).
    fn default() -> Self {
        Limits {
            max_message_bytes: 1 << 20,
            max_screenshot_side: 16384,
            max_screenshot_pixels: 8192 * 8192,
            max_render_bytes: tetray::memory::available_bytes().map_or(8 << 30, |b| b / 2),
        }
    }
}

fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

impl Limits {
    /// Refuses a `width` x `height` render (`what`: "screenshot", "state size") over the pixel or memory
    /// limits, with the figures.
    pub fn check_render_size(&self, what: &str, width: u32, height: u32) -> Result<(), String> {
        let pixels = width as u64 * height as u64;
        if pixels > self.max_screenshot_pixels {
            return Err(format!(
                "{what} {width}x{height} is {pixels} pixels, more than the limit of {}",
                self.max_screenshot_pixels
            ));
        }
        let bytes = pixels * BYTES_PER_PIXEL_ESTIMATE;
        if bytes > self.max_render_bytes {
            return Err(format!(
                "{what} {width}x{height} would need about {} ({BYTES_PER_PIXEL_ESTIMATE} B a pixel), more than the \
                 {} this server allows (half the memory available)",
                gib(bytes),
                gib(self.max_render_bytes)
            ));
        }
        Ok(())
    }

    fn json(&self) -> Value {
        json!({
            "max_message_bytes": self.max_message_bytes,
            "max_screenshot_side": self.max_screenshot_side,
            "max_screenshot_pixels": self.max_screenshot_pixels,
            "max_render_bytes": self.max_render_bytes,
            "max_unacknowledged": MAX_UNACKNOWLEDGED,
        })
    }
}

/// What a session remembers of its client.
struct Current {
    state: ViewState,
    last_seq: Option<u64>,
}

/// One client's view of a [`Model`]: its state, its render scheduler, its replies.
///
/// ```
/// use std::sync::{Arc, Mutex};
/// use tetray_view::{Model, Outgoing, Session};
///
/// let mesh = tetray::structured::default_dataset_with_size([6, 5, 4]);
/// let size = tetray::frame::ImageSize { width: 32, height: 24 };
/// let model = Arc::new(Model::with_default_view(mesh, "demo", size).unwrap());
/// let (tx, rx) = std::sync::mpsc::channel();
/// let tx = Mutex::new(tx);
/// let session = Session::new(model, Box::new(move |m| { let _ = tx.lock().unwrap().send(m); }));
/// let Outgoing::Text(hello) = rx.recv().unwrap() else { panic!() };
/// assert!(hello.contains("\"hello\""));
/// session.handle_text(r#"{"type": "get_state", "id": 1}"#);
/// let Outgoing::Text(reply) = rx.recv().unwrap() else { panic!() };
/// assert!(reply.contains("\"tetray_state\""));
/// ```
pub struct Session {
    id: String,
    model: Arc<Model>,
    limits: Limits,
    sink: Arc<dyn Fn(Outgoing) + Send + Sync>,
    current: Mutex<Current>,
    scheduler: Scheduler,
    screenshot: Mutex<Option<JoinHandle<()>>>,
    screenshot_cancel: Arc<AtomicBool>,
}

/// A refused message: what is wrong.
struct Refusal(String);

impl<T: Into<String>> From<T> for Refusal {
    fn from(message: T) -> Self {
        Refusal(message.into())
    }
}

/// The fields of one message, read with errors that name the message type and the key.
struct Fields<'a> {
    kind: &'a str,
    obj: &'a Map<String, Value>,
}

impl<'a> Fields<'a> {
    fn check_keys(&self, known: &[&str]) -> Result<(), Refusal> {
        for key in self.obj.keys() {
            if key != "type" && !known.contains(&key.as_str()) {
                let mut list = known.join(", ");
                if list.is_empty() {
                    list = "none".into();
                }
                return Err(format!("{}: unknown key '{key}' (known: {list})", self.kind).into());
            }
        }
        Ok(())
    }

    fn get(&self, key: &str) -> Option<&'a Value> {
        self.obj.get(key).filter(|v| !v.is_null())
    }

    fn bad(&self, key: &str, expected: &str, found: &Value) -> Refusal {
        let mut shown = found.to_string();
        if shown.chars().count() > 80 {
            shown = format!("{}...", shown.chars().take(77).collect::<String>());
        }
        Refusal(format!("{}: '{key}' must be {expected}, found {shown}", self.kind))
    }

    fn missing(&self, key: &str, expected: &str) -> Refusal {
        Refusal(format!("{}: '{key}' is missing (expected {expected})", self.kind))
    }

    fn u64(&self, key: &str) -> Result<Option<u64>, Refusal> {
        self.get(key).map(|v| v.as_u64().ok_or_else(|| self.bad(key, "a non-negative integer", v))).transpose()
    }

    fn required_u64(&self, key: &str) -> Result<u64, Refusal> {
        self.u64(key)?.ok_or_else(|| self.missing(key, "a non-negative integer"))
    }

    fn bool(&self, key: &str) -> Result<Option<bool>, Refusal> {
        self.get(key).map(|v| v.as_bool().ok_or_else(|| self.bad(key, "true or false", v))).transpose()
    }

    fn str(&self, key: &str) -> Result<Option<&'a str>, Refusal> {
        self.get(key).map(|v| v.as_str().ok_or_else(|| self.bad(key, "a string", v))).transpose()
    }

    fn required_str(&self, key: &str) -> Result<&'a str, Refusal> {
        self.str(key)?.ok_or_else(|| self.missing(key, "a string"))
    }

    fn positive(&self, key: &str) -> Result<Option<f64>, Refusal> {
        self.get(key)
            .map(|v| v.as_f64().filter(|x| x.is_finite() && *x > 0.0).ok_or_else(|| self.bad(key, "a number > 0", v)))
            .transpose()
    }

    fn range(&self, key: &str) -> Result<Option<(f64, f64)>, Refusal> {
        let Some(v) = self.get(key) else { return Ok(None) };
        let pair = v.as_array().filter(|a| a.len() == 2).and_then(|a| Some((a[0].as_f64()?, a[1].as_f64()?)));
        match pair {
            Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => Ok(Some((lo, hi))),
            _ => Err(self.bad(key, "[lo, hi] with finite lo < hi", v)),
        }
    }

    fn side(&self, key: &str, max: u32) -> Result<u32, Refusal> {
        let expected = format!("an integer from 1 to {max}");
        let v = self.get(key).ok_or_else(|| self.missing(key, &expected))?;
        match v.as_u64() {
            Some(n) if n >= 1 && n <= max as u64 => Ok(n as u32),
            _ => Err(self.bad(key, &expected, v)),
        }
    }
}

/// A random identifier of `bytes` bytes as lower-case hex, from the operating system's generator.
pub fn random_hex(bytes: usize) -> String {
    let mut buf = vec![0u8; bytes];
    // getrandom fails only where the OS has no generator at all; a predictable token is not an option.
    getrandom::fill(&mut buf).expect("the operating system's random number generator");
    buf.iter().map(|b| format!("{b:02x}")).collect()
}

impl Session {
    /// A session with the default [`Limits`]; sends `hello` to `sink` before returning.
    pub fn new(model: Arc<Model>, sink: Sink) -> Session {
        Session::with_limits(model, Limits::default(), sink)
    }

    /// A session with `limits`; sends `hello` to `sink` before returning.
    pub fn with_limits(model: Arc<Model>, limits: Limits, sink: Sink) -> Session {
        let sink: Arc<dyn Fn(Outgoing) + Send + Sync> = Arc::from(sink);
        let state = model.initial_state().clone();
        let session = Session {
            id: random_hex(8),
            scheduler: Scheduler::new(model.clone(), sink.clone()),
            model,
            limits,
            sink,
            current: Mutex::new(Current { state, last_seq: None }),
            screenshot: Mutex::new(None),
            screenshot_cancel: Arc::new(AtomicBool::new(false)),
        };
        session.send(session.hello());
        session
    }

    /// The `hello` message: session id, metadata, the initial state, the limits. Sent when the session
    /// starts, and again in answer to `connect` (a notebook view has no connection of its own).
    pub fn hello(&self) -> Value {
        json!({
            "type": "hello",
            "protocol": PROTOCOL_VERSION,
            "session": self.id,
            "meta": self.model.meta(),
            "state": self.model.initial_state().to_value(),
            "limits": self.limits.json(),
        })
    }

    /// This session's id (the `session` of `hello`, and `?session=` of the HTTP API).
    pub fn id(&self) -> &str {
        &self.id
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The last valid state the client sent (the initial state before that).
    pub fn state(&self) -> ViewState {
        self.current.lock().unwrap_or_else(|e| e.into_inner()).state.clone()
    }

    /// Frames sent and not yet acknowledged.
    pub fn unacknowledged(&self) -> usize {
        self.scheduler.unacknowledged()
    }

    /// Handles one text message; replies, frames and errors go to the sink. Never panics on bad input:
    /// whatever is wrong comes back as an `error` message (with the `id` or `seq` it answers).
    pub fn handle_text(&self, text: &str) {
        let received = Instant::now();
        if text.len() > self.limits.max_message_bytes {
            let message = format!(
                "a message of {} bytes is over the limit of {} bytes",
                text.len(),
                self.limits.max_message_bytes
            );
            return self.send(json!({"type": "error", "message": message}));
        }
        let value: Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return self.send(json!({"type": "error", "message": format!("malformed JSON: {e}")})),
        };
        let Some(obj) = value.as_object() else {
            return self.send(json!({"type": "error", "message": "a message is a JSON object with a \"type\""}));
        };
        if let Err(Refusal(message)) = self.dispatch(obj, received) {
            let mut error = json!({"type": "error", "message": message});
            for key in ["id", "seq"] {
                if let Some(v) = obj.get(key) {
                    error[key] = v.clone();
                }
            }
            self.send(error);
        }
    }

    /// Answers a binary message: the protocol has none from the client.
    pub fn handle_binary(&self, bytes: &[u8]) {
        let message = format!("binary messages ({} bytes) are not part of the protocol; send JSON text", bytes.len());
        self.send(json!({"type": "error", "message": message}));
    }

    fn send(&self, value: Value) {
        (self.sink)(Outgoing::Text(value.to_string()));
    }

    fn dispatch(&self, obj: &Map<String, Value>, received: Instant) -> Result<(), Refusal> {
        let kind = match obj.get("type") {
            Some(Value::String(s)) => s.as_str(),
            Some(other) => return Err(format!("'type' must be a string, found {other}").into()),
            None => return Err("the message has no 'type'".into()),
        };
        let f = Fields { kind, obj };
        let id = obj.get("id").cloned().unwrap_or(Value::Null);
        match kind {
            "state" => self.on_state(&f, received),
            "ack" => {
                f.check_keys(&["seq"])?;
                Ok(self.scheduler.ack(f.required_u64("seq")?)?)
            }
            "options" => {
                f.check_keys(&["final_format", "progress_format"])?;
                let mut formats = self.scheduler.formats();
                match f.str("final_format")? {
                    None => {}
                    Some("png") => formats.final_format = FinalFormat::Png,
                    Some("rgba32f") => formats.final_format = FinalFormat::Rgba32f,
                    Some(other) => {
                        return Err(f.bad("final_format", "\"png\" or \"rgba32f\"", &Value::String(other.into())))
                    }
                }
                match f.str("progress_format")? {
                    None => {}
                    Some("jpeg") => formats.progress_format = ProgressFormat::Jpeg,
                    Some("rgba32f") => formats.progress_format = ProgressFormat::Rgba32f,
                    Some(other) => {
                        let found = Value::String(other.into());
                        return Err(f.bad("progress_format", "\"jpeg\" or \"rgba32f\"", &found));
                    }
                }
                self.scheduler.set_formats(formats);
                Ok(())
            }
            "histogram" => self.on_histogram(&f, id),
            "tf_auto" => self.on_tf_auto(&f, id),
            "parse_tf" => self.on_parse_tf(&f, id),
            "colormap" => {
                f.check_keys(&["id", "name"])?;
                let name = f.required_str("name")?;
                let color = presets::colormap(name).ok_or_else(|| {
                    format!("colormap: no built-in colour map '{name}' (built in: {})", presets::names().join(", "))
                })?;
                let transfer = tetray::transfer::TransferFunction::new(color, presets::default_opacity())
                    .map_err(|e| format!("colormap '{name}': {e}"))?;
                let mut file = TransferFile::new(transfer);
                file.description = Some(format!("built-in colour map '{name}'"));
                self.send(json!({"type": "transfer", "id": id, "transfer": transfer_json(&file)}));
                Ok(())
            }
            "camera" => self.on_camera(&f, id),
            "screenshot" => self.on_screenshot(&f, id),
            "connect" => {
                f.check_keys(&[])?;
                self.send(self.hello());
                Ok(())
            }
            "get_state" => {
                f.check_keys(&["id"])?;
                self.send(json!({"type": "state", "id": id, "state": self.state().to_value()}));
                Ok(())
            }
            other => Err(format!(
                "unknown message type '{other}' (known: state, ack, options, histogram, tf_auto, parse_tf, \
                 colormap, camera, screenshot, get_state, connect)"
            )
            .into()),
        }
    }

    fn on_state(&self, f: &Fields<'_>, received: Instant) -> Result<(), Refusal> {
        f.check_keys(&["seq", "state", "interacting"])?;
        let seq = f.required_u64("seq")?;
        let interacting = f.bool("interacting")?.unwrap_or(false);
        let value = f.get("state").ok_or_else(|| f.missing("state", "a view state object"))?;
        let mut current = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(last) = current.last_seq {
            if seq <= last {
                return Err(format!("state: seq {seq} is not after the previous state's {last}").into());
            }
        }
        current.last_seq = Some(seq);
        let state = ViewState::from_value(value).map_err(|e| format!("state.{e}"))?;
        let resolved = state.resolve(self.model.mesh()).map_err(|e| format!("state: {e}"))?;
        let ImageSize { width, height } = state.size;
        self.limits.check_render_size("state size", width, height)?;
        let job =
            Job { state_seq: seq, settings: resolved.settings, background: state.background, interacting, received };
        current.state = state;
        // Submitted under the session lock: states reach the scheduler in `seq` order.
        self.scheduler.submit(job);
        Ok(())
    }

    /// The field a request names, else the current state's.
    fn field_or_current(&self, f: &Fields<'_>) -> Result<String, Refusal> {
        match f.str("field")? {
            Some(name) => Ok(self.model.mesh().field(name).map_err(|e| format!("{}: {e}", f.kind))?.name.clone()),
            None => {
                let state = self.state();
                Ok(tetray::state::choose_field(self.model.mesh(), state.field.as_deref())
                    .map_err(|e| format!("{}: {e}", f.kind))?
                    .name
                    .clone())
            }
        }
    }

    fn on_histogram(&self, f: &Fields<'_>, id: Value) -> Result<(), Refusal> {
        f.check_keys(&["id", "field", "bins", "log", "range"])?;
        let field = self.field_or_current(f)?;
        let bins = match f.get("bins") {
            None => 256,
            Some(v) => match v.as_u64() {
                Some(n @ 1..=4096) => n as usize,
                _ => return Err(f.bad("bins", "an integer from 1 to 4096", v)),
            },
        };
        let log = f.bool("log")?.unwrap_or(false);
        let range = f.range("range")?;
        let h = self.model.histogram(&field, bins, log, range).map_err(|e| format!("histogram: {e}"))?;
        self.send(json!({
            "type": "histogram", "id": id, "field": field, "range": [h.range.0, h.range.1], "log": h.log,
            "counts": h.counts, "below": h.below, "above": h.above,
        }));
        Ok(())
    }

    fn on_tf_auto(&self, f: &Fields<'_>, id: Value) -> Result<(), Refusal> {
        f.check_keys(&["id", "field", "depth", "colormap", "log", "range"])?;
        let field = self.field_or_current(f)?;
        let depth = f.positive("depth")?.unwrap_or(1.0);
        let name = f.str("colormap")?.unwrap_or("viridis");
        let colormap = presets::colormap(name).ok_or_else(|| {
            format!("tf_auto: no built-in colour map '{name}' (built in: {})", presets::names().join(", "))
        })?;
        let log = f.bool("log")?.unwrap_or(false);
        let range = f.range("range")?;
        let h = self.model.histogram(&field, 256, log, range).map_err(|e| format!("tf_auto: {e}"))?;
        // As `tetray tf auto`: the mean chord in unit distances of the state being viewed.
        let mesh = self.model.mesh();
        let unit = self.state().unit_distance.unwrap_or(mesh.bounds().diagonal() / 100.0);
        let chord = self.model.mean_chord() / unit;
        let options = AutoOptions {
            colormap,
            target_depth: depth,
            mean_chord: if chord > 0.0 { chord } else { 40.0 },
            ..AutoOptions::default()
        };
        let made = histogram::auto_transfer(&h, &options).map_err(|e| format!("tf_auto: field '{field}': {e}"))?;
        let file = TransferFile {
            transfer: made.transfer,
            range: Some(h.range),
            log,
            description: Some(format!("automatic: field '{field}', depth {depth}, colour map {name}")),
        };
        self.send(json!({"type": "transfer", "id": id, "transfer": transfer_json(&file)}));
        Ok(())
    }

    fn on_parse_tf(&self, f: &Fields<'_>, id: Value) -> Result<(), Refusal> {
        f.check_keys(&["id", "text", "preset"])?;
        let text = f.required_str("text")?;
        if text.len() > 1 << 20 {
            return Err(format!("parse_tf: 'text' is {} bytes, more than 1 MiB", text.len()).into());
        }
        let (file, names) = parse_transfer_text(text, f.str("preset")?).map_err(|e| format!("parse_tf: {e}"))?;
        self.send(json!({"type": "transfer", "id": id, "transfer": transfer_json(&file), "presets": names}));
        Ok(())
    }

    fn on_camera(&self, f: &Fields<'_>, id: Value) -> Result<(), Refusal> {
        f.check_keys(&["id", "preset", "orthographic"])?;
        let preset = f.required_str("preset")?;
        let mut state = self.state();
        let orthographic =
            f.bool("orthographic")?.unwrap_or(matches!(state.camera.projection, Projection::Orthographic { .. }));
        state.camera = preset_camera(&self.model, preset, orthographic).map_err(|e| format!("camera: {e}"))?;
        self.send(json!({"type": "camera", "id": id, "camera": state.to_value()["camera"]}));
        Ok(())
    }

    fn on_screenshot(&self, f: &Fields<'_>, id: Value) -> Result<(), Refusal> {
        f.check_keys(&["id", "width", "height", "state"])?;
        let width = f.side("width", self.limits.max_screenshot_side)?;
        let height = f.side("height", self.limits.max_screenshot_side)?;
        let state = match f.get("state") {
            Some(v) => ViewState::from_value(v).map_err(|e| format!("screenshot: state.{e}"))?,
            None => self.state(),
        };
        self.limits.check_render_size("screenshot", width, height)?;
        let mut slot = self.screenshot.lock().unwrap_or_else(|e| e.into_inner());
        if slot.as_ref().is_some_and(|t| !t.is_finished()) {
            return Err("screenshot: another screenshot of this session is being rendered".into());
        }
        let (model, limits, sink, cancel) =
            (self.model.clone(), self.limits.clone(), self.sink.clone(), self.screenshot_cancel.clone());
        let outbox = self.scheduler.outbox().clone();
        let thread = std::thread::Builder::new().name("tetray-view screenshot".into()).spawn(move || {
            match screenshot_png(&model, &state, width, height, &limits, Some(&cancel)) {
                Ok((png, render)) => {
                    let header = json!({
                        "kind": "screenshot", "id": id, "format": "png", "width": width, "height": height,
                        "render_ms": render.as_secs_f64() * 1e3,
                    });
                    let Value::Object(header) = header else { unreachable!("json! of an object") };
                    outbox.send_now(header, &png);
                }
                Err(message) if !cancel.load(Ordering::Relaxed) => {
                    sink(Outgoing::Text(json!({"type": "error", "id": id, "message": message}).to_string()));
                }
                Err(_) => {}
            }
        });
        *slot = Some(thread.map_err(|e| format!("screenshot: cannot start a thread: {e}"))?);
        Ok(())
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.screenshot_cancel.store(true, Ordering::Relaxed);
        if let Some(thread) = self.screenshot.lock().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = thread.join();
        }
    }
}

/// The JSON value of a transfer file (tetray's transfer-function JSON).
fn transfer_json(file: &TransferFile) -> Value {
    // `to_json` writes valid JSON by construction.
    serde_json::from_str(&presets::to_json(file)).expect("presets::to_json writes valid JSON")
}

/// Reads a transfer-function file's text as `tetray render --tf` reads the file: a ParaView preset file
/// (`preset` picks one by name; without a name the first is taken), tetray's JSON, or the paper's text
/// format. Also returns the names of the ParaView presets found (empty for the other formats).
pub fn parse_transfer_text(text: &str, preset: Option<&str>) -> Result<(TransferFile, Vec<String>), String> {
    let trimmed = text.trim_start();
    if trimmed.starts_with(['{', '[']) {
        let value: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        if value.is_array() || value.get("RGBPoints").is_some() {
            let found = presets::parse_paraview(text).map_err(|e| e.message)?;
            let names: Vec<String> = found.iter().map(|p| p.name.clone()).collect();
            let chosen = match preset {
                Some(_) => presets::select_preset(found, preset).map_err(|e| e.message)?,
                None => found.into_iter().next().ok_or("the file holds no ParaView preset")?,
            };
            let mut file = TransferFile::new(chosen.transfer_function());
            file.description =
                Some(format!("ParaView preset '{}' ({})", chosen.name, chosen.color_space.paraview_name()));
            return Ok((file, names));
        }
        if preset.is_some() {
            return Err("a preset name applies to ParaView preset files only".into());
        }
        return Ok((presets::tetray_from_value(&value).map_err(|e| e.message)?, Vec::new()));
    }
    if preset.is_some() {
        return Err("a preset name applies to ParaView preset files only".into());
    }
    Ok((presets::parse_paper(text).map_err(|e| e.message)?, Vec::new()))
}

/// A camera framing the whole mesh: `"reset"` (the model's initial camera, or the default orbit in the
/// other projection), or a view along an axis (`"+x"` looks along +X; up is +Z for the x and y views, +Y
/// for the z views, as ParaView's buttons).
pub fn preset_camera(model: &Model, preset: &str, orthographic: bool) -> Result<Camera, String> {
    let bounds = model.mesh().bounds();
    let initial = model.initial_state().camera;
    if preset == "reset" {
        if matches!(initial.projection, Projection::Orthographic { .. }) == orthographic {
            return Ok(initial);
        }
        return Camera::orbit(&bounds, &Orbit { orthographic, ..Orbit::default() }).map_err(|e| e.to_string());
    }
    let (direction, up) = match preset {
        "+x" => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        "-x" => ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        "+y" => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        "-y" => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
        "+z" => ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        "-z" => ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        other => return Err(format!("unknown preset '{other}' (reset, +x, -x, +y, -y, +z, -z)")),
    };
    let center = bounds.center();
    let radius = (0.5 * bounds.diagonal()).max(f64::MIN_POSITIVE);
    let view_angle_deg = Orbit::default().view_angle_deg;
    // As `Camera::orbit`: the distance at which the bounding sphere just fits the view.
    let distance = radius / (0.5 * view_angle_deg).to_radians().sin();
    let position = [0, 1, 2].map(|i| center[i] - distance * direction[i]);
    let projection = if orthographic {
        Projection::Orthographic { parallel_scale: radius }
    } else {
        Projection::Perspective { view_angle_deg }
    };
    Camera::look_at(position, center, up, projection).map_err(|e| e.to_string())
}

/// Renders `state` at `width` x `height` and encodes it as `tetray render` writes its PNG (background,
/// colour bar and outline as the state says). Checks the size against `limits` first.
pub fn screenshot_png(
    model: &Model,
    state: &ViewState,
    width: u32,
    height: u32,
    limits: &Limits,
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<u8>, Duration), String> {
    if width == 0 || height == 0 || width > limits.max_screenshot_side || height > limits.max_screenshot_side {
        return Err(format!("screenshot {width}x{height}: each side must be from 1 to {}", limits.max_screenshot_side));
    }
    limits.check_render_size("screenshot", width, height)?;
    let mut state = state.clone();
    state.size = ImageSize { width, height };
    let resolved = state.resolve(model.mesh()).map_err(|e| format!("screenshot: state: {e}"))?;
    let rendered = model
        .render(&resolved.settings, RenderControl { cancel, on_tile: None })
        .map_err(|e| format!("screenshot: {}: {e}", model.name()))?;
    let render = rendered.stats.prep2 + rendered.stats.ray_casting;
    let rgba = state.rgba8(&rendered.image, &resolved, &model.mesh().bounds());
    drop(rendered);
    Ok((encode::png(&rgba, width, height).map_err(|e| e.to_string())?, render))
}
