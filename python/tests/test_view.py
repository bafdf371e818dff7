"""tetray.view: the notebook widget, driven without a notebook as its page would drive it.

The page (crates/tetray-view/web) talks to the widget through anywidget: its ``model.send(obj)``
arrives at the widget's message handler as ``content``, and the widget's ``send(content, buffers)``
reaches the page. Here the handler is called directly and ``send`` is replaced by a recorder that
acknowledges every binary frame, as the page does (the session keeps at most two frames unacknowledged).
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import pytest

import tetray

anywidget = pytest.importorskip("anywidget", reason="tetray.view needs anywidget (pip install 'tetray[widget]')")

from tetray import _tetray  # noqa: E402
from tetray.widget import Viewer  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
WEB = REPO / "crates" / "tetray-view" / "web"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TIMEOUT = 120.0


def open_frame(data: bytes) -> Tuple[Dict[str, Any], bytes]:
    """``[u32 LE N][N bytes JSON header][payload]`` (tetray-view crate doc, binary frames)."""
    assert len(data) >= 4
    (n,) = struct.unpack_from("<I", data, 0)
    assert 4 + n <= len(data)
    return json.loads(data[4 : 4 + n].decode("utf-8")), data[4 + n :]


class Page:
    """Plays the page's part: records what the widget sends, acknowledges frames, sends messages."""

    def __init__(self, widget: Viewer, ack: bool = True) -> None:
        self.widget = widget
        self.ack = ack
        self.texts: List[Dict[str, Any]] = []
        self.frames: List[Tuple[Dict[str, Any], bytes]] = []
        self.changed = threading.Condition()
        self.seq = 0
        widget.send = self._receive  # type: ignore[method-assign]

    def _receive(self, content: Any, buffers: Optional[List[Any]] = None) -> None:
        if isinstance(content, dict) and content.get("type") == "frame_bin":
            assert buffers is not None and len(buffers) == 1, "a frame comes as the message's one buffer"
            header, payload = open_frame(bytes(buffers[0]))
            with self.changed:
                self.frames.append((header, payload))
                self.changed.notify_all()
            if self.ack:
                self.send({"type": "ack", "seq": header["seq"]})
        else:
            assert buffers is None
            with self.changed:
                self.texts.append(content)
                self.changed.notify_all()

    def send(self, message: Any) -> None:
        self.widget._on_page_message(self.widget, message, None)

    def connect(self) -> Dict[str, Any]:
        start = len(self.texts)
        self.send({"type": "connect"})
        return self.wait_text(lambda m: m.get("type") == "hello", start)

    def send_state(self, state: Dict[str, Any], interacting: bool = False) -> int:
        self.seq += 1
        self.send({"type": "state", "seq": self.seq, "state": state, "interacting": interacting})
        return self.seq

    def wait(self, found: Callable[[], Any], what: str, timeout: float = TIMEOUT) -> Any:
        deadline = time.monotonic() + timeout
        with self.changed:
            while True:
                result = found()
                if result is not None:
                    return result
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {what} within {timeout} s; texts {self.texts!r}, frames {[h for h, _ in self.frames]!r}")
                self.changed.wait(left)

    def wait_text(self, match: Callable[[Dict[str, Any]], bool], start: int = 0) -> Dict[str, Any]:
        return self.wait(lambda: next((m for m in self.texts[start:] if match(m)), None), "matching text message")

    def wait_final(self, state_seq: int) -> Tuple[Dict[str, Any], bytes]:
        def found():
            return next(((h, p) for h, p in self.frames if h.get("final") and h["state_seq"] == state_seq), None)

        return self.wait(found, f"final frame of state {state_seq}")


@pytest.fixture
def make_view():
    """``make_view(mesh, **view options) -> (widget, page)``, connected; every widget is closed after."""
    made: List[Viewer] = []

    def make(mesh: tetray.Mesh, ack: bool = True, **options: Any) -> Tuple[Viewer, Page]:
        widget = tetray.view(mesh, **options)
        made.append(widget)
        page = Page(widget, ack=ack)
        page.hello = page.connect()  # type: ignore[attr-defined]
        return widget, page

    yield make
    for widget in made:
        widget.close()


def state_of(widget: Viewer, size: Tuple[int, int]) -> Dict[str, Any]:
    state = widget.state
    state["size"] = list(size)
    return state


def test_connect_gets_hello_with_meta_state_and_limits(small, make_view):
    widget, page = make_view(small, scalar="radius", size=(40, 30))
    hello = page.hello
    assert hello["type"] == "hello"
    assert isinstance(hello["session"], str) and hello["session"]
    meta = hello["meta"]
    assert (meta["points"], meta["tets"]) == (small.n_points, small.n_cells)
    assert [f["name"] for f in meta["fields"]] == small.fields
    assert hello["state"]["tetray_state"] == 1
    assert hello["state"]["field"] == "radius"
    assert hello["state"]["size"] == [40, 30]
    assert hello["limits"]["max_message_bytes"] > 0
    assert widget.meta == meta
    assert widget.height == 640


def test_still_state_refines_then_sends_a_lossless_final_frame(small, make_view):
    widget, page = make_view(small, size=(48, 32))
    seq = page.send_state(state_of(widget, (48, 32)))
    header, payload = page.wait_final(seq)
    assert header["kind"] == "frame"
    assert (header["stride"], header["quality"], header["format"]) == (1, "exact", "png")
    assert (header["width"], header["height"]) == (48, 32)
    assert (header["image_width"], header["image_height"]) == (48, 32)
    assert header["render_ms"] >= 0 and header["latency_ms"] >= 0
    assert header["stats"]["failed_rays"] == 0
    assert payload.startswith(PNG_MAGIC)
    assert struct.unpack(">II", payload[16:24]) == (48, 32)  # the PNG's IHDR
    frames = [h for h, _ in page.frames if h["state_seq"] == seq]
    assert [h["seq"] for h in frames] == sorted(h["seq"] for h in frames)
    for h in frames[:-1]:
        assert not h["final"] and h["quality"] == "refining" and h["stride"] in (8, 4, 2)
    assert frames[-1] is header


def test_an_interacting_state_gets_one_coarse_frame(small, make_view):
    widget, page = make_view(small, size=(64, 48))
    seq = page.send_state(state_of(widget, (320, 240)), interacting=True)

    def coarse():
        return next(((h, p) for h, p in page.frames if h["state_seq"] == seq), None)

    header, payload = page.wait(coarse, "a coarse frame")
    assert (header["quality"], header["format"], header["final"]) == ("coarse", "jpeg", False)
    stride = header["stride"]
    assert stride in (4, 8, 16)
    assert (header["width"], header["height"]) == (-(-320 // stride), -(-240 // stride))
    assert (header["image_width"], header["image_height"]) == (320, 240)
    assert payload[:2] == b"\xff\xd8"  # JPEG's SOI
    time.sleep(0.5)
    assert [h for h, _ in page.frames if h["state_seq"] == seq] == [header]


def test_rgba32f_final_frame_is_tetray_render_bit_for_bit(small, make_view):
    camera = tetray.Camera.orbit(small, azimuth=65, elevation=-20, zoom=1.3)
    widget, page = make_view(small, scalar="radius", camera=camera, size=(41, 29), integrator="exact")
    page.send({"type": "options", "final_format": "rgba32f"})
    state = state_of(widget, (41, 29))
    state["isosurfaces"] = [{"value": float(np.mean(small.field("radius"))), "color": [1, 0.5, 0], "opacity": 0.4}]
    seq = page.send_state(state)
    header, payload = page.wait_final(seq)
    assert header["format"] == "rgba32f"
    pixels = np.frombuffer(payload, dtype="<f4").reshape(29, 41, 4)
    expected = tetray.render(small, state=state).rgba
    assert expected.shape == pixels.shape
    assert np.array_equal(pixels.view(np.uint32), expected.astype("<f4").view(np.uint32))
    assert np.count_nonzero(pixels[..., 3]) > 100  # the mesh is in view: the comparison says something


def test_the_viewer_on_the_gpu_sends_the_cpus_image_within_1e4(small, make_view):
    """backend="gpu": the final frame is the GPU's (a rounding away from the CPU's somewhere), within 1e-4
    of tetray.render's; an unknown backend is a ValueError."""
    widget, page = make_view(small, scalar="radius", size=(41, 29), integrator="exact", backend="gpu")
    page.send({"type": "options", "final_format": "rgba32f"})
    state = state_of(widget, (41, 29))
    seq = page.send_state(state)
    _, payload = page.wait_final(seq)
    pixels = np.frombuffer(payload, dtype="<f4").reshape(29, 41, 4)
    expected = tetray.render(small, state=state).rgba
    assert np.abs(pixels - expected).max() <= 1e-4
    assert not np.array_equal(pixels.view(np.uint32), expected.astype("<f4").view(np.uint32))
    assert np.count_nonzero(pixels[..., 3]) > 100
    with pytest.raises(ValueError, match="backend must be 'cpu' or 'gpu'"):
        tetray.view(small, backend="cuda")


def test_view_options_make_the_state_of_the_same_render(small):
    camera = tetray.Camera.orbit(small, azimuth=10, elevation=35, orthographic=True)
    tf = tetray.TransferFunction([(0, 0.1, 0.2, 0.9), (1, 1, 0.8, 0.1)], [(0, 0.0), (0.6, 0.4), (1, 0.9)])
    options = dict(
        camera=camera, transfer_function=tf, size=(33, 27), integrator="bunyk", range=(0.4, 1.7),
        unit_distance=0.2, early_termination=0.95, clip_planes=[((0, 1.0, 0), (0, 1, 0.2))],
    )
    widget = tetray.view(small, "radius", **options)
    try:
        state = widget.state
        assert state["field"] == "radius" and state["size"] == [33, 27] and state["integrator"] == "bunyk"
        via_state = tetray.render(small, state=state).rgba
        direct = tetray.render(small, "radius", **options).rgba
        assert np.array_equal(via_state.view(np.uint32), direct.view(np.uint32))
        assert np.count_nonzero(direct[..., 3]) > 50
    finally:
        widget.close()


def test_a_newer_state_cancels_the_frame_in_flight(big, make_view):
    widget, page = make_view(big, size=(64, 48))
    first = page.send_state(state_of(widget, (1800, 1800)))
    # Wait until the big frame is being rendered (its first refining pass is out), then supersede it.
    page.wait(lambda: next((h for h, _ in page.frames if h["state_seq"] == first), None), "a frame of the big state")
    second = page.send_state(state_of(widget, (40, 30)))
    header, _ = page.wait_final(second)
    assert (header["width"], header["height"]) == (40, 30)
    time.sleep(0.3)  # a final frame of the first state, if any, would be on its way
    assert not [h for h, _ in page.frames if h["state_seq"] == first and h["final"]]
    assert all(h["state_seq"] <= second for h, _ in page.frames)


def test_handle_returns_at_once_and_the_render_runs_outside_the_gil(big, make_view):
    widget, page = make_view(big, size=(64, 48))
    start = time.perf_counter()
    seq = page.send_state(state_of(widget, (700, 700)))
    handled = time.perf_counter() - start
    # Python runs while the engine renders: count loop turns until the final frame is there.
    turns = 0
    while not any(h.get("final") and h["state_seq"] == seq for h, _ in page.frames):
        turns += 1
        assert time.perf_counter() - start < TIMEOUT
    took = time.perf_counter() - start
    assert handled < 0.25 * took, (handled, took)
    assert turns > 1000


def test_malformed_messages_get_an_error_and_the_session_goes_on(small, make_view):
    widget, page = make_view(small, size=(24, 16))
    widget._session.handle("{ not json")
    error = page.wait_text(lambda m: m.get("type") == "error")
    assert "malformed JSON" in error["message"]
    start = len(page.texts)
    page.send({"type": "no_such_message", "id": 7})
    error = page.wait_text(lambda m: m.get("type") == "error", start)
    assert error["id"] == 7 and "unknown message type 'no_such_message'" in error["message"]
    start = len(page.texts)
    bad = state_of(widget, (24, 16))
    bad["camera"]["position"] = [0, 0, "x"]
    seq = page.send_state(bad)
    error = page.wait_text(lambda m: m.get("type") == "error", start)
    assert error["seq"] == seq and "camera.position[2]" in error["message"]
    seq = page.send_state(state_of(widget, (24, 16)))
    page.wait_final(seq)


def test_requests_are_answered_by_id(small, make_view):
    widget, page = make_view(small, size=(24, 16))
    page.send({"type": "histogram", "id": 3, "field": "radius", "bins": 16})
    reply = page.wait_text(lambda m: m.get("type") == "histogram")
    assert reply["id"] == 3 and len(reply["counts"]) == 16
    page.send({"type": "get_state", "id": 4})
    reply = page.wait_text(lambda m: m.get("type") == "state" and m.get("id") == 4)
    assert reply["state"] == widget.state


def test_state_save_state_screenshot_and_to_image(small, make_view, tmp_path):
    widget, page = make_view(small, size=(64, 48))
    state = state_of(widget, (36, 20))
    state["camera"] = {"position": [4.0, 3.0, 5.0], "focal_point": [0.0, 1.2, 0.0], "view_up": [0, 1, 0],
                       "projection": "perspective", "view_angle": 40.0}
    state["colorbar"] = True
    page.send({"type": "options", "final_format": "rgba32f"})
    seq = page.send_state(state)
    _, payload = page.wait_final(seq)
    assert widget.state["camera"]["position"] == [4.0, 3.0, 5.0]
    assert widget.state["size"] == [36, 20]
    path = tmp_path / "view.json"
    widget.save_state(path)
    saved = tetray.render(small, state=path).rgba
    assert np.array_equal(saved, np.frombuffer(payload, dtype="<f4").reshape(20, 36, 4))
    image = widget.to_image()
    assert np.array_equal(image.rgba, saved)
    png = widget.screenshot(50, 30)
    assert png.startswith(PNG_MAGIC) and struct.unpack(">II", png[16:24]) == (50, 30)
    assert struct.unpack(">II", widget.screenshot()[16:24]) == (36, 20)


def test_a_second_connect_starts_from_the_state_shown(small, make_view):
    widget, page = make_view(small, size=(30, 20))
    state = state_of(widget, (30, 20))
    state["field"] = "radius"
    page.send_state(state)
    page.send_state(dict(state, size=[32, 22]))
    first_session = page.hello["session"]
    hello = page.connect()  # a second view of the widget, or the notebook reopened
    assert hello["session"] != first_session
    assert hello["state"]["field"] == "radius" and hello["state"]["size"] == [32, 22]
    assert widget.state["field"] == "radius"
    # The new view's counter starts again at 1; the new session takes it.
    page.seq = 0
    start = len(page.texts)
    seq = page.send_state(dict(state, size=[26, 18]))
    header, _ = page.wait_final(seq)
    assert (header["width"], header["height"]) == (26, 18)
    assert not [m for m in page.texts[start:] if m.get("type") == "error"]


def test_close_stops_the_thread_and_the_session(small):
    widget = tetray.view(small, size=(24, 16))
    page = Page(widget)
    page.connect()
    thread = widget._drain_thread
    assert thread.is_alive()
    widget.close()
    assert not thread.is_alive()
    assert widget._session.closed
    assert widget._session.next_message(0.0) is None
    page.send({"type": "get_state", "id": 1})  # ignored once closed, no exception
    with pytest.raises(RuntimeError, match="closed"):
        widget._session.handle('{"type": "get_state", "id": 2}')


def test_the_native_session_queues_hello_and_frames(small):
    session = _tetray.ViewSession(small._native, name="tiny")
    try:
        text, data = session.next_message(5.0)
        assert data is None and json.loads(text)["meta"]["name"] == "tiny"
        assert session.next_message(0.0) is None
        state = json.loads(session.state_json())
        state["size"] = [8, 6]
        session.handle(json.dumps({"type": "state", "seq": 1, "state": state}))
        seen = []
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            message = session.next_message(1.0)
            if message is None:
                continue
            assert message[0] is None
            header, _ = open_frame(message[1])
            seen.append(header)
            session.handle(json.dumps({"type": "ack", "seq": header["seq"]}))
            if header["final"]:
                break
        assert seen and seen[-1]["final"] and seen[-1]["state_seq"] == 1
        with pytest.raises(ValueError, match="timeout"):
            session.next_message(-1.0)
    finally:
        session.close()


def test_the_state_argument_and_its_conflicts(small, tmp_path):
    widget = tetray.view(small, size=(20, 10))
    state = widget.state
    widget.close()
    state["field"] = "radius"
    path = tmp_path / "s.json"
    path.write_text(json.dumps(state))
    for given in (state, json.dumps(state), path):
        widget = tetray.view(small, state=given, size=(22, 12))
        try:
            assert widget.state["field"] == "radius" and widget.state["size"] == [22, 12]
        finally:
            widget.close()
    with pytest.raises(TypeError, match="state fixes scalar"):
        tetray.view(small, "radius", state=state)
    with pytest.raises(ValueError, match="no field named 'pressure'"):
        tetray.view(small, "pressure")


def test_bundle_is_one_es_module_with_a_default_export(tmp_path):
    bundle = _tetray.viewer_bundle()
    assert Viewer._esm == bundle
    assert bundle.startswith("// tetray view: the notebook widget's module")
    assert "\nexport default {" in bundle
    assert not [line for line in bundle.split("\n") if line.startswith("import")]
    assert "// ---- viewer.js ----" in bundle
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the module's syntax is not checked")
    module = tmp_path / "bundle.mjs"
    module.write_text(bundle, encoding="utf-8")
    r = subprocess.run([node, "--check", str(module)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    reference = WEB / "tools" / "bundle.mjs"
    if reference.exists():
        out = tmp_path / "reference.js"
        r = subprocess.run([node, str(reference), str(out)], cwd=WEB, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        # Fails too when the installed wheel was built from other web files than these: reinstall it.
        assert out.read_text(encoding="utf-8") == bundle, "the Rust bundle differs from tools/bundle.mjs's"


def test_view_without_anywidget_says_how_to_install_it(small, monkeypatch):
    monkeypatch.setitem(sys.modules, "anywidget", None)  # import anywidget now raises ImportError
    monkeypatch.delitem(sys.modules, "tetray.widget")
    with pytest.raises(ImportError, match=r"pip install 'tetray\[widget\]'"):
        tetray.view(small)


# ---- the real page, in headless Chromium, over a stand-in for anywidget's model ----

HARNESS = """<!doctype html>
<meta charset="utf-8">
<body style="margin: 0"><div id="host"></div>
<script type="module">
// anywidget's side of the comm, played over HTTP: model.send posts (in order), custom messages and
// frame buffers (as DataViews, as anywidget gives them) come from a long poll.
import widget from "./bundle.mjs";
const listeners = [];
let chain = Promise.resolve();
const post = (path, body) => { chain = chain.then(() => fetch(path, { method: "POST", body: JSON.stringify(body) })); };
const model = {
  get: (key) => (key === "height" ? 500 : undefined),
  on: (event, cb) => { if (event === "msg:custom") listeners.push(cb); },
  off: (event, cb) => { const i = listeners.indexOf(cb); if (i >= 0) listeners.splice(i, 1); },
  send: (message) => post("/send", message),
};
widget.render({ model, el: document.getElementById("host") });
setInterval(() => {
  const canvas = document.querySelector("canvas.tv-image");
  const ctx = canvas.getContext("2d");
  const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
  let lit = 0;
  for (let i = 0; i < data.length; i += 4) if (data[i] + data[i + 1] + data[i + 2] > 30) lit++;
  post("/log", { width: canvas.width, height: canvas.height, lit });
}, 500);
for (;;) {
  const list = await (await fetch("/poll")).json();
  for (const m of list) {
    if (m.frame !== undefined) {
      const bytes = Uint8Array.from(atob(m.frame), (c) => c.charCodeAt(0));
      for (const cb of [...listeners]) cb({ type: "frame_bin" }, [new DataView(bytes.buffer)]);
    } else {
      for (const cb of [...listeners]) cb(m.text, []);
    }
  }
}
</script>
"""


def chromium() -> Optional[str]:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.skipif(chromium() is None, reason="Chromium is not installed: the page is not run")
def test_the_page_drives_the_widget_in_chromium(small, tmp_path):
    import base64
    import http.server
    import queue

    widget = tetray.view(small, size=(64, 48))
    outbox: "queue.Queue[Dict[str, Any]]" = queue.Queue()
    received: List[Dict[str, Any]] = []
    logs: List[Dict[str, Any]] = []
    changed = threading.Condition()

    finals: List[int] = []

    def send(content: Any, buffers: Optional[List[Any]] = None) -> None:
        if buffers:
            header, _ = open_frame(bytes(buffers[0]))
            if header.get("final"):
                finals.append(header["seq"])
            outbox.put({"frame": base64.b64encode(bytes(buffers[0])).decode()})
        else:
            outbox.put({"text": content})

    widget.send = send  # type: ignore[method-assign]

    class Handler(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args: Any) -> None:
            pass

        def reply(self, body: bytes, content_type: str) -> None:
            self.send_response(200)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:
            if self.path == "/":
                self.reply(HARNESS.encode(), "text/html; charset=utf-8")
            elif self.path == "/bundle.mjs":
                self.reply(Viewer._esm.encode(), "text/javascript; charset=utf-8")
            elif self.path == "/poll":
                messages = []
                try:
                    messages.append(outbox.get(timeout=0.5))
                    while True:
                        messages.append(outbox.get_nowait())
                except queue.Empty:
                    pass
                self.reply(json.dumps(messages).encode(), "application/json")
            else:
                self.send_error(404)

        def do_POST(self) -> None:
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            if self.path == "/send":
                widget._on_page_message(widget, body, None)
                with changed:
                    received.append(body)
                    changed.notify_all()
            else:
                with changed:
                    logs.append(body)
                    changed.notify_all()
            self.reply(b"{}", "application/json")

    class Server(http.server.ThreadingHTTPServer):
        def handle_error(self, request: Any, client_address: Any) -> None:
            pass  # the long poll's connection breaks when the browser goes

    server = Server(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}/"
    browser = subprocess.Popen(
        [chromium(), "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--remote-debugging-port=0",
         f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1100,700", url],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        def final_acked() -> Optional[Tuple[List[Dict[str, Any]], List[int], List[Dict[str, Any]]]]:
            # The page acknowledges a frame once it has parsed it; the canvas shows the mesh once drawn.
            states = [m for m in received if m.get("type") == "state"]
            acks = [m["seq"] for m in received if m.get("type") == "ack" and m["seq"] in finals]
            lit = [entry for entry in logs if entry["lit"] > 100]
            return (states, acks, lit) if states and acks and lit else None

        deadline = time.monotonic() + TIMEOUT
        with changed:
            while final_acked() is None:
                assert time.monotonic() < deadline, f"the page did not draw a frame: sent {received!r}, logs {logs[-3:]!r}"
                changed.wait(1.0)
        states, acks, lit = final_acked()
        assert received[0] == {"type": "connect"}
        # The page took hello's state and sent it at its own canvas size.
        assert states[0]["seq"] == 1 and states[0]["state"]["size"] != [64, 48]
        assert widget.state["size"] == states[-1]["state"]["size"]
        assert lit[-1]["width"] == states[-1]["state"]["size"][0]
    finally:
        browser.terminate()
        browser.wait(timeout=10)
        server.shutdown()
        server.server_close()
        widget.close()
