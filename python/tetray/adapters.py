"""meshio and PyVista in and out, without making either a dependency (each is imported when used).

Cells of every type the file readers take become tetrahedra by the readers' own conversion (see
:class:`tetray.Mesh`): tetrahedra as they are; hexahedra, voxels, wedges, pyramids and pentagonal and
hexagonal prisms split conformingly; quadratic, Lagrange and Bezier cells through their corners; cells of
lower dimension (vertices, lines, triangles, quads) skipped, with a warning. PyVista's structured grids
(``ImageData``, ``RectilinearGrid``, ``StructuredGrid``) are taken as hexahedra. Arrays become fields as
in the file readers: one component a field, three a vector (its magnitude under the name plus ``_x``,
``_y``, ``_z``), a name used twice gets ``_cell`` appended; other shapes and non-numeric arrays are
skipped with a warning.
"""

from __future__ import annotations

import warnings
from typing import Any, List, Optional, Tuple

import numpy as np

from ._mesh import Mesh

__all__ = ["from_meshio", "from_pyvista", "to_meshio", "to_pyvista"]

# meshio's cell block types -> VTK types: meshio's own table (meshio._vtk_common.meshio_to_vtk_type),
# copied because it is private.
_MESHIO_TO_VTK = {
    "empty": 0, "vertex": 1, "line": 3, "triangle": 5, "polygon": 7, "pixel": 8, "quad": 9, "tetra": 10,
    "hexahedron": 12, "wedge": 13, "pyramid": 14, "penta_prism": 15, "hexa_prism": 16, "line3": 21,
    "triangle6": 22, "quad8": 23, "tetra10": 24, "hexahedron20": 25, "wedge15": 26, "pyramid13": 27,
    "quad9": 28, "hexahedron27": 29, "quad6": 30, "wedge12": 31, "wedge18": 32, "hexahedron24": 33,
    "triangle7": 34, "line4": 35, "polyhedron": 42,
    "VTK_LAGRANGE_CURVE": 68, "VTK_LAGRANGE_TRIANGLE": 69, "VTK_LAGRANGE_QUADRILATERAL": 70,
    "VTK_LAGRANGE_TETRAHEDRON": 71, "VTK_LAGRANGE_HEXAHEDRON": 72, "VTK_LAGRANGE_WEDGE": 73,
    "VTK_LAGRANGE_PYRAMID": 74, "VTK_BEZIER_CURVE": 75, "VTK_BEZIER_TRIANGLE": 76,
    "VTK_BEZIER_QUADRILATERAL": 77, "VTK_BEZIER_TETRAHEDRON": 78, "VTK_BEZIER_HEXAHEDRON": 79,
    "VTK_BEZIER_WEDGE": 80, "VTK_BEZIER_PYRAMID": 81,
}
# Blocks meshio names by their node count: Gmsh's higher orders of the volume shapes (Lagrange cells
# for VTK, corners first: "tetra20", "pyramid14", "hexahedron64", "wedge40") and of lower-dimensional
# ones ("line5", "triangle10", "quad16", "polygon5", "polyhedron8").
_MESHIO_PREFIXES = (
    ("tetra", 71), ("hexahedron", 72), ("wedge", 73), ("pyramid", 74),
    ("polyhedron", 42), ("polygon", 7), ("triangle", 5), ("quad", 9), ("line", 3),
)
# meshio lists a linear wedge's corners in Gmsh's order, whose triangle 0-1-2 faces the other way from
# VTK's (meshio._vtk_common.meshio_to_vtk_order); its writers reorder them so.
_MESHIO_WEDGE_TO_VTK = [0, 2, 1, 3, 5, 4]


def _meshio_vtk_type(block_type: str, i: int, source: str) -> int:
    vtk_type = _MESHIO_TO_VTK.get(block_type)
    if vtk_type is not None:
        return vtk_type
    for prefix, prefix_type in _MESHIO_PREFIXES:
        if block_type.startswith(prefix) and block_type[len(prefix):].isdigit():
            return prefix_type
    raise ValueError(f"{source}meshio cell block {i} is '{block_type}', a cell type tetray does not know")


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
    """A :class:`tetray.Mesh` from a ``meshio.Mesh``: every cell block type the file readers take (see
    the module's notes on cells and arrays); cell data goes to every tetrahedron of its cell.

    >>> import meshio
    >>> cube = [[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    >>> m = meshio.Mesh(cube, [("hexahedron", [[0, 1, 3, 2, 4, 5, 7, 6]])], cell_data={"id": [[7.0]]})
    >>> tetray.from_meshio(m)
    <tetray.Mesh: 8 points, 6 tetrahedra, fields: id (cell)>
    """
    source = f"{name}: " if name else ""
    blocks = list(mesh.cells)
    types, counts, connectivity = [], [], []
    for i, block in enumerate(blocks):
        vtk_type = _meshio_vtk_type(block.type, i, source)
        if vtk_type == 42:  # meshio holds polyhedra as lists of faces; the conversion refuses them by name
            raise ValueError(
                f"{source}meshio cell block {i} is '{block.type}', polyhedra (VTK type 42): this cell type is not "
                "supported; tetrahedra, pyramids, wedges, hexahedra and prisms can be used"
            )
        data = np.asarray(block.data)
        if data.ndim != 2:
            raise ValueError(f"{source}meshio cell block {i} ('{block.type}') has data of shape {data.shape}, expected (m, k)")
        if block.type == "wedge" and data.shape[1] == 6:
            data = data[:, _MESHIO_WEDGE_TO_VTK]
        types.append(np.full(len(data), vtk_type, dtype=np.int64))
        counts.append(np.full(len(data), data.shape[1], dtype=np.int64))
        connectivity.append(data.reshape(-1))
    types_a = np.concatenate(types) if types else np.empty(0, dtype=np.int64)
    counts_a = np.concatenate(counts) if counts else np.empty(0, dtype=np.int64)
    offsets_a = np.concatenate([[0], np.cumsum(counts_a)]).astype(np.int64)
    connectivity_a = np.concatenate(connectivity) if connectivity else np.empty(0, dtype=np.int64)
    point_fields = _array_fields(mesh.point_data.items(), "point", source)
    cell_arrays = []
    for key, per_block in mesh.cell_data.items():
        per_block = list(per_block)
        if len(per_block) != len(blocks):
            warnings.warn(f"{source}cell array '{key}' has {len(per_block)} blocks for {len(blocks)} cell blocks; skipped", stacklevel=2)
            continue
        cell_arrays.append((key, np.concatenate([np.asarray(v) for v in per_block]) if per_block else np.empty(0)))
    cell_fields = _array_fields(cell_arrays, "cell", source)
    return Mesh._from_cells(
        mesh.points, types_a, offsets_a, connectivity_a, point_fields + cell_fields, name, reorder, stacklevel=2
    )


# PyVista's grids of hexahedra: VTK's hexahedron corners as (di, dj, dk) steps from a cell's first point.
_HEX_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
_VTK_HEXAHEDRON = 12


def _structured_hexahedra(dimensions) -> np.ndarray:
    """The (m, 8) hexahedra of a structured grid of ``dimensions`` points (x fastest, as VTK numbers
    points and cells), in VTK's cell order."""
    nx, ny, nz = (int(d) for d in dimensions)
    k, j, i = np.meshgrid(np.arange(nz - 1), np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    first = (i + nx * (j + ny * k)).reshape(-1, 1)
    steps = _HEX_CORNERS[:, 0] + nx * (_HEX_CORNERS[:, 1] + ny * _HEX_CORNERS[:, 2])
    return first + steps[None, :]


def from_pyvista(grid: Any, name: Optional[str] = None, reorder: bool = True) -> Mesh:
    """A :class:`tetray.Mesh` from a PyVista dataset: an ``UnstructuredGrid`` of any cell types the
    file readers take; ``ImageData``, ``RectilinearGrid`` and ``StructuredGrid`` as hexahedra (built
    directly, the same tetrahedra as their ``cast_to_unstructured_grid()`` gives); anything else with
    ``cast_to_unstructured_grid()`` through it. Point and cell data become fields.

    >>> import pyvista as pv
    >>> tetray.from_pyvista(pv.ImageData(dimensions=(3, 3, 3)))
    <tetray.Mesh: 27 points, 48 tetrahedra, fields: none>
    """
    source = f"{name}: " if name else ""
    dimensions = getattr(grid, "dimensions", None)
    structured = dimensions is not None and not hasattr(grid, "celltypes") and hasattr(grid, "points")
    if structured and all(int(d) > 1 for d in dimensions):
        hexahedra = _structured_hexahedra(dimensions)
        types = np.full(len(hexahedra), _VTK_HEXAHEDRON, dtype=np.int64)
        offsets = np.arange(len(hexahedra) + 1, dtype=np.int64) * 8
        cells = (types, offsets, hexahedra.ravel())
    else:  # unstructured, or a structured grid of fewer dimensions (its cells are quads or lines)
        if not hasattr(grid, "celltypes") and hasattr(grid, "cast_to_unstructured_grid"):
            grid = grid.cast_to_unstructured_grid()
        if not hasattr(grid, "celltypes"):
            raise ValueError(
                f"{source}expected a PyVista UnstructuredGrid, ImageData, RectilinearGrid or StructuredGrid "
                f"(or a dataset that casts to one), got {type(grid).__name__}"
            )
        offsets = grid.cell_offsets if hasattr(type(grid), "cell_offsets") else grid.offset  # renamed in PyVista 0.46
        cells = (grid.celltypes, offsets, grid.cell_connectivity)
    point_fields = _array_fields(((k, grid.point_data[k]) for k in grid.point_data.keys()), "point", source)
    cell_fields = _array_fields(((k, grid.cell_data[k]) for k in grid.cell_data.keys()), "cell", source)
    types, offsets, connectivity = (np.ascontiguousarray(a, dtype=np.int64).ravel() for a in cells)
    return Mesh._from_cells(
        np.asarray(grid.points), types, offsets, connectivity, point_fields + cell_fields, name, reorder, stacklevel=2
    )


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

