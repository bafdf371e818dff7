"""meshio and PyVista in and out, without making either a dependency (each is imported when used).

Cells, for now: tetrahedra are taken as they are, quadratic tetrahedra through their four corners, and
cells of lower dimension (vertices, lines, triangles, quads) are skipped with a warning; any other 3D
cell type (hexahedron, wedge, pyramid, ...) is a ValueError saying it is not supported yet (for PyVista
grids, ``grid.triangulate()`` splits them into tetrahedra first). Arrays become fields as in the file
readers: one component a field, three a vector (its magnitude under the name plus ``_x``, ``_y``, ``_z``),
a name used twice gets ``_cell`` appended; other shapes and non-numeric arrays are skipped with a warning.
"""

from __future__ import annotations

import warnings
from typing import Any, List, Optional, Tuple

import numpy as np

from ._mesh import VTK_QUADRATIC_TETRA, VTK_TETRA, Mesh, _split_vtk_cells

__all__ = ["from_meshio", "from_pyvista", "to_meshio", "to_pyvista"]

# meshio cell block types -> VTK types (meshio's own table is private).
_MESHIO_TO_VTK = {
    "vertex": 1, "line": 3, "triangle": 5, "polygon": 7, "quad": 9, "tetra": 10, "hexahedron": 12,
    "wedge": 13, "pyramid": 14, "penta_prism": 15, "hexa_prism": 16, "line3": 21, "triangle6": 22,
    "quad8": 23, "tetra10": 24, "hexahedron20": 25, "wedge15": 26, "pyramid13": 27, "quad9": 28,
    "hexahedron27": 29, "wedge18": 32, "hexahedron24": 33, "triangle7": 34, "line4": 35,
}
_LOWER_DIMENSIONAL = ("vertex", "line", "triangle", "quad", "polygon")


def _array_fields(data, association: str, source: str) -> List[Tuple[str, str, np.ndarray]]:
    fields = []
    for name, values in data:
        a = np.asarray(values)
        if a.dtype.kind not in "fiub":
            warnings.warn(f"{source}array '{name}' has dtype {a.dtype}; only numbers become fields", stacklevel=3)
            continue
        if a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        if not (a.ndim == 1 or (a.ndim == 2 and a.shape[1] == 3)):
            components = a.shape[1] if a.ndim == 2 else a.shape[1:]
            warnings.warn(
                f"{source}array '{name}' has {components} components; only scalars (1) and vectors (3) become fields",
                stacklevel=3,
            )
            continue
        if a.dtype not in (np.float64, np.float32) or not a.dtype.isnative:
            a = a.astype(np.float64)
        fields.append((str(name), association, a))
    return fields


def from_meshio(mesh: Any, name: Optional[str] = None, reorder: bool = True) -> Mesh:
    """A :class:`tetray.Mesh` from a ``meshio.Mesh`` (see the module's notes on cells and arrays).

    >>> import meshio  # doctest: +SKIP
    >>> m = meshio.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [("tetra", [[0, 1, 2, 3]])],
    ...                 point_data={"t": [0.0, 1.0, 2.0, 3.0]})  # doctest: +SKIP
    >>> tetray.from_meshio(m)  # doctest: +SKIP
    <tetray.Mesh: 4 points, 1 tetrahedra, fields: t (point)>
    """
    source = f"{name}: " if name else ""
    blocks = list(mesh.cells)
    types, counts, connectivity = [], [], []
    for i, block in enumerate(blocks):
        vtk_type = _MESHIO_TO_VTK.get(block.type)
        if vtk_type is None:
            if not block.type.startswith(_LOWER_DIMENSIONAL):
                raise ValueError(
                    f"{source}meshio cell block {i} is '{block.type}': this cell type is not supported yet; "
                    "only tetrahedra ('tetra', 'tetra10') can be used for now"
                )
            vtk_type = 7  # some polygon-like cell: skipped
        n = len(block.data)
        types.append(np.full(n, vtk_type, dtype=np.int64))
        if vtk_type in (VTK_TETRA, VTK_QUADRATIC_TETRA):
            data = np.asarray(block.data)
            counts.append(np.full(n, data.shape[1] if data.ndim == 2 else 0, dtype=np.int64))
            connectivity.append(data.reshape(-1))
        else:  # skipped: its points do not matter
            counts.append(np.zeros(n, dtype=np.int64))
    types_a = np.concatenate(types) if types else np.empty(0, dtype=np.int64)
    counts_a = np.concatenate(counts) if counts else np.empty(0, dtype=np.int64)
    offsets_a = np.concatenate([[0], np.cumsum(counts_a)]).astype(np.int64)
    connectivity_a = np.concatenate(connectivity) if connectivity else np.empty(0, dtype=np.int64)
    tets, keep = _split_vtk_cells(types_a, offsets_a, connectivity_a, strict=False, source=source)
    point_fields = _array_fields(mesh.point_data.items(), "point", source)
    cell_arrays = []
    for key, per_block in mesh.cell_data.items():
        per_block = list(per_block)
        if len(per_block) != len(blocks):
            warnings.warn(f"{source}cell array '{key}' has {len(per_block)} blocks for {len(blocks)} cell blocks; skipped", stacklevel=2)
            continue
        values = np.concatenate([np.asarray(v) for v in per_block]) if per_block else np.empty(0)
        cell_arrays.append((key, values[keep] if len(values) == len(types_a) else values))
    cell_fields = _array_fields(cell_arrays, "cell", source)
    return Mesh._build(mesh.points, tets, point_fields + cell_fields, name, reorder)


def from_pyvista(grid: Any, name: Optional[str] = None, reorder: bool = True) -> Mesh:
    """A :class:`tetray.Mesh` from a PyVista dataset (an ``UnstructuredGrid``, or anything with
    ``cast_to_unstructured_grid()``); hexahedral grids need ``grid.triangulate()`` first, for now.

    >>> import pyvista as pv  # doctest: +SKIP
    >>> tetray.from_pyvista(pv.ImageData(dimensions=(3, 3, 3)).triangulate())  # doctest: +SKIP
    <tetray.Mesh: 27 points, 40 tetrahedra, fields: none>
    """
    source = f"{name}: " if name else ""
    if not hasattr(grid, "celltypes") and hasattr(grid, "cast_to_unstructured_grid"):
        grid = grid.cast_to_unstructured_grid()
    if not hasattr(grid, "celltypes"):
        raise ValueError(f"{source}expected a PyVista UnstructuredGrid (or a dataset that casts to one), got {type(grid).__name__}")
    offsets = grid.cell_offsets if hasattr(type(grid), "cell_offsets") else grid.offset  # renamed in PyVista 0.46
    tets, keep = _split_vtk_cells(grid.celltypes, offsets, grid.cell_connectivity, strict=False, source=source)
    point_fields = _array_fields(((k, grid.point_data[k]) for k in grid.point_data.keys()), "point", source)
    n_cells = len(grid.celltypes)
    cell_arrays = []
    for k in grid.cell_data.keys():
        values = np.asarray(grid.cell_data[k])
        cell_arrays.append((k, values[keep] if len(values) == n_cells else values))
    cell_fields = _array_fields(cell_arrays, "cell", source)
    return Mesh._build(np.asarray(grid.points), tets, point_fields + cell_fields, name, reorder)


def to_meshio(mesh: Mesh):
    """A ``meshio.Mesh``: one "tetra" block, every field as a point or cell array (float64)."""
    import meshio

    return meshio.Mesh(
        mesh.points,
        [("tetra", mesh.cells)],
        point_data=mesh.point_data,
        cell_data={k: [v] for k, v in mesh.cell_data.items()},
    )


def to_pyvista(mesh: Mesh):
    """A ``pyvista.UnstructuredGrid`` of tetrahedra with every field as a point or cell array."""
    import pyvista as pv

    grid = pv.UnstructuredGrid({pv.CellType.TETRA: mesh.cells}, mesh.points)
    for k, v in mesh.point_data.items():
        grid.point_data[k] = v
    for k, v in mesh.cell_data.items():
        grid.cell_data[k] = v
    return grid

