"""tetray.examples against a loopback HTTP server (http.server in a thread, never the internet): generated
files through a registry of their own ($TETRAY_DATA_REGISTRY), the shared datasets through the built-in
registry, a server that sends wrong bytes and one that drops the connection mid-body."""

from __future__ import annotations

import http.server
import json
import threading
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, Tuple

import numpy as np
import pytest

import tetray
import tetray.examples as examples
from conftest import SHARED_DATA, run_cli, write_vtk

pooch = pytest.importorskip("pooch", reason="tetray.examples downloads through pooch")


class Server:
    """Serves ``files`` (cache name -> bytes) on 127.0.0.1; ``mode`` "wrong" flips every byte, "drop"
    declares the whole length, sends a third and closes. Records the paths requested."""

    def __init__(self, files: Dict[str, bytes], mode: str = "ok"):
        self.files, self.mode, self.requests = files, mode, []  # type: ignore[var-annotated]
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                server.requests.append(self.path)
                body = server.files.get(self.path.lstrip("/"))
                if body is None:
                    self.send_error(404)
                    return
                sent = {"ok": body, "wrong": bytes(b ^ 1 for b in body), "drop": body[: len(body) // 3]}[server.mode]
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(sent)
                self.wfile.flush()
                self.close_connection = True

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


def files_under(root: Path) -> List[Path]:
    """Every file under ``root``, hidden ones too (a stray temporary download would be one)."""
    return sorted(p for p in root.rglob("*") if p.is_file())


@pytest.fixture
def cube(tmp_path, monkeypatch) -> Iterator[Tuple[Dict[str, bytes], Path, Callable[[str], Server]]]:
    """A generated dataset ``cube`` (5 tets, fields ``first`` and ``second``) in a registry of its own, a
    fresh cache, and a way to start a server for it (``TETRAY_DATA_URL`` points there)."""
    points = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    tets = np.array([[0, 1, 2, 4], [1, 2, 3, 7], [1, 4, 5, 7], [2, 4, 6, 7], [1, 2, 4, 7]])
    vtk = write_vtk(tmp_path / "cube.vtk", points, tets, point_data={"first": np.arange(8.0), "second": 7 - np.arange(8.0)})
    data = vtk.read_bytes()
    import hashlib

    registry = {
        "datasets": [{
            "name": "cube", "description": "five tets", "mesh": "cube/cube.vtk", "scalar": "second",
            "files": [{"name": "cube/cube.vtk", "url": "https://example.invalid/cube.vtk", "size": len(data),
                       "sha256": hashlib.sha256(data).hexdigest()}],
        }]
    }
    (tmp_path / "registry.json").write_text(json.dumps(registry))
    cache = tmp_path / "cache"
    monkeypatch.setenv("TETRAY_DATA_REGISTRY", str(tmp_path / "registry.json"))
    monkeypatch.setenv("TETRAY_DATA_DIR", str(cache))
    servers: List[Server] = []

    def start(mode: str = "ok") -> Server:
        server = Server({"cube/cube.vtk": data}, mode)
        servers.append(server)
        monkeypatch.setenv("TETRAY_DATA_URL", server.url)
        return server

    yield {"cube/cube.vtk": data}, cache, start
    for server in servers:
        server.close()


def test_the_registry_is_the_native_modules():
    names = examples.names()
    assert names[:3] == ["blunt_fin", "combustion_chamber", "lox_post"]
    assert json.loads(tetray._tetray.datasets())["datasets"][0]["name"] == "blunt_fin"
    fin = examples.dataset("blunt_fin")
    assert fin.mesh == "blunt_fin/bluntfinxyz.bin" and fin.q == "blunt_fin/bluntfinq.bin" and fin.scalar == "density"
    assert all("/pyvista/vtk-data/126ee906165a8b2f984f08259a4a2d32cf3b3409/Data/" in f.url for f in fin.files)
    # One loader per dataset, documented with its description.
    for name in names:
        loader = getattr(examples, f"load_{name}")
        assert examples.dataset(name).description in loader.__doc__ and f"load_{name}" in examples.__all__
    with pytest.raises(ValueError, match="no dataset named 'nasa'; the datasets are: blunt_fin, "):
        examples.dataset("nasa")


def test_the_cache_is_pooch_os_cache_unless_tetray_data_dir_says(tmp_path, monkeypatch):
    monkeypatch.delenv("TETRAY_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert examples.cache_dir() == pooch.os_cache("tetray") == tmp_path / "xdg" / "tetray"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert examples.cache_dir() == pooch.os_cache("tetray")
    monkeypatch.setenv("TETRAY_DATA_DIR", str(tmp_path / "mine"))
    assert examples.cache_dir() == tmp_path / "mine"


def test_a_dataset_is_downloaded_once_and_loads(cube):
    files, cache, start = cube
    server = start()
    local = examples.fetch("cube")
    assert local.mesh == cache / "cube" / "cube.vtk" and local.q is None and local.scalar == "second"
    assert local.mesh.read_bytes() == files["cube/cube.vtk"]
    assert files_under(cache) == [local.mesh]
    mesh = examples.load("cube")
    assert mesh.n_cells == 5 and mesh.fields == ["first", "second"]
    image = tetray.render(mesh, examples.dataset("cube").scalar, size=16)
    assert image.stats["scalar"] == "second" and image.stats["failed_rays"] == 0
    assert server.requests == ["/cube/cube.vtk"], "the second call used the cache"
    # A changed file in the cache is not used: it is downloaded again.
    local.mesh.write_bytes(b"x" * len(files["cube/cube.vtk"]))
    assert examples.load_cube().n_cells == 5
    assert len(server.requests) == 2


@pytest.mark.parametrize("mode", ["wrong", "drop"])
def test_a_failed_download_says_why_and_stores_nothing(cube, mode):
    _, cache, start = cube
    server = start(mode)
    with pytest.raises(examples.FetchError) as caught:
        examples.load("cube")
    message = str(caught.value)
    url = f"{server.url}/cube/cube.vtk"
    if mode == "wrong":
        assert message.startswith(f"cube: cube/cube.vtk downloaded from {url} is not the registered file: ")
        assert "does not match the known hash" in message
    else:
        assert message.startswith(f"cube: cannot download cube/cube.vtk from {url}: "), message
    assert isinstance(caught.value, OSError)
    assert files_under(cache) == [], "neither the file nor a temporary one is left"


def test_python_and_the_command_line_share_one_cache(cube, cli, tmp_path):
    _, cache, start = cube
    server = start()
    examples.fetch("cube")
    server.close()  # from here on only the cache can serve it
    import os

    r = run_cli(cli, ["info", "example:cube"], tmp_path, check=False)
    assert r.returncode == 0, r.stderr
    assert "tetrahedra      5" in r.stdout and str(cache / "cube" / "cube.vtk") in r.stdout
    assert os.environ["TETRAY_DATA_DIR"] == str(cache)


def test_the_papers_datasets_load_from_the_shared_files(tmp_path, monkeypatch):
    if not (SHARED_DATA / "blunt_fin" / "bluntfinxyz.bin").exists():
        pytest.skip(f"{SHARED_DATA} is absent (the shared datasets live beside the repository)")
    files = {str(p.relative_to(SHARED_DATA)): p.read_bytes() for p in SHARED_DATA.rglob("*") if p.is_file()}
    server = Server(files)
    try:
        monkeypatch.delenv("TETRAY_DATA_REGISTRY", raising=False)
        monkeypatch.setenv("TETRAY_DATA_URL", server.url)
        monkeypatch.setenv("TETRAY_DATA_DIR", str(tmp_path / "cache"))
        mesh = examples.load_blunt_fin()
        assert mesh.n_cells == 187395 and "density" in mesh.fields
        image = tetray.render(mesh, "density", size=32)
        assert image.stats["failed_rays"] == 0
        # Every registered file is the shared one (size and sha256 checked by pooch).
        for name in examples.names():
            examples.fetch(name)
        assert len(server.requests) == sum(len(d.files) for d in examples.datasets())
    finally:
        server.close()
