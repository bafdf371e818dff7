"""What a new user's meshes and machines do: flat cells pasted onto faces, renders too large for the
memory there is, Ctrl-C during reading and Prep I, and reader warnings in the statistics."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import tetray

# Two tets on the face (0, 1, 2), a flat one pasted onto it (point 5 lies in its plane), a real one (6).
POINTS = np.array(
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [0.25, 0.25, 0], [0.2, 0.2, 0.5]], dtype=float
)


def test_flat_cells_on_a_shared_face_are_dropped_with_a_warning():
    plain = tetray.Mesh(POINTS, [[0, 1, 2, 3], [0, 1, 2, 4]], point_data={"s": POINTS[:, 0]}, cell_data={"c": [1.0, 2.0]})
    with pytest.warns(UserWarning, match=r"dropped 1 zero-volume cell that shares a face with two other cells \(1\)"):
        flat = tetray.Mesh(
            POINTS, [[0, 1, 2, 3], [2, 1, 0, 5], [0, 1, 2, 4]], point_data={"s": POINTS[:, 0]}, cell_data={"c": [1.0, 9.0, 2.0]}
        )
    assert flat.n_cells == 2
    assert flat.cells.tolist() == plain.cells.tolist()
    assert flat.field("c").tolist() == [1.0, 2.0]
    for field in ("s", "c"):
        camera = tetray.Camera.orbit(plain)
        a = tetray.render(plain, field, camera=camera, size=32).rgba
        b = tetray.render(flat, field, camera=camera, size=32)
        assert np.abs(a - b.rgba).max() <= 1e-6
        assert any("dropped 1 zero-volume cell" in w for w in b.stats["warnings"])
    with pytest.raises(ValueError, match=r"face \(0, 1, 2\) is shared by 3 cells \(0, 1, 2\)"):
        tetray.Mesh(POINTS, [[0, 1, 2, 3], [0, 1, 2, 6], [0, 1, 2, 4]])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS as Linux applies it")
def test_a_render_too_large_for_the_memory_raises_memory_error_with_the_figures():
    # In a child, under a 1.5 GB address-space limit set once numpy and tetray are loaded.
    script = textwrap.dedent(
        """
        import resource, tetray
        mesh = tetray.Mesh.default_dataset(dims=(8, 7, 6))
        resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, resource.RLIM_INFINITY))
        try:
            tetray.render(mesh, size=16384)
        except MemoryError as e:
            print("MemoryError:", e)
        print(tetray.render(mesh, size=16).stats["failed_rays"])
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.splitlines()
    assert first.startswith("MemoryError: default dataset: a 16384x16384 frame needs "), first
    assert "float image 4.3 GB" in first and first.endswith(" GB available"), first
    assert second == "0"


def write_big_vtk(path, n=100):
    """A legacy VTK (ASCII) file of n³ unit hexahedra with the point field ``s``: at n = 100, 5 million
    tetrahedra, which take seconds to read and seconds more for Prep I."""
    m = n + 1
    k, j, i = np.meshgrid(np.arange(m), np.arange(m), np.arange(m), indexing="ij")
    points = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    base = (i[:-1, :-1, :-1] + m * (j[:-1, :-1, :-1] + m * k[:-1, :-1, :-1])).ravel()
    corners = [0, 1, 1 + m, m, m * m, 1 + m * m, 1 + m + m * m, m + m * m]
    hexes = np.stack([np.full_like(base, 8)] + [base + c for c in corners], axis=1)
    with open(path, "w") as f:
        f.write(f"# vtk DataFile Version 3.0\nbig\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {len(points)} float\n")
        np.savetxt(f, points, fmt="%d")
        f.write(f"CELLS {len(hexes)} {9 * len(hexes)}\n")
        np.savetxt(f, hexes, fmt="%d")
        f.write(f"CELL_TYPES {len(hexes)}\n" + "12\n" * len(hexes))
        f.write(f"POINT_DATA {len(points)}\nSCALARS s float 1\nLOOKUP_TABLE default\n")
        np.savetxt(f, np.arange(len(points)) % 997, fmt="%d")


@pytest.fixture(scope="module")
def big_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "big.vtk"
    # n = 120: 1.7 M hexahedra (10.4 M tets), so that reading takes long enough to interrupt in the middle.
    write_big_vtk(path, n=120)
    return path


def interrupt_after(seconds, call):
    """Runs ``call`` with a SIGINT sent after ``seconds``; returns how long after it KeyboardInterrupt came,
    or None when ``call`` ended before the signal (the machine's load varies; the caller tries sooner)."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are delivered to the main thread only")
    fired, done = [], []

    def handler(signum, frame):
        fired.append(time.perf_counter())
        if not done:  # a signal that comes after the call is ignored
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    stopped = None
    try:
        timer.start()
        try:
            call()
            done.append(True)
        except KeyboardInterrupt:
            stopped = time.perf_counter()
    finally:
        done.append(True)
        timer.cancel()
        timer.join()
        signal.signal(signal.SIGINT, previous)
    if stopped is None:
        return None
    assert fired, "KeyboardInterrupt without the signal"
    return stopped - fired[0]


def interrupt_promptly(at, call, what):
    """``interrupt_after``, tried sooner while the call ends before the signal; the delay it took."""
    while True:
        took = interrupt_after(at, call)
        if took is not None:
            return took
        assert at > 0.05, f"{what}: the call ends too soon to interrupt"
        at *= 0.6


def test_ctrl_c_during_reading_and_prep_one_raises_keyboard_interrupt_promptly(big_file):
    mesh = tetray.read(big_file)
    read, reorder, connectivity = mesh.read_s, mesh.reorder_s, mesh.connectivity_s
    assert read > 0.5 and connectivity > 0.5, (read, reorder, connectivity)
    for stage, at in [
        ("reading", 0.5 * read),
        ("renumbering", read + 0.5 * reorder),
        ("connectivity", read + reorder + 0.5 * connectivity),
    ]:
        took = interrupt_promptly(at, lambda: tetray.read(big_file), stage)
        assert took < 1.5, f"{stage}: took {took:.2f} s after SIGINT"
    # From arrays: Prep I alone.
    points, cells, values = mesh.points, mesh.cells, mesh.field("s")
    start = time.perf_counter()
    tetray.Mesh(points, cells, point_data={"s": values})
    whole = time.perf_counter() - start
    took = interrupt_promptly(0.6 * whole, lambda: tetray.Mesh(points, cells, point_data={"s": values}), "Mesh()")
    assert took < 1.5, f"Mesh(): took {took:.2f} s after SIGINT (the whole construction takes {whole:.2f} s)"


def test_reader_warnings_go_to_warnings_and_the_statistics(tmp_path):
    path = tmp_path / "w.vtk"
    pts = POINTS[:6]
    path.write_text(
        "# vtk DataFile Version 3.0\nw\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 6 double\n"
        + "".join(f"{x} {y} {z}\n" for x, y, z in pts)
        + "CELLS 4 19\n4 0 1 2 3\n4 2 1 0 5\n4 0 1 2 4\n3 0 1 3\nCELL_TYPES 4\n10\n10\n10\n5\n"
        + "POINT_DATA 6\nSCALARS s double 1\nLOOKUP_TABLE default\n0 1 2 nan 4 5\n"
    )
    expected = [
        "skipped 1 triangle: only 3D cells are rendered",
        "field 's' has 1 NaN values of 6 (point data), rendered transparent",
        "dropped 1 zero-volume cell that shares a face with two other cells (1): at most two cells can share a face",
    ]
    with pytest.warns(UserWarning) as caught:
        mesh = tetray.read(path)
    assert [str(w.message) for w in caught] == [f"{path}: {w}" for w in expected]
    assert mesh.warnings == expected
    assert tetray.render(mesh, size=8).stats["warnings"] == expected
    clean = tetray.Mesh.default_dataset(dims=(6, 5, 4))
    assert clean.warnings == [] and tetray.render(clean, size=8).stats["warnings"] == []
