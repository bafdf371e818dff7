//! # tetray-view: the interactive viewer of tetray
//!
//! `tetray view MESH [render options]` serves an interactive, progressive viewer of the exact renderer to
//! a browser; the Python package shows the same viewer in a notebook. This crate is a thin shell around
//! the engine (trame and jupyter_rfb are the models): the engine never learns it is served, and every
//! final frame is bit for bit the image `tetray render --state` writes for the same state (its float
//! image; its PNG too, unless the state asks for a colour bar or outline, which frames leave to the page).
//!
//! ## Modules
//! | module | job | depends on |
//! |---|---|---|
//! | [`model`] | the loaded mesh shared by all sessions: the [`tetray::Scene`] (renumbered as `tetray render` renumbers it), name, metadata JSON (fields, ranges, bounds, counts), histograms cached per (field, bins, log, range) | tetray |
//! | [`scheduler`] | one render thread per session: latest state wins, a new state cancels the frame in flight, a coarse frame while interacting, progressive refining then a lossless final frame when still; flow control (at most 2 frames unacknowledged) | tetray, std threads only (no async runtime) |
//! | [`protocol`] | the [`Session`]: message handling ([`Session::handle_text`]), replies, screenshots; transport-agnostic | scheduler, model |
//! | [`frames`] | who renders the frames: the CPU engine, or a [`Frames`] back end given to the model (`GpuFrames`, feature `gpu`: the walk on a GPU, what it does not render on the CPU) | tetray (tetray-gpu with `gpu`) |
//! | [`encode`] | JPEG (coarse, refining), PNG (final, screenshots), raw `f32`, the binary frame envelope | jpeg-encoder, png |
//! | [`assets`] | the embedded page (every page file of `web/`, listed by `build.rs`) and the notebook widget's one-file bundle (the rule of `web/bundle.md`) | - |
//! | `server` (feature `server`, default on) | axum + tokio: routes, token, Host/Origin checks, the WebSocket pump, browser opening | axum, tokio |
//!
//! The Python package uses `model` + `scheduler` + `protocol` + `assets` with `default-features = false`:
//! no tokio or axum in the wheel.
//!
//! ## Using it
//! The command line builds a [`Model`] and serves it:
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::Arc;
//! use tetray_view::Model;
//!
//! let mesh = tetray::structured::default_dataset_with_size([12, 10, 8]);
//! let model = Arc::new(Model::with_default_view(mesh, "default dataset", tetray::frame::ImageSize { width: 800, height: 600 })?);
//! # #[cfg(feature = "server")]
//! tetray_view::serve(model, tetray_view::ServerConfig { open_browser: true, ..Default::default() })?; // prints the URL, blocks
//! # Ok(()) }
//! ```
//! Any other transport (the notebook widget) makes one [`Session`] per client, passes it a sink for the
//! [`Outgoing`] messages and calls [`Session::handle_text`] with each text message; dropping the session
//! stops its threads. See the example on [`Session`].
//!
//! ## The state
//! A view is a [`tetray::state::ViewState`] (its JSON is documented there): field, size, camera, transfer
//! function with range and log setting, unit distance, integrator and modes, background, colour bar,
//! outline, and `ui` (the page's own settings, kept untouched). The page sends the whole state with every
//! change; the session resolves it on the mesh ([`tetray::state::ViewState::resolve`]) and renders the
//! resolved settings, which is what `tetray render --state` and `tetray.render(mesh, state=...)` do.
//! Frames show the volume composited over the background only; the colour bar and outline of the state
//! go into screenshots (the page draws its own legend over the frames).
//!
//! ## Messages (JSON text)
//! | direction | `type` | fields | answer |
//! |---|---|---|---|
//! | server -> page | `hello` | `protocol` (1), `session` (id), `meta` (as `GET /api/meta`), `state` (the initial state), `limits` (`max_message_bytes`, `max_screenshot_side`, `max_screenshot_pixels`, `max_render_bytes`, `max_unacknowledged`) | sent once when the session starts |
//! | page -> server | `connect` | - | `hello` again (a notebook view has no connection moment of its own) |
//! | page -> server | `state` | `seq` (the page's counter, increasing), `state` (the whole state JSON), `interacting` (bool, default false: true while the mouse drags or a slider moves) | frames; an `error` with `seq` if the state is invalid or `seq` is not after the previous one (the previous state stays) |
//! | page -> server | `ack` | `seq` (of a received binary message; cumulative: acknowledges every one up to it) | none; an `error` for a `seq` never sent |
//! | page -> server | `options` | `final_format`: `"png"` (default) or `"rgba32f"`; `progress_format`: `"jpeg"` (default) or `"rgba32f"` (coarse and refining frames); either may be left out | none; applies from the next state on |
//! | page -> server | `histogram` | `id`, `field` (default: the state's), `bins` (1..4096, default 256), `log` (bool), `range` (optional `[lo, hi]`, default the field's, positive when `log`) | `histogram`: `id`, `field`, `range`, `log`, `counts` (volume in each bin), `below`, `above` (volume outside the range) |
//! | page -> server | `tf_auto` | `id`, `field` (default: the state's), `depth` (expected optical depth along a mean chord, default 1), `colormap` (built-in name, default viridis), `log`, `range` | `transfer`: `id`, `transfer` (tetray TF JSON with its `range`), as `tetray tf auto` makes it |
//! | page -> server | `parse_tf` | `id`, `text` (file contents, at most 1 MiB: tetray JSON, a ParaView preset file, or the paper's text format), `preset` (optional name) | `transfer`: `id`, `transfer`, `presets` (the names in a ParaView file; without `preset` the first is taken) |
//! | page -> server | `colormap` | `id`, `name` (built-in) | `transfer`: `id`, `transfer` (the map's colours with the default opacity) |
//! | page -> server | `camera` | `id`, `preset`: `"reset"` (the initial camera), `"+x"`, `"-x"`, `"+y"`, `"-y"`, `"+z"`, `"-z"` (view direction, ParaView's meaning: +x looks along +X with +Z up; the z views have +Y up), `orthographic` (bool, default the state's projection) | `camera`: `id`, `camera` (camera JSON framing the whole mesh) |
//! | page -> server | `screenshot` | `id`, `width`, `height` (1..`max_screenshot_side` each, at most `max_screenshot_pixels` and `max_render_bytes` by the estimate of [`protocol::BYTES_PER_PIXEL_ESTIMATE`]), `state` (optional, else the current one) | a binary message with `kind: "screenshot"`, `format: "png"`, with the state's background, colour bar and outline, as `tetray render` writes it; one at a time per session |
//! | page -> server | `get_state` | `id` | `state`: `id`, `state` |
//! | server -> page | `error` | `message` (what is wrong, naming the key or the JSON path), and the `id` or `seq` it answers if the message had one | - |
//!
//! Malformed JSON, unknown types, unknown keys, missing or ill-typed fields and messages over
//! `max_message_bytes` get an `error`; the connection stays up (the server closes it only above twice
//! that size). Binary messages from the page are refused the same way.
//!
//! ## Binary frames (server -> page)
//! One WebSocket binary message (or one Jupyter message buffer): `[u32 little-endian N][N bytes UTF-8 JSON
//! header][payload]` ([`encode::envelope`], [`encode::open_envelope`]). Header fields:
//! | field | meaning |
//! |---|---|
//! | `kind` | `"frame"` or `"screenshot"` |
//! | `seq` | the number of this binary message in the session, increasing (screenshots take one too, so every binary message is acknowledged alike; they never wait for acks) |
//! | `state_seq` | frames: the `seq` of the state message rendered |
//! | `id` | screenshots: the request's `id` |
//! | `stride` | 16, 8 or 4 (coarse), 8, 4 or 2 (refining), 1 (final) |
//! | `final` | true for the last frame of a state (stride 1, lossless) |
//! | `quality` | `"coarse"` (while interacting), `"refining"` (the progressive passes of a still view), `"exact"` (final) |
//! | `format` | `"jpeg"`, `"png"`, or `"rgba32f"` (raw little-endian premultiplied `f32` RGBA, row-major, top row first; only when asked with `options`) |
//! | `width`, `height` | the payload's size: ceil(W/stride) x ceil(H/stride) |
//! | `image_width`, `image_height` | frames: the state's full size (the page scales the payload up to it) |
//! | `render_ms` | Prep II + ray casting of this frame so far, ms |
//! | `latency_ms` | frames: from the state message's arrival to this frame being sent, ms |
//! | `stats` | final frames: the paper's Table 2 figures ([`scheduler::stats_json`]: `prep2_s`, `ray_casting_s`, `rays`, `active_pixels`, `cell_steps`, `steps_per_second_per_core`, `exact_rays`, `tie_rays`, `planar_rays`, `failed_rays`, `nan_segments`, `visible_boundary_faces`, `entries`, `frame_bytes`, `threads`, `range`, `unit_distance`) |
//!
//! JPEG has no alpha: with a transparent background, coarse and refining frames show the premultiplied
//! colour over black; the final PNG carries the alpha.
//!
//! ## Scheduling
//! * One render thread per session ([`scheduler`]) takes the newest state; a state arriving meanwhile
//!   replaces any pending one and raises the cancel flag of the frame in flight (the engine stops at its
//!   next tile). Exception: a coarse frame younger than 100 ms is let finish when the new state is also
//!   interacting, so that dragging always shows frames.
//! * An interacting state renders one coarse frame: the same camera at ceil(W/s) x ceil(H/s) pixels, s in
//!   {4, 8, 16}, the finest whose predicted time (Prep II of the last coarse frame + rays x the measured
//!   time per ray) is under 30 ms; 8 before anything has been timed. Never final.
//! * A still state renders the full image progressively: the engine's coarse-to-fine passes at strides
//!   8, 4, 2, 1 over one Prep II, a `refining` frame after each pass but the last (the pixels with
//!   `x % s == 0 && y % s == 0`, exactly those the passes so far computed), then the final frame. Its
//!   pixels are `tetray render`'s for the same state: the progressive order changes which pixel is
//!   computed when, never its value.
//! * Encoding runs on a second thread per session, in order (a refining frame never overtakes its final
//!   frame), off the rayon workers.
//! * Flow control: at most 2 frames are unacknowledged; meanwhile only the newest frame is held (frames
//!   come in state order, so a held final frame is only replaced by a frame of a newer state).
//! * The page draws the newest frame whose `state_seq` is at least the last drawn one's (a coarse frame
//!   never replaces a final frame of the same or a newer state), scales smaller frames up, acknowledges
//!   every binary message, and shows quality and times.
//!
//! ## HTTP (feature `server`)
//! Every request needs the token and passes the checks of the `server` module: `Host` must name the
//! bound address (`127.0.0.1:PORT`, `localhost:PORT`, `[::1]:PORT`, the `--host` one, a name given with
//! `--allow-host NAME`, or, bound to `0.0.0.0` or `::`, the machine's host name, whose address is then
//! printed too), else 403 (DNS rebinding); a present `Origin` must be `http://` + such a host, else 403 (a
//! missing one is accepted: browsers always send it on WebSocket upgrades, so only non-browser clients,
//! which must hold the token, omit it); the token comes as `?token=T`, the cookie `tetray_token_PORT`
//! (set HttpOnly, SameSite=Strict by `GET /`; the port is in the name because cookies are per host, not
//! per port), or `Authorization: Bearer T`, compared in constant time: missing 401, wrong 403; a request
//! holding only the cookie with `Sec-Fetch-Site: cross-site` or `same-site` gets 403 (an `<img>` or
//! `<script>` on another site, or on another port of localhost, which is same-site; `same-origin` and
//! `none`, a typed address, pass).
//! | route | answer |
//! |---|---|
//! | `GET /` | the page (`index.html`), and the cookie |
//! | `GET /NAME` | an embedded page file ([`assets::all`]: `viewer.js`, `app.js`, ...), else 404 |
//! | `GET /api/meta` | `{name, points, tets, bounds: {min, max}, fields: [{name, association: "point" or "cell", range: [lo, hi] or null, constant}], default_field, colormaps, times: null}` |
//! | `GET /api/state?session=ID` | that session's current state (without `session`: the initial state; an unknown id: 404) |
//! | `GET /api/screenshot?session=ID&width=W&height=H` | PNG of that session's state at W x H (default the state's size), as the `screenshot` message makes it; 400 with the reason when refused |
//! | `GET /ws` | the WebSocket upgrade: a new session (each tab its own); at most [`server::MAX_SESSIONS`] (32) at once, further upgrades get 503 until one closes |
//!
//! Responses, refusals included, carry `Cache-Control: no-store`, `X-Frame-Options: DENY`,
//! `X-Content-Type-Options: nosniff`, `Referrer-Policy: no-referrer` and `Cross-Origin-Resource-Policy:
//! same-origin`; the page also `Content-Security-Policy: default-src 'self'; img-src 'self' blob: data:;
//! style-src 'self' 'unsafe-inline'; connect-src 'self' ws: wss:`. No route reads a request body (bodies are limited to 64
//! KiB); WebSocket messages to twice `max_message_bytes` (2 MiB by default), at most 16 of them waiting
//! for their session (the socket is not read meanwhile).

pub mod assets;
pub mod encode;
pub mod frames;
pub mod model;
pub mod protocol;
pub mod scheduler;
#[cfg(feature = "server")]
pub mod server;

pub use frames::Frames;
#[cfg(feature = "gpu")]
pub use frames::GpuFrames;
pub use model::{Model, ModelError};
pub use protocol::{Limits, Outgoing, Session, Sink};
#[cfg(feature = "server")]
pub use server::{serve, ServeError, Server, ServerConfig, ServerHandle};
