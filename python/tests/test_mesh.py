"""Meshes from NumPy: dtypes, layouts, validation, fields."""

from __future__ import annotations

import numpy as np
import pytest

import tetray
from conftest import mixed_cells, write_vtk

TET_POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
TET_CELLS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])


def reference_image(mesh: tetray.Mesh) -> np.ndarray:
    return tetray.render(mesh, "density", size=(40, 32)).rgba


@pytest.fixture(scope="module")
def reference(small):
    return small.points, small.cells, small.point_data["density"], reference_image(small)


@pytest.mark.parametrize("point_dtype", [np.float32, np.float64])
@pytest.mark.parametrize("cell_dtype", [np.int32, np.int64, np.uint32, np.uint64, np.int16, np.uint16])
@pytest.mark.parametrize("order", ["C", "F"])
def test_dtype_and_order_round_trip(reference, point_dtype, cell_dtype, order):
    points, cells, density, image = reference
    if cell_dtype in (np.int16, np.uint16) and cells.max() > np.iinfo(cell_dtype).max:
        pytest.skip("indices do not fit")
    p = np.asarray(points, dtype=point_dtype, order=order)
    c = np.asarray(cells, dtype=cell_dtype, order=order)
    mesh = tetray.Mesh(p, c, point_data={"density": density.astype(point_dtype)})
    assert mesh.points.dtype == np.float64 and mesh.cells.dtype == np.int64
    np.testing.assert_array_equal(mesh.points, points)
    np.testing.assert_array_equal(mesh.cells, cells)
    if point_dtype == np.float64:
        np.testing.assert_array_equal(reference_image(mesh), image)
    else:  # float32 density differs from the float64 one; the geometry is the same
        np.testing.assert_array_equal(mesh.point_data["density"], density.astype(np.float32))


def test_non_contiguous_views(reference):
    points, cells, density, image = reference
    # Every other row of a bigger array, columns reversed twice, a transposed copy: strides of all kinds.
    wide = np.zeros((2 * len(points), 5))
    wide[::2, 1:4] = points
    p = wide[::2, 1:4]
    assert not p.flags.c_contiguous and not p.flags.f_contiguous
    c = np.ascontiguousarray(cells[:, ::-1])[:, ::-1]
    assert not c.flags.c_contiguous
    d = np.repeat(density, 2)[::2]
    assert not d.flags.c_contiguous or d.strides[0] != 8
    mesh = tetray.Mesh(p, c, point_data={"density": d})
    np.testing.assert_array_equal(mesh.points, points)
    np.testing.assert_array_equal(mesh.cells, cells)
    np.testing.assert_array_equal(reference_image(mesh), image)
    big_endian = tetray.Mesh(points.astype(">f8"), cells.astype(">i4"), point_data={"density": density.astype(">f8")})
    np.testing.assert_array_equal(reference_image(big_endian), image)


def test_lists_and_integer_points():
    mesh = tetray.Mesh(TET_POINTS.astype(int).tolist(), TET_CELLS.tolist(), point_data={"t": [0, 1, 2, 3, 4]})
    np.testing.assert_array_equal(mesh.points, TET_POINTS)
    assert mesh.point_data["t"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert (mesh.n_points, mesh.n_cells, mesh.n_boundary_faces) == (5, 2, 6)
    assert mesh.bounds == ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    assert mesh.diagonal == pytest.approx(3 ** 0.5)


@pytest.mark.parametrize(
    "points, cells, message",
    [
        (np.zeros((5, 2)), TET_CELLS, r"points must have shape \(n, 3\), got \(5, 2\)"),
        (np.zeros(15), TET_CELLS, r"points must have shape \(n, 3\), got \(15,\)"),
        (TET_POINTS.astype(complex), TET_CELLS, "points must be a real"),
        (TET_POINTS, TET_CELLS[:, :3], r"cells must have shape \(m, 4\) \(tetrahedra\), got \(2, 3\)"),
        (TET_POINTS, TET_CELLS.ravel(), r"cells must have shape \(m, 4\)"),
        (TET_POINTS, TET_CELLS.astype(float), "cells must be an integer array of point indices, got dtype float64"),
        (TET_POINTS, np.empty((0, 4), dtype=int), "the mesh has no cells"),
        (TET_POINTS, [[0, 1, 2, 5]], "cell 0 refers to point 5, but there are only 5 points"),
        (TET_POINTS, [[0, 1, 2, 3], [0, 1, 2, -1]], "cell 1 refers to point -1, but point indices cannot be negative"),
        (TET_POINTS, np.array([[0, 1, 2, 2**40]]), f"cell 0 refers to point {2**40}, but there are only 5 points"),
        (TET_POINTS, np.array([[0, 1, 2, 2**63 + 5]], dtype=np.uint64), f"cell 0 refers to point {2**63 + 5}, but"),
        (TET_POINTS, [[0, 1, 1, 3]], r"cell 0 uses the same point twice: \[0, 1, 1, 3\]"),
        (np.where(np.arange(15).reshape(5, 3) == 7, np.nan, TET_POINTS), TET_CELLS, r"point 2 has a non-finite coordinate \[0.0, NaN, 0.0\]"),
        (np.where(np.arange(15).reshape(5, 3) == 0, np.inf, TET_POINTS), TET_CELLS, "point 0 has a non-finite coordinate"),
    ],
)
def test_invalid_meshes_are_rejected_with_the_engines_message(points, cells, message):
    with pytest.raises(ValueError, match=message):
        tetray.Mesh(points, cells)


def test_non_manifold_face():
    points = np.vstack([TET_POINTS, [[-1, -1, -1]]])
    with pytest.raises(ValueError, match=r"face \(1, 2, 3\) is shared by 3 cells \(0, 1, 2\); a face can be shared by at most two"):
        tetray.Mesh(points, [[0, 1, 2, 3], [1, 2, 3, 4], [1, 2, 3, 5]])


def test_fields_vectors_and_names():
    v = np.arange(15, dtype=np.float64).reshape(5, 3)
    mesh = tetray.Mesh(TET_POINTS, TET_CELLS, point_data={"v": v, "s": np.ones(5)}, cell_data={"v": [10, 20], "c": np.ones((2, 1))})
    assert mesh.fields == ["v", "v_x", "v_y", "v_z", "s", "v_cell", "c"]
    np.testing.assert_array_equal(mesh.field("v"), np.sqrt((v * v).sum(axis=1)))
    np.testing.assert_array_equal(mesh.field("v_y"), v[:, 1])
    assert mesh.association("v_cell") == "cell"
    assert list(mesh.cell_data) == ["v_cell", "c"]
    with pytest.raises(KeyError, match="no field named 'w'; the mesh has v, v_x, v_y, v_z, s, v_cell, c"):
        mesh.field("w")


@pytest.mark.parametrize(
    "point_data, cell_data, message",
    [
        ({"t": np.ones(4)}, None, "field 't' has 4 values, but the mesh has 5 points"),
        (None, {"c": np.ones(5)}, "field 'c' has 5 values, but the mesh has 2 cells"),
        ({"t": np.ones((5, 2))}, None, r"point_data\['t'\] must have shape \(k,\) or \(k, 3\)"),
        ({"t": np.array(["a"] * 5)}, None, r"point_data\['t'\] must be a real array"),
    ],
)
def test_bad_fields(point_data, cell_data, message):
    with pytest.raises(ValueError, match=message):
        tetray.Mesh(TET_POINTS, TET_CELLS, point_data=point_data, cell_data=cell_data)


def test_add_field_keeps_connectivity_and_renders(small):
    mesh = tetray.Mesh(small.points, small.cells, point_data={"density": small.point_data["density"]})
    before = tetray.render(mesh, size=24).rgba
    mesh.add_field("x", mesh.points[:, 0])
    mesh.add_field("id", np.arange(mesh.n_cells))
    assert mesh.fields == ["density", "x", "id"]
    assert mesh.association("id") == "cell"
    np.testing.assert_array_equal(tetray.render(mesh, size=24).rgba, before)  # density is still the default
    assert tetray.render(mesh, "id", size=24).stats["scalar"] == "id"
    mesh.add_field("x", -mesh.points[:, 0])  # replaces
    assert mesh.fields == ["density", "id", "x"]
    with pytest.raises(ValueError, match="field 'x' has 3 values, but the mesh has"):
        mesh.add_field("x", [1, 2, 3])
    with pytest.raises(ValueError, match="field 'y' has 3 values, but the mesh has 960 points"):
        mesh.add_field("y", [1, 2, 3], association="point")


def test_vtk_style_cells():
    types = np.full(2, 10, dtype=np.uint8)
    connectivity = TET_CELLS.ravel()
    for offsets in (np.array([0, 4, 8]), np.array([4, 8])):  # VTK 9 / PyVista, and VTU end offsets
        mesh = tetray.Mesh(TET_POINTS, (types, offsets, connectivity))
        np.testing.assert_array_equal(mesh.cells, TET_CELLS)
        mesh = tetray.Mesh(TET_POINTS, (offsets, connectivity), celltypes=types)
        np.testing.assert_array_equal(mesh.cells, TET_CELLS)
    for cells in ([4, 0, 1, 2, 3, 4, 1, 2, 3, 4], TET_CELLS):
        np.testing.assert_array_equal(tetray.Mesh(TET_POINTS, cells, celltypes=[10, 10]).cells, TET_CELLS)
    with pytest.raises(ValueError, match="cell 1 is a tetrahedron, which has 4 points, but it lists 3"):
        tetray.Mesh(TET_POINTS, (np.array([10, 10]), np.array([0, 4, 7]), np.arange(7) % 5))
    with pytest.raises(ValueError, match="3 offsets for 1 cells"):
        tetray.Mesh(TET_POINTS, (np.array([10]), np.array([0, 4, 8]), np.arange(8) % 5))


def mixed_forms(points, cells, types, point_data, cell_data):
    """The same mixed cells in each form Mesh takes them."""
    flat = np.concatenate([[len(c), *c] for c in cells])  # VTK's flat layout (PyVista's grid.cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    connectivity = np.concatenate(cells)
    fields = {"point_data": point_data, "cell_data": cell_data}
    yield tetray.Mesh(points, flat, celltypes=types, **fields)
    yield tetray.Mesh(points, flat.astype(np.int32).tolist(), celltypes=np.array(types, dtype=np.uint8), **fields)
    yield tetray.Mesh(points, (offsets, connectivity), celltypes=types, **fields)
    yield tetray.Mesh(points, (offsets[1:], connectivity), celltypes=types, **fields)  # VTU end offsets
    yield tetray.Mesh(points, (types, offsets, connectivity), **fields)


def test_mixed_cells_from_arrays_render_like_the_file(tmp_path):
    points, cells, types, point_data, cell_data = mixed_cells()
    assert {5, 10, 11, 12, 13, 14, 24} <= set(types)
    path = write_vtk(tmp_path / "mixed.vtk", points, cells, point_data, cell_data, celltypes=types)
    with pytest.warns(UserWarning):
        reference = tetray.read(path)
    read_warnings = set(reference.warnings)
    camera = tetray.Camera.orbit(reference, azimuth=40, elevation=30)
    scalars = ["density", "flow_y", "part"]
    ramp = tetray.TransferFunction.default()  # blind to the data, so that every field shows
    expected = [tetray.render(reference, s, camera=camera, transfer_function=ramp, size=(48, 40)).rgba for s in scalars]
    assert all(np.count_nonzero(e[..., 3]) > 500 for e in expected)
    with pytest.warns(UserWarning) as caught:
        meshes = list(mixed_forms(points, cells, types, point_data, cell_data))
    messages = {str(w.message) for w in caught}
    assert messages == read_warnings == {
        "skipped 1 triangle: only 3D cells are rendered",
        "3 quadratic tetrahedra rendered through their corner nodes",
        "1 collapsed cells (listing a point twice) split without their 4 flat tetrahedra",
    }, messages
    assert all(w.filename == __file__ for w in caught)  # attributed to the caller's line
    for mesh in meshes:
        assert mesh.fields == reference.fields == ["density", "flow", "flow_x", "flow_y", "flow_z", "part"]
        np.testing.assert_array_equal(mesh.points, reference.points)
        np.testing.assert_array_equal(mesh.cells, reference.cells)
        np.testing.assert_array_equal(mesh.cell_data["part"], reference.cell_data["part"])
        for s, image in zip(scalars, expected):
            rendered = tetray.render(mesh, s, camera=camera, transfer_function=ramp, size=(48, 40)).rgba
            np.testing.assert_array_equal(rendered, image)
    # Each cell's value is on each of its tetrahedra, and the split is conforming: the boundary is the
    # block's bottom (4 x 3 squares) and sides (2 x (4 x 3 + 3 x 3) squares), two triangles a square,
    # and the caps' four triangles per top square; a crack or an overlap would add faces.
    assert meshes[0].n_cells > len(cells)
    assert set(np.unique(meshes[0].cell_data["part"])) == {0.0, 1.0, 2.0, 3.0, 4.0}
    assert meshes[0].n_boundary_faces == 2 * (12 + 2 * (12 + 9)) + 4 * 12


def test_one_type_for_all_cells():
    # A 3x2x2 block of cells as hexahedra and as voxels: the same cells, so the same tetrahedra.
    nx, ny, nz = 4, 3, 3
    points = np.array([[i, j, k] for k in range(nz) for j in range(ny) for i in range(nx)], dtype=np.float64)
    first = np.array([i + nx * (j + ny * k) for k in range(nz - 1) for j in range(ny - 1) for i in range(nx - 1)])
    hexahedra = first[:, None] + np.array([0, 1, 1 + nx, nx, nx * ny, 1 + nx * ny, 1 + nx + nx * ny, nx + nx * ny])
    voxels = hexahedra[:, [0, 1, 3, 2, 4, 5, 7, 6]]
    density = {"density": points[:, 0] + points[:, 2]}
    a = tetray.Mesh(points, hexahedra, celltypes=12, point_data=density)
    b = tetray.Mesh(points, voxels, celltypes=np.full(len(voxels), 11), point_data=density)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert a.n_boundary_faces == 2 * (2 * (3 * 2 + 3 * 2 + 2 * 2))  # two triangles per boundary square
    np.testing.assert_array_equal(tetray.render(a, size=24).rgba, tetray.render(b, size=24).rgba)


CUBE = [[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)]
HEX = [0, 1, 3, 2, 4, 5, 7, 6]


@pytest.mark.parametrize(
    "cells, celltypes, message",
    [
        ([HEX], [99], "cell 0 has cell type 99, which is not a VTK cell type"),
        ([HEX, HEX], [12, 300], "cell 1 has cell type 300, which is not a VTK cell type"),
        ([HEX, HEX], [12, -1], "cell 1 has cell type -1, which is not a VTK cell type"),
        ([HEX, HEX[:6]], [12, 14], "cell 1 is a pyramid, which has 5 points, but it lists 6"),
        ([HEX, HEX[:6], HEX[:3] + [8]], [12, 13, 10], "cell 2 refers to point 8, but there are only 8 points"),
        ([HEX, [0, 1, 2, -3]], [12, 10], "cell 1 refers to point -3, but point indices cannot be negative"),
        ([HEX, [0, 1, 2, 2**40]], [12, 10], "cell 1 refers to point 1099511627776, but there are only 8 points"),
        ([HEX, [0, 1, 2, 0]], [12, 10], r"cell 1 \(tetrahedron\) uses the same point twice: \[0, 1, 2, 0\]"),
        ([HEX], [42], r"cell 0 is a polyhedron \(VTK type 42\): this cell type is not supported"),
        ([[0, 1, 2], [1, 2]], [5, 3], r"expected 3D cells \(tetrahedra, .*\), found only 1 line, 1 triangle"),
        ([HEX, [0, 1, 2]], [12], "cells has 13 entries, but its 1 cells take 9"),
        ([HEX], [12, 12], "cells ends after 1 cells, but celltypes has 2"),
        ([HEX[:4] + [4, 5, 7, 40]], [12], "cell 0 refers to point 40, but there are only 8 points"),
    ],
)
def test_bad_cells_name_the_cell(cells, celltypes, message):
    flat = [v for c in cells for v in (len(c), *c)]
    with pytest.raises(ValueError, match=message):
        tetray.Mesh(CUBE, flat, celltypes=celltypes)


def test_bad_cell_layouts():
    with pytest.raises(ValueError, match=r"cell 0 lists 9 points at cells\[0\], but only 8 entries follow"):
        tetray.Mesh(CUBE, [9, *HEX], celltypes=[12])
    with pytest.raises(ValueError, match="a single celltypes value needs cells as an .m, k. array"):
        tetray.Mesh(CUBE, [8, *HEX], celltypes=12)
    with pytest.raises(ValueError, match=r"cell 0 has an invalid offset range 0..9 \(8 connectivity entries\)"):
        tetray.Mesh(CUBE, ([0, 9], HEX), celltypes=[12])
    with pytest.raises(ValueError, match="offsets has 2 entries for 1 cells, so it must start at 0, not 1"):
        tetray.Mesh(CUBE, ([1, 8], HEX), celltypes=[12])
    with pytest.raises(ValueError, match="celltypes must be an integer array, got dtype <U3"):
        tetray.Mesh(CUBE, [HEX], celltypes=["hex"])
    with pytest.raises(ValueError, match="field 'part' has 2 values, but the mesh has 1 cells"):
        tetray.Mesh(CUBE, [HEX], celltypes=12, cell_data={"part": [1, 2]})
    with pytest.raises(ValueError, match="cells must have shape .m, 4. .tetrahedra., got .1, 8.; for other cells give their VTK types as celltypes="):
        tetray.Mesh(CUBE, [HEX])


def test_repr_and_default_dataset():
    mesh = tetray.Mesh.default_dataset(dims=(4, 4, 4))
    assert repr(mesh) == "<tetray.Mesh: default dataset, 64 points, 135 tetrahedra, fields: density (point), radius (point)>"
    assert mesh.name == "default dataset"
    with pytest.raises(ValueError, match="must be at least 2"):
        tetray.Mesh.default_dataset(dims=(1, 4, 4))


def test_renumbering_is_invisible(small):
    """Prep I renumbers points and cells for locality (as the CLI does); the mesh still shows the order it
    was given, fields added later are taken in that order, and the image is the one without renumbering."""
    rng = np.random.default_rng(7)
    point_perm = rng.permutation(small.n_points)  # new index of each old point: a random file order
    cell_perm = rng.permutation(small.n_cells)
    points = np.empty_like(small.points)
    points[point_perm] = small.points
    cells = point_perm[small.cells][np.argsort(cell_perm)]
    density = np.empty(small.n_points)
    density[point_perm] = small.point_data["density"]
    block = np.arange(small.n_cells, dtype=np.float64) % 7
    meshes = {
        reorder: tetray.Mesh(points, cells, point_data={"density": density}, cell_data={"block": block}, reorder=reorder)
        for reorder in (True, False)
    }
    assert meshes[True].reorder_s > 0 and meshes[False].reorder_s == 0
    for mesh in meshes.values():
        np.testing.assert_array_equal(mesh.points, points)
        np.testing.assert_array_equal(mesh.cells, cells)
        np.testing.assert_array_equal(mesh.point_data["density"], density)
        np.testing.assert_array_equal(mesh.cell_data["block"], block)
        mesh.add_field("x", points[:, 0])
        mesh.add_field("odd", (np.arange(small.n_cells) % 2).astype(float), "cell")
        np.testing.assert_array_equal(mesh.point_data["x"], points[:, 0])
        np.testing.assert_array_equal(mesh.cell_data["odd"], np.arange(small.n_cells) % 2)
    for field in ("density", "x", "block", "odd"):
        images = [tetray.render(meshes[r], field, size=(40, 32)).rgba for r in (True, False)]
        assert images[0].any()
        np.testing.assert_array_equal(images[0], images[1], err_msg=field)
    # And the same picture as the mesh in its original (spatial) order.
    np.testing.assert_array_equal(
        tetray.render(meshes[True], "density", size=(40, 32)).rgba, tetray.render(small, "density", size=(40, 32)).rgba
    )
