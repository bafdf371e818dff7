//! The notebook widget's native half: a `tetray_view::Session` (the viewer's protocol and its progressive
//! scheduler, the very ones `tetray view` serves) over a `Model` of a Python mesh, with its outgoing
//! messages queued for Python.
//!
//! The session's sink is called from its render, encoder and screenshot threads, sometimes under the
//! session's own locks. It must never wait for the GIL (a Python thread holding the GIL may be waiting
//! on the session), so it only pushes into a channel. A Python thread drains the channel with
//! [`ViewSession::next_message`], which waits with the GIL released, and forwards each message to the
//! page. Every call into the session ([`ViewSession::handle`], [`ViewSession::close`], screenshots)
//! releases the GIL too.
//!
//! A notebook view announces itself with `{"type": "connect"}` (a comm has no connect moment of its
//! own; `web/bundle.md`). Each connect starts a new session over the same model, so that the view's own
//! `seq` counter (which starts at 1) is the one the session checks, and the view starts from the state
//! the widget was showing: its `hello` carries that state, and the new session is given it first.

use crate::{value_error, Mesh};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tetray::frame::ImageSize;
use tetray::state::ViewState;
use tetray_view::{Model, Outgoing, Session};

/// The live session and the sender its sink clones (dropped on close, so the channel ends).
struct Slot {
    session: Arc<Session>,
    sender: Sender<Outgoing>,
}

/// A message for the page as Python gets it: `(text, None)` or `(None, frame bytes)`.
type PageMessage<'py> = (Option<String>, Option<Bound<'py, PyBytes>>);

/// One widget's viewer session: page messages in (`handle`), messages for the page out (`next_message`).
#[pyclass(frozen, module = "tetray._tetray")]
pub struct ViewSession {
    model: Arc<Model>,
    /// None once closed. Held only for a clone or a swap, never across a call into the session.
    slot: Mutex<Option<Slot>>,
    outgoing: Mutex<Receiver<Outgoing>>,
    screenshot_cancel: Arc<AtomicBool>,
}

/// A sink that queues messages; when `replace_state` is given, the first message (the session's `hello`,
/// sent before `Session::new` returns) carries that state instead of the model's initial one.
fn queueing_sink(sender: Sender<Outgoing>, replace_state: Option<Value>) -> tetray_view::Sink {
    let sender = Mutex::new(sender);
    let replace_state = Mutex::new(replace_state);
    Box::new(move |message| {
        let message = match (message, replace_state.lock().unwrap_or_else(|e| e.into_inner()).take()) {
            (Outgoing::Text(text), Some(state)) => match serde_json::from_str::<Value>(&text) {
                Ok(mut hello) if hello["type"] == "hello" => {
                    hello["state"] = state;
                    Outgoing::Text(hello.to_string())
                }
                _ => Outgoing::Text(text),
            },
            (message, _) => message,
        };
        // The receiver lives as long as the ViewSession; a send after it is gone has no one to reach.
        let _ = sender.lock().unwrap_or_else(|e| e.into_inner()).send(message);
    })
}

impl ViewSession {
    fn session(&self) -> PyResult<Arc<Session>> {
        match &*self.slot.lock().unwrap_or_else(|e| e.into_inner()) {
            Some(slot) => Ok(slot.session.clone()),
            None => Err(PyRuntimeError::new_err("the view session is closed")),
        }
    }

    fn parse_state(text: &str) -> PyResult<ViewState> {
        ViewState::parse(text).map_err(|e| value_error(format!("state: {e}")))
    }
}

#[pymethods]
impl ViewSession {
    /// A session over `mesh`'s scene: `state_json` (a view state's JSON text) is the view
    /// sessions start from, else the default view at `size` (width, height). `name` is what the page
    /// and errors call the mesh (default: the mesh's name, else "mesh"). `backend` "gpu" renders the
    /// frames on a GPU where it can (`tetray_view::GpuFrames`). Sends `hello` (queued).
    #[new]
    #[pyo3(signature = (mesh, state_json = None, name = None, size = (512, 512), backend = "cpu"))]
    fn new(
        py: Python<'_>,
        mesh: &Mesh,
        state_json: Option<&str>,
        name: Option<String>,
        size: (u32, u32),
        backend: &str,
    ) -> PyResult<ViewSession> {
        if !matches!(backend, "cpu" | "gpu") {
            return Err(value_error(format!("backend must be 'cpu' or 'gpu', not '{backend}'")));
        }
        let name = name.or_else(|| mesh.name.clone()).unwrap_or_else(|| "mesh".to_string());
        let initial = state_json.map(ViewSession::parse_state).transpose()?;
        // The model shares the Python mesh's scene (no copy, no second Prep I), so frames are the pixels
        // of `tetray.render` on the same mesh.
        let scene = mesh.scene();
        let model = py
            .detach(move || {
                let initial = match initial {
                    Some(state) => state,
                    None => ViewState::initial(&scene, ImageSize { width: size.0, height: size.1 })
                        .map_err(|source| tetray_view::ModelError::State { name: name.clone(), source })?,
                };
                Model::from_scene(scene, name, initial)
            })
            .map_err(|e| value_error(e.to_string()))?;
        let model = Arc::new(if backend == "gpu" { on_gpu(py, model)? } else { model });
        let (sender, receiver) = mpsc::channel();
        let session = Arc::new(Session::new(model.clone(), queueing_sink(sender.clone(), None)));
        Ok(ViewSession {
            model,
            slot: Mutex::new(Some(Slot { session, sender })),
            outgoing: Mutex::new(receiver),
            screenshot_cancel: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Handles one message of the page (JSON text): replies, frames and errors are queued.
    fn handle(&self, py: Python<'_>, text: &str) -> PyResult<()> {
        let session = self.session()?;
        py.detach(|| session.handle_text(text));
        Ok(())
    }

    /// A view has connected (`{"type": "connect"}`): a new session over the same model replaces the
    /// old one, its `hello` carrying the state shown so far. Messages of the old session not yet taken
    /// are dropped (their frame numbers mean nothing to the new one).
    fn connect(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| {
            // The lock is held throughout (the sinks never take it) so that no message of the old
            // session is queued after the new hello, and no caller sees the slot empty.
            let mut guard = self.slot.lock().unwrap_or_else(|e| e.into_inner());
            let Some(Slot { session, sender }) = guard.take() else {
                return Err(PyRuntimeError::new_err("the view session is closed"));
            };
            let carried = session.state();
            // The render thread stops at its next tile; `handle` calls in flight hold their own Arc.
            drop(session);
            while self.outgoing.lock().unwrap_or_else(|e| e.into_inner()).try_recv().is_ok() {}
            let fresh = carried != *self.model.initial_state();
            let sink = queueing_sink(sender.clone(), fresh.then(|| carried.to_value()));
            let session = Arc::new(Session::new(self.model.clone(), sink));
            if fresh {
                // `seq` 0 comes before the view's first state (its counter starts at 1); interacting, so
                // only one coarse frame is spent before the view's own state replaces it.
                let message = json!({"type": "state", "seq": 0, "state": carried.to_value(), "interacting": true});
                session.handle_text(&message.to_string());
            }
            *guard = Some(Slot { session, sender });
            Ok(())
        })
    }

    /// The next message for the page, waiting at most `timeout` seconds with the GIL released:
    /// `(text, None)` for a JSON text message, `(None, bytes)` for a binary frame
    /// (`[u32 LE N][N bytes JSON header][payload]`), or None when there was none in time or the
    /// session is closed and every message was taken.
    #[pyo3(signature = (timeout = 0.1))]
    fn next_message<'py>(&self, py: Python<'py>, timeout: f64) -> PyResult<Option<PageMessage<'py>>> {
        if !(timeout.is_finite() && timeout >= 0.0) {
            return Err(PyValueError::new_err(format!("timeout {timeout} must be finite and >= 0")));
        }
        let wait = Duration::from_secs_f64(timeout);
        let received = py.detach(|| self.outgoing.lock().unwrap_or_else(|e| e.into_inner()).recv_timeout(wait));
        Ok(match received {
            Ok(Outgoing::Text(text)) => Some((Some(text), None)),
            Ok(Outgoing::Binary(bytes)) => Some((None, Some(PyBytes::new(py, &bytes)))),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => None,
        })
    }

    /// True once `close` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.slot.lock().unwrap_or_else(|e| e.into_inner()).is_none()
    }

    /// The current view state's JSON text (the last valid state of the page, the initial one before).
    fn state_json(&self) -> PyResult<String> {
        Ok(self.session()?.state().to_json())
    }

    /// The model's initial state's JSON text (what a new view starts from).
    fn initial_state_json(&self) -> String {
        self.model.initial_state().to_json()
    }

    /// The mesh's metadata JSON text (the `meta` of `hello`).
    fn meta_json(&self) -> String {
        self.model.meta().to_string()
    }

    /// The session's id (the `session` of its `hello`).
    #[getter]
    fn id(&self) -> PyResult<String> {
        Ok(self.session()?.id().to_string())
    }

    /// Frames sent and not yet acknowledged by an `ack`.
    #[getter]
    fn unacknowledged(&self) -> PyResult<usize> {
        Ok(self.session()?.unacknowledged())
    }

    /// The PNG of `state_json` (default: the current state) at `width` x `height`, as the viewer's
    /// screenshot button makes it (background, colour bar and outline as the state says), rendered with
    /// the GIL released.
    #[pyo3(signature = (width, height, state_json = None))]
    fn screenshot<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
        state_json: Option<&str>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let session = self.session()?;
        let state = match state_json {
            Some(text) => ViewSession::parse_state(text)?,
            None => session.state(),
        };
        let cancel = self.screenshot_cancel.clone();
        let result = py.detach(|| {
            tetray_view::protocol::screenshot_png(&self.model, &state, width, height, session.limits(), Some(&cancel))
        });
        let (png, _) = result.map_err(value_error)?;
        Ok(PyBytes::new(py, &png))
    }

    /// Stops the session: the frame in flight is cancelled at its next tile, screenshots in progress
    /// stop, and `next_message` returns None once the queue is empty. Closing twice is harmless.
    fn close(&self, py: Python<'_>) {
        self.screenshot_cancel.store(true, Ordering::Relaxed);
        let slot = self.slot.lock().unwrap_or_else(|e| e.into_inner()).take();
        // Dropping the session joins its threads: with the GIL released, since a render thread may be
        // busy for up to one tile.
        py.detach(move || drop(slot));
        // Messages the session queued before it closed (a reply the drain thread had not taken yet) are
        // not delivered: a closed session says nothing more.
        let outgoing = self.outgoing.lock().unwrap_or_else(|e| e.into_inner());
        while outgoing.try_recv().is_ok() {}
    }
}

/// The notebook widget's ES module: the page's modules joined by the rule of `web/bundle.md`.
#[pyfunction]
pub fn viewer_bundle() -> PyResult<String> {
    tetray_view::assets::widget_bundle().map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The initial view state's JSON text for `mesh` at `size` (the default camera, transfer function and
/// field, as `tetray render` starts from).
#[pyfunction]
pub fn initial_state_json(mesh: &Mesh, size: (u32, u32)) -> PyResult<String> {
    let scene = mesh.scene();
    ViewState::initial(&scene, ImageSize { width: size.0, height: size.1 })
        .map(|s| s.to_json())
        .map_err(|e| value_error(mesh.prefixed(e)))
}

/// The model with its frames on the GPU ([`tetray_view::GpuFrames`], which uploads the scene's cells);
/// without the `gpu` feature, an error.
fn on_gpu(py: Python<'_>, model: Model) -> PyResult<Model> {
    #[cfg(feature = "gpu")]
    {
        let frames = py
            .detach(|| tetray_view::GpuFrames::new(model.scene()))
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("backend='gpu': {e}")))?;
        Ok(model.with_frames(Arc::new(frames)))
    }
    #[cfg(not(feature = "gpu"))]
    {
        let _ = (py, model);
        Err(pyo3::exceptions::PyRuntimeError::new_err(
            "this tetray was built without the GPU back end (the native module's `gpu` feature)",
        ))
    }
}
