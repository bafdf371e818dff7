"""Reading files: formats, errors as OSError subclasses with the CLI's messages."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import tetray
from conftest import shared, write_vtk


def test_read_vtk_file(small, tmp_path):
    path = write_vtk(tmp_path / "m.vtk", small.points, small.cells, {"density": small.field("density")})
    for p in (path, str(path)):
        mesh = tetray.read(p)
        assert mesh.name == str(path) and mesh.fields == ["density"]
        np.testing.assert_array_equal(mesh.points, small.points)
        assert mesh.read_s > 0 and mesh.connectivity_s > 0
    assert repr(mesh).startswith(f"<tetray.Mesh: {path}, 960 points, 3465 tetrahedra")


def test_missing_file_is_file_not_found(tmp_path):
    path = tmp_path / "none.vtk"
    with pytest.raises(FileNotFoundError) as e:
        tetray.read(path)
    assert isinstance(e.value, tetray.ReadError) and isinstance(e.value, OSError)
    assert e.value.errno == 2
    assert str(e.value) == f"{path}: cannot read the file: No such file or directory (os error 2)"


def test_missing_q_file(tmp_path):
    xyz = shared("blunt_fin", "bluntfinxyz.bin")
    with pytest.raises(FileNotFoundError, match="nope.q: cannot read the file"):
        tetray.read(xyz, q=tmp_path / "nope.q")


def test_directory_and_permission(tmp_path):
    with pytest.raises(IsADirectoryError) as e:
        tetray.read(tmp_path)
    assert isinstance(e.value, tetray.ReadError)
    if os.geteuid() != 0:  # root reads everything
        path = tmp_path / "secret.vtk"
        path.write_text("# vtk DataFile Version 3.0\n")
        path.chmod(0)
        with pytest.raises(PermissionError):
            tetray.read(path)


def test_parse_errors_are_read_errors_naming_the_place(tmp_path):
    path = tmp_path / "bad.vtk"
    path.write_text("# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n")
    with pytest.raises(tetray.ReadError, match=r"^.*bad.vtk: line 4: expected a volume dataset, found DATASET POLYDATA") as e:
        tetray.read(path)
    assert not isinstance(e.value, FileNotFoundError)
    binary = tmp_path / "bad.vtu"
    binary.write_bytes(b"<VTKFile type='UnstructuredGrid'>\x00\x01")
    with pytest.raises(tetray.ReadError, match="bad.vtu: "):
        tetray.read(binary)


def test_q_for_a_file_that_is_not_plot3d(small, tmp_path):
    path = write_vtk(tmp_path / "m.vtk", small.points, small.cells)
    with pytest.raises(tetray.ReadError, match="a solution \\(q\\) file was given, but this is not a PLOT3D grid"):
        tetray.read(path, q=path)


def test_a_q_file_alone(tmp_path):
    path = tmp_path / "sol.q"
    path.write_bytes(b"\x00" * 64)
    with pytest.raises(tetray.ReadError, match="this looks like a PLOT3D solution"):
        tetray.read(path)


def test_unknown_format_without_meshio(tmp_path, monkeypatch):
    path = tmp_path / "mesh.xyz123"
    path.write_text("hello\n")
    monkeypatch.setitem(__import__("sys").modules, "meshio", None)
    with pytest.raises(tetray.ReadError, match="unrecognised file format: .*meshio, which is not installed \\(pip install meshio\\)"):
        tetray.read(path)


def test_shared_datasets_read(tmp_path):
    spx = shared("spx")
    vtk = next(iter(sorted(Path(spx).glob("*.vtk"))), None)
    if vtk is None:
        pytest.skip("no .vtk file in shared/data/spx")
    mesh = tetray.read(vtk)
    assert mesh.n_cells == 12936
    assert tetray.render(mesh, size=32).stats["failed_rays"] == 0


