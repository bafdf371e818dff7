"""Fixtures of the browser tests: a `tetray view` server per dataset, one headless Chromium driven by
Selenium, and helpers that read the page through its test hook `window.tetrayViewer` (web/viewer.js,
`ViewerHandle`) and through a recorder of the page's own WebSocket traffic.

Nothing here downloads a browser: Chromium and chromedriver are Debian's (`/usr/bin/chromium`,
`/usr/bin/chromedriver`, or `TETRAY_CHROMIUM` / `TETRAY_CHROMEDRIVER`), given to Selenium explicitly,
and Selenium Manager is told it is offline (`SE_OFFLINE`).
"""

from __future__ import annotations

import base64
import io
import json
import os
import selectors
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, List, Optional, Sequence

import numpy as np
import pytest
from PIL import Image

# Before selenium is imported: Selenium Manager must never fetch a browser or a driver.
os.environ["SE_OFFLINE"] = "true"

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"
CHROMIUM = Path(os.environ.get("TETRAY_CHROMIUM", "/usr/bin/chromium"))
CHROMEDRIVER = Path(os.environ.get("TETRAY_CHROMEDRIVER", "/usr/bin/chromedriver"))
WINDOW = (1400, 900)
# A final frame of the default dataset at the page's size (about 1060 x 730) takes 2-3 s on 2 cores.
FINAL_TIMEOUT_S = 120

# Installed before any page script runs: keeps the hello message and the header of every binary frame
# the page's WebSocket receives, and the text of every message it sends, so that a test sees the
# protocol itself and not only what the page chose to draw. The hook has no session id (see the
# report), so the session for GET /api/state comes from here too.
RECORDER = r"""
(() => {
  const Native = window.WebSocket;
  const rec = { hello: null, frames: [], sent: [] };
  window.__tetrayRecord = rec;
  class Recorded extends Native {
    constructor(...args) {
      super(...args);
      this.addEventListener("message", (event) => {
        const t = performance.now();
        if (typeof event.data === "string") {
          try {
            const m = JSON.parse(event.data);
            if (m.type === "hello") rec.hello = m;
          } catch (e) {}
        } else if (event.data instanceof ArrayBuffer) {
          const n = new DataView(event.data).getUint32(0, true);
          const header = JSON.parse(new TextDecoder().decode(new Uint8Array(event.data, 4, n)));
          delete header.stats;
          header.t = t;
          rec.frames.push(header);
        }
      });
    }
    send(data) {
      if (typeof data === "string") {
        try {
          const m = JSON.parse(data);
          if (m.type !== "ack") rec.sent.push({ type: m.type, seq: m.seq, interacting: m.interacting, t: performance.now() });
        } catch (e) {}
      }
      return super.send(data);
    }
  }
  window.WebSocket = Recorded;
})();
"""


def cli_binary() -> Path:
    if os.environ.get("TETRAY_CLI"):
        return Path(os.environ["TETRAY_CLI"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    return target / "release" / "tetray"


@pytest.fixture(scope="session")
def cli() -> Path:
    path = cli_binary()
    if not path.exists():
        pytest.fail(f"the CLI binary {path} is not built: run `cargo build --release -p tetray-cli` (run.sh does)")
    return path


def blunt_fin_args() -> List[str]:
    grid = SHARED_DATA / "blunt_fin" / "bluntfinxyz.bin"
    q = SHARED_DATA / "blunt_fin" / "bluntfinq.bin"
    if not (grid.exists() and q.exists()):
        pytest.skip(f"{grid.parent} is absent (the shared datasets live in ../shared/data beside the repository)")
    return [str(grid), "--q", str(q)]


@dataclass
class ViewServer:
    """A running `tetray view MESH_ARGS --no-browser --port 0`."""

    process: subprocess.Popen
    url: str
    port: int
    token: str
    mesh_args: List[str]
    log: Path

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def get(self, path: str, headers: Optional[dict] = None) -> tuple:
        """GET with the token as a bearer: (status, body bytes)."""
        request = urllib.request.Request(self.base + path, headers={"Authorization": f"Bearer {self.token}", **(headers or {})})
        try:
            with urllib.request.urlopen(request, timeout=60) as response:
                return response.status, response.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_server(cli: Path, mesh_args: Sequence[str], log_dir: Path, name: str) -> ViewServer:
    log = log_dir / f"{name}.stderr"
    stderr = open(log, "wb")
    process = subprocess.Popen(
        [str(cli), "view", *mesh_args, "--no-browser", "--port", "0"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=stderr,
    )
    stderr.close()
    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    line = b""
    deadline = time.monotonic() + 120
    while not line.endswith(b"\n") and time.monotonic() < deadline:
        if process.poll() is not None:
            break
        if selector.select(timeout=0.5):
            byte = process.stdout.read1(1) if hasattr(process.stdout, "read1") else process.stdout.read(1)
            if not byte:
                break
            line += byte
    selector.close()
    text = line.decode(errors="replace").strip()
    prefix = "tetray view: "
    if not text.startswith(prefix + "http://"):
        process.kill()
        process.wait()
        pytest.fail(f"`tetray view` printed {text!r} instead of its address; stderr:\n{log.read_text(errors='replace')}")
    url = text[len(prefix) :]
    port = int(url.split("://", 1)[1].split("/", 1)[0].rsplit(":", 1)[1])
    token = url.split("token=", 1)[1]
    return ViewServer(process, url, port, token, list(mesh_args), log)


@pytest.fixture(scope="session")
def logs_dir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="tetray-browser-logs-") as d:
        yield Path(d)


@pytest.fixture(scope="session")
def default_server(cli, logs_dir) -> Iterator[ViewServer]:
    server = start_server(cli, [], logs_dir, "default")
    yield server
    server.stop()


@pytest.fixture(scope="session")
def blunt_fin_server(cli, logs_dir) -> Iterator[ViewServer]:
    server = start_server(cli, blunt_fin_args(), logs_dir, "blunt_fin")
    yield server
    server.stop()


_screenshots: Optional[Path] = None


@pytest.fixture(scope="session")
def screenshots() -> Path:
    """TETRAY_SCREENSHOTS, else a fresh temporary directory (kept; its path is printed at the end)."""
    global _screenshots
    given = os.environ.get("TETRAY_SCREENSHOTS")
    path = Path(given) if given else Path(tempfile.mkdtemp(prefix="tetray-screenshots-"))
    path.mkdir(parents=True, exist_ok=True)
    _screenshots = path
    return path


def pytest_terminal_summary(terminalreporter):
    if _screenshots is not None:
        names = sorted(p.name for p in _screenshots.glob("*.png"))
        terminalreporter.write_line(f"screenshots in {_screenshots}: {', '.join(names) or 'none'}")


@pytest.fixture(scope="session")
def browser() -> Iterator[webdriver.Chrome]:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not path.exists():
            pytest.fail(f"{path} is missing: apt-get install chromium chromium-driver")
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--force-device-scale-factor=1",
        # sRGB output and no colour management of the canvas: getImageData returns the PNG's bytes.
        "--force-color-profile=srgb",
        # Containers often have a 64 MB /dev/shm, too small for Chromium's renderer.
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    driver.set_script_timeout(FINAL_TIMEOUT_S + 10)
    driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": RECORDER})
    yield driver
    driver.quit()


class Page:
    """The viewer page in the browser, read through `window.tetrayViewer` and the recorder."""

    def __init__(self, driver: webdriver.Chrome, server: ViewServer):
        self.driver = driver
        self.server = server

    def open(self) -> dict:
        """Loads the page with its token and waits for the final frame of the first state."""
        self.driver.get(self.server.url)
        self.driver.get_log("browser")  # drop what earlier pages logged
        self.wait_for("window.tetrayViewer && window.tetrayViewer.meta() && window.tetrayViewer.seq() > 0", 60)
        return self.when_final()

    def js(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def wait_for(self, expression: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.js(f"return !!({expression});"):
                return
            time.sleep(0.05)
        raise AssertionError(f"timed out after {timeout} s waiting for {expression}")

    def when_final(self, timeout_s: float = FINAL_TIMEOUT_S) -> dict:
        """The header of the final frame of the last state sent, once it is on the canvas."""
        result = self.driver.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "window.tetrayViewer.whenFinal(arguments[0]).then((h) => done({ok: h}), (e) => done({error: String(e)}));",
            int(timeout_s * 1000),
        )
        assert "ok" in result, f"{result['error']}; errors: {self.errors()}"
        return result["ok"]

    def state(self) -> dict:
        return self.js("return window.tetrayViewer.state();")

    def last_frame(self) -> Optional[dict]:
        return self.js("return window.tetrayViewer.lastFrame();")

    def seq(self) -> int:
        return self.js("return window.tetrayViewer.seq();")

    def errors(self) -> List[str]:
        return self.js("return window.tetrayViewer.errors();")

    def record(self) -> dict:
        return self.js("return window.__tetrayRecord;")

    def session_id(self) -> str:
        hello = self.record()["hello"]
        assert hello and hello.get("session"), "the page's WebSocket got no hello with a session id"
        return hello["session"]

    def quality_text(self) -> str:
        return self.js("const q = document.querySelector('.tv-quality'); return q ? q.textContent : null;")

    def canvas_rgba(self) -> np.ndarray:
        """The image canvas's pixels as getImageData returns them: (height, width, 4) uint8."""
        got = self.js(
            """
            const c = document.getElementById('tetray-image');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let s = '';
            for (let i = 0; i < d.length; i += 0x8000) s += String.fromCharCode.apply(null, d.subarray(i, i + 0x8000));
            return {width: c.width, height: c.height, rgba: btoa(s)};
            """
        )
        data = np.frombuffer(base64.b64decode(got["rgba"]), dtype=np.uint8)
        return data.reshape(got["height"], got["width"], 4)

    def console_problems(self) -> List[str]:
        """Console errors and uncaught exceptions since the last call, but the missing favicon."""
        entries = self.driver.get_log("browser")
        return [e["message"] for e in entries if e["level"] == "SEVERE" and "favicon.ico" not in e["message"]]

    def screenshot(self, directory: Path, name: str) -> Path:
        path = directory / name
        assert self.driver.save_screenshot(str(path)), f"could not save {path}"
        return path


def render_state(cli: Path, server: ViewServer, state: dict, work: Path) -> np.ndarray:
    """`tetray render MESH --state FILE --size WxH -o out.png`, decoded to (height, width, 4) uint8."""
    state_file = work / "state.json"
    state_file.write_text(json.dumps(state, indent=1))
    width, height = state["size"]
    out = work / "render.png"
    subprocess.run(
        [str(cli), "render", *server.mesh_args, "--state", str(state_file), "--size", f"{width}x{height}", "-o", str(out), "-q"],
        check=True,
        capture_output=True,
        cwd=work,
    )
    with Image.open(out) as image:
        return np.asarray(image.convert("RGBA"))


def png_rgba(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGBA"))
