"""What a new user's meshes and machines do: flat cells pasted onto faces, renders too large for the
memory there is, Ctrl-C during reading and Prep I, and reader warnings in the statistics."""

from __future__ import annotations

import subprocess
import sys
import textwrap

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
