"""meshio and PyVista in and out: the same mesh gives the same image whichever way it came in."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import tetray

meshio = pytest.importorskip("meshio", reason="meshio is not installed (pip install meshio)")


@pytest.fixture(scope="module")
def fields(small):
    points = small.points
    return {
        "density": small.field("density"),
        "velocity": np.column_stack([np.cos(points[:, 0]), points[:, 1], points[:, 2] ** 2]),
    }


@pytest.fixture(scope="module")
def vtu(small, fields, tmp_path_factory):
    path = tmp_path_factory.mktemp("adapters") / "small.vtu"
    cell_data = {"block": [np.arange(small.n_cells, dtype=np.float64) % 7]}
    meshio.write(path, meshio.Mesh(small.points, [("tetra", small.cells)], point_data=fields, cell_data=cell_data))
    return path


def images(mesh, scalars=("density", "velocity", "velocity_y", "block")):
    camera = tetray.Camera.orbit(mesh, azimuth=70, elevation=-25)
    return [tetray.render(mesh, s, camera=camera, size=(40, 36)).rgba for s in scalars]


def assert_same(a, b):
    for x, y in zip(images(a), images(b)):
        np.testing.assert_array_equal(x, y)


def test_meshio_matches_the_reader(vtu):
    reference = tetray.read(vtu)
    mesh = tetray.from_meshio(meshio.read(vtu))
    assert mesh.fields == reference.fields == ["density", "velocity", "velocity_x", "velocity_y", "velocity_z", "block"]
    np.testing.assert_array_equal(mesh.points, reference.points)
    np.testing.assert_array_equal(mesh.cells, reference.cells)
    assert_same(mesh, reference)


def test_pyvista_matches_the_reader(vtu):
    pv = pytest.importorskip("pyvista", reason="pyvista is not installed (pip install pyvista)")
    reference = tetray.read(vtu)
    mesh = tetray.from_pyvista(pv.read(vtu))
    assert mesh.fields == reference.fields
    assert_same(mesh, reference)
    # PyVista's own VTU writer (appended binary) and tetray's reader agree too.
    out = vtu.parent / "pyvista.vtu"
    pv.read(vtu).save(out)
    assert_same(tetray.read(out), reference)


def test_round_trips(small, vtu):
    mesh = tetray.read(vtu)
    back = tetray.from_meshio(mesh.to_meshio())
    assert back.fields == mesh.fields
    assert_same(back, mesh)
    pv = pytest.importorskip("pyvista")
    grid = mesh.to_pyvista()
    assert isinstance(grid, pv.UnstructuredGrid) and grid.n_cells == mesh.n_cells
    assert set(grid.point_data.keys()) == set(mesh.point_data) and list(grid.cell_data.keys()) == ["block"]
    assert_same(tetray.from_pyvista(grid), mesh)
    assert tetray.to_meshio(mesh).cells[0].type == "tetra"


def test_lower_dimensional_cells_are_skipped_and_cell_data_follows(small):
    tri = np.array([[0, 1, 2], [3, 4, 5]])
    cells = [("triangle", tri), ("tetra", small.cells)]
    block = np.arange(small.n_cells, dtype=float)
    m = meshio.Mesh(small.points, cells, point_data={"density": small.field("density")}, cell_data={"block": [np.array([-1.0, -2.0]), block]})
    with pytest.warns(UserWarning, match="skipped 2 triangle cell"):
        mesh = tetray.from_meshio(m)
    np.testing.assert_array_equal(mesh.field("block"), block)
    np.testing.assert_array_equal(mesh.cells, small.cells)


def test_other_cells_are_not_supported_yet(small):
    hexes = meshio.Mesh(np.random.rand(8, 3), [("hexahedron", np.arange(8)[None, :])])
    with pytest.raises(ValueError, match="cell 0 is a hexahedron \\(VTK type 12\\): this cell type is not supported yet"):
        tetray.from_meshio(hexes)
    pv = pytest.importorskip("pyvista")
    grid = pv.ImageData(dimensions=(3, 3, 3))
    with pytest.raises(ValueError, match="voxel .*not supported yet.*triangulate"):
        tetray.from_pyvista(grid)
    tets = tetray.from_pyvista(grid.triangulate())
    assert tets.n_cells > 0 and tets.n_points == 27
    with pytest.raises(ValueError, match="expected a PyVista UnstructuredGrid"):
        tetray.from_pyvista(object())


def test_odd_arrays_are_skipped_with_a_warning(small):
    m = meshio.Mesh(
        small.points,
        [("tetra", small.cells)],
        point_data={"density": small.field("density"), "tensor": np.zeros((small.n_points, 9)), "ids": np.arange(small.n_points)},
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = tetray.from_meshio(m)
    assert mesh.fields == ["density", "ids"]
    assert any("9 components" in str(w.message) for w in caught)


def test_unknown_formats_go_through_meshio(small, tmp_path, monkeypatch):
    path = tmp_path / "small.avs"  # AVS-UCD: a format meshio reads and tetray does not
    meshio.write(path, meshio.Mesh(small.points, [("tetra", small.cells)], point_data={"density": small.field("density")}))
    mesh = tetray.read(path)
    assert mesh.name == str(path) and mesh.n_cells == small.n_cells
    np.testing.assert_array_equal(tetray.render(mesh, size=24).rgba, tetray.render(small, size=24).rgba)
    monkeypatch.setitem(__import__("sys").modules, "meshio", None)  # as if meshio were not installed
    with pytest.raises(tetray.ReadError, match="unrecognised file format.*meshio, which is not installed"):
        tetray.read(path)
