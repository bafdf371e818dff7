"""meshio and PyVista in and out: the same mesh gives the same image whichever way it came in."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest

import tetray
from conftest import mixed_cells

meshio = pytest.importorskip("meshio", reason="meshio is not installed (pip install meshio)")
try:
    import pyvista as pv
except ImportError:
    pv = None
needs_pyvista = pytest.mark.skipif(pv is None, reason="pyvista is not installed (pip install pyvista)")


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
    if pv is None:
        pytest.skip("pyvista is not installed (pip install pyvista)")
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
    if pv is None:
        pytest.skip("pyvista is not installed (pip install pyvista)")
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
    with pytest.warns(UserWarning, match="^skipped 2 triangles: only 3D cells are rendered$"):
        mesh = tetray.from_meshio(m)
    np.testing.assert_array_equal(mesh.field("block"), block)
    np.testing.assert_array_equal(mesh.cells, small.cells)


def render_all(mesh, size=(40, 36)):
    """Every field of the mesh rendered from one camera (the first field's range, its own for the rest)."""
    camera = tetray.Camera.orbit(mesh, azimuth=-35, elevation=25)
    # A transfer function blind to the data, so that every field shows (tetray's own is clear at the modes).
    ramp = tetray.TransferFunction.default()
    return {s: tetray.render(mesh, s, camera=camera, transfer_function=ramp, size=size).rgba for s in mesh.fields}


def assert_renders_equal(mesh, reference):
    assert mesh.fields == reference.fields
    np.testing.assert_array_equal(mesh.cells, reference.cells)
    a, b = render_all(mesh), render_all(reference)
    shown = {name: np.count_nonzero(image[..., 3]) for name, image in b.items() if np.ptp(reference.field(name)) > 0}
    assert shown and min(shown.values()) > 100, shown  # (a constant field maps to the transparent end)
    for name in b:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_meshio_mixed_blocks_match_the_reader(tmp_path):
    points, cells, types, point_data, cell_data = mixed_cells()
    names = {5: "triangle", 10: "tetra", 11: "hexahedron", 12: "hexahedron", 13: "wedge", 14: "pyramid", 24: "tetra10"}
    voxel_as_hex = [0, 1, 3, 2, 4, 5, 7, 6]  # meshio has no voxels
    blocks, part = [], []
    for t in sorted(set(types)):
        ids = [i for i, ti in enumerate(types) if ti == t]
        data = np.array([cells[i] for i in ids])
        if t == 11:
            data = data[:, voxel_as_hex]
        if t == 13:
            data = data[:, [0, 2, 1, 3, 5, 4]]  # meshio's wedges are Gmsh's (its writers turn them to VTK's)
        blocks.append((names[t], data))
        part.append(cell_data["part"][ids])
    m = meshio.Mesh(points, blocks, point_data=point_data, cell_data={"part": part})
    assert [b.type for b in m.cells] == ["triangle", "tetra", "hexahedron", "hexahedron", "wedge", "pyramid", "tetra10"]
    path = tmp_path / "mixed.vtu"
    meshio.write(path, m)
    with pytest.warns(UserWarning) as caught:
        mesh = tetray.from_meshio(m, name="mixed")
    assert {str(w.message) for w in caught} == {
        "mixed: skipped 1 triangle: only 3D cells are rendered",
        "mixed: 3 quadratic tetrahedra rendered through their corner nodes",
        "mixed: 1 collapsed cells (listing a point twice) split without their 4 flat tetrahedra",
    }
    assert mesh.name == "mixed"
    assert_renders_equal(mesh, tetray.read(path))


def test_meshio_higher_order_blocks_are_taken_through_their_corners():
    # Gmsh's names for Lagrange cells: a cubic tetrahedron (20 nodes) and a quadratic pyramid (14).
    rng = np.random.default_rng(3)
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [-1, 1, 0], [-1, 0, 0], [0, 0, -1]], dtype=float)
    points = np.vstack([corners, rng.uniform(0, 0.5, (30, 3))])
    tet, pyramid = [0, 1, 2, 3], [0, 2, 5, 6, 7]
    high = meshio.Mesh(points, [("tetra20", [tet + list(range(8, 24))]), ("pyramid14", [pyramid + list(range(24, 33))])])
    linear = meshio.Mesh(points, [("tetra", [tet]), ("pyramid", [pyramid])])
    with pytest.warns(UserWarning, match="^1 Lagrange tetrahedron, 1 Lagrange pyramid rendered through their corner nodes$"):
        mesh = tetray.from_meshio(high)
    np.testing.assert_array_equal(mesh.cells, tetray.from_meshio(linear).cells)
    assert mesh.n_cells == 3


def test_meshio_blocks_tetray_cannot_use_are_refused(small):
    m = meshio.Mesh(np.random.rand(8, 3), [("hexahedron", np.arange(8)[None, :])])
    m.cells.append(SimpleNamespace(type="quadrilateral9000", data=np.array([[0, 1, 2]])))  # meshio would refuse it
    with pytest.raises(ValueError, match="m.vtu: meshio cell block 1 is 'quadrilateral9000', a cell type tetray does not know"):
        tetray.from_meshio(m, name="m.vtu")
    faces = [[np.array([0, 1, 2, 3]), np.array([4, 5, 6, 7])]]
    polyhedra = meshio.Mesh(np.random.rand(8, 3), [("polyhedron8", faces)])
    with pytest.raises(ValueError, match=r"meshio cell block 0 is 'polyhedron8', polyhedra \(VTK type 42\): this cell type is not supported"):
        tetray.from_meshio(polyhedra)
    bad = meshio.Mesh(np.random.rand(8, 3), [("wedge", np.arange(8)[None, :6]), ("pyramid", [[0, 1, 2, 3, 9]])])
    with pytest.raises(ValueError, match="cell 1 refers to point 9, but there are only 8 points"):
        tetray.from_meshio(bad)


def hexbeam():
    """PyVista's hexbeam (40 hexahedra, shipped with PyVista), or a grid like it when it cannot be loaded."""
    from pyvista import examples

    try:
        return examples.load_hexbeam()
    except OSError:  # a PyVista that downloads its examples, and no network (requests' errors are OSErrors)
        grid = pv.ImageData(dimensions=(3, 3, 11), spacing=(0.5, 0.5, 0.5)).cast_to_structured_grid()
        grid = grid.cast_to_unstructured_grid()
        grid.point_data["displacement"] = grid.points * [0.0, 0.1, 0.01]
        grid.cell_data["cell_id"] = np.arange(grid.n_cells)
        return grid


@needs_pyvista
def test_hexbeam_matches_the_reader(tmp_path):
    grid = hexbeam()
    assert set(grid.celltypes) == {pv.CellType.HEXAHEDRON}
    mesh = tetray.from_pyvista(grid)
    assert mesh.n_cells >= 5 * grid.n_cells and mesh.n_points == grid.n_points
    for suffix in (".vtk", ".vtu"):
        grid.save(tmp_path / f"hexbeam{suffix}")
        assert_renders_equal(mesh, tetray.read(tmp_path / f"hexbeam{suffix}"))


def structured_grid(kind):
    image = pv.ImageData(dimensions=(5, 4, 3), spacing=(0.5, 1.0, 0.75), origin=(1.0, -2.0, 0.5))
    rectilinear = pv.RectilinearGrid(np.array([0.0, 0.5, 2.0, 2.25]), np.array([0.0, 1.0, 1.5]), np.array([-1.0, 0.0, 3.0, 3.5]))
    curvilinear = image.cast_to_structured_grid()
    curvilinear.points = curvilinear.points + 0.1 * np.sin(3 * curvilinear.points[:, [1, 2, 0]])
    grid = {"ImageData": image, "RectilinearGrid": rectilinear, "StructuredGrid": curvilinear}[kind]
    p = grid.points
    grid.point_data["wave"] = np.cos(p[:, 0]) * np.sin(p[:, 1] + p[:, 2])
    grid.cell_data["cell"] = np.arange(grid.n_cells, dtype=np.float64) % 3
    return grid


@needs_pyvista
@pytest.mark.parametrize("kind", ["ImageData", "RectilinearGrid", "StructuredGrid"])
def test_structured_grids_are_hexahedra(kind, tmp_path):
    grid = structured_grid(kind)
    mesh = tetray.from_pyvista(grid)
    cast = grid.cast_to_unstructured_grid()
    assert set(cast.celltypes) <= {pv.CellType.VOXEL, pv.CellType.HEXAHEDRON}
    cast.save(tmp_path / "cast.vtu")
    assert_renders_equal(mesh, tetray.read(tmp_path / "cast.vtu"))
    assert_renders_equal(mesh, tetray.from_pyvista(cast))
    # Conforming: two triangles per boundary square of the block.
    nx, ny, nz = (d - 1 for d in grid.dimensions)
    assert mesh.n_boundary_faces == 4 * (nx * ny + ny * nz + nz * nx)


@needs_pyvista
def test_what_pyvista_gives_that_is_not_a_volume():
    with pytest.raises(ValueError, match=r"expected 3D cells \(tetrahedra, .*\), found only 8 pixels"):
        tetray.from_pyvista(pv.ImageData(dimensions=(3, 5, 1)))
    with pytest.raises(ValueError, match=r"sphere: expected 3D cells .*, found only \d+ triangles"):
        tetray.from_pyvista(pv.Sphere(), name="sphere")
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
