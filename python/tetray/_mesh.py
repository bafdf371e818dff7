"""Meshes: from NumPy arrays, from files, and back."""

from __future__ import annotations

import os
import warnings
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _errors, _tetray

ArrayLike = Any
PathLike = Union[str, "os.PathLike[str]"]

VTK_TETRA = 10
VTK_QUADRATIC_TETRA = 24

# VTK's cell types: name and dimension (the readers' table, tetray_io::grid::cell_type_info).
VTK_CELL_TYPES: Dict[int, Tuple[str, int]] = {
    0: ("empty cell", 0), 1: ("vertex", 0), 2: ("poly-vertex", 0), 3: ("line", 1), 4: ("poly-line", 1),
    5: ("triangle", 2), 6: ("triangle strip", 2), 7: ("polygon", 2), 8: ("pixel", 2), 9: ("quad", 2),
    10: ("tetrahedron", 3), 11: ("voxel", 3), 12: ("hexahedron", 3), 13: ("wedge", 3), 14: ("pyramid", 3),
    15: ("pentagonal prism", 3), 16: ("hexagonal prism", 3), 21: ("quadratic edge", 1),
    22: ("quadratic triangle", 2), 23: ("quadratic quad", 2), 24: ("quadratic tetrahedron", 3),
    25: ("quadratic hexahedron", 3), 26: ("quadratic wedge", 3), 27: ("quadratic pyramid", 3),
    28: ("biquadratic quad", 2), 29: ("triquadratic hexahedron", 3), 30: ("quadratic-linear quad", 2),
    31: ("quadratic-linear wedge", 3), 32: ("biquadratic-quadratic wedge", 3),
    33: ("biquadratic-quadratic hexahedron", 3), 34: ("biquadratic triangle", 2), 35: ("cubic line", 1),
    36: ("quadratic polygon", 2), 37: ("triquadratic pyramid", 3), 41: ("convex point set", 3),
    42: ("polyhedron", 3), 51: ("parametric curve", 1), 52: ("parametric surface", 2),
    53: ("parametric tri-surface", 2), 54: ("parametric quad-surface", 2), 55: ("parametric tetrahedron", 3),
    56: ("parametric hexahedron", 3), 60: ("higher-order edge", 1), 61: ("higher-order triangle", 2),
    62: ("higher-order quad", 2), 63: ("higher-order polygon", 2), 64: ("higher-order tetrahedron", 3),
    65: ("higher-order wedge", 3), 66: ("higher-order pyramid", 3), 67: ("higher-order hexahedron", 3),
    68: ("Lagrange curve", 1), 69: ("Lagrange triangle", 2), 70: ("Lagrange quadrilateral", 2),
    71: ("Lagrange tetrahedron", 3), 72: ("Lagrange hexahedron", 3), 73: ("Lagrange wedge", 3),
    74: ("Lagrange pyramid", 3), 75: ("Bezier curve", 1), 76: ("Bezier triangle", 2),
    77: ("Bezier quadrilateral", 2), 78: ("Bezier tetrahedron", 3), 79: ("Bezier hexahedron", 3),
    80: ("Bezier wedge", 3), 81: ("Bezier pyramid", 3),
}


def _type_name(t: int) -> str:
    return VTK_CELL_TYPES.get(int(t), ("unknown cell type", -1))[0]


def _as_points(points: ArrayLike) -> np.ndarray:
    a = np.asarray(points)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"points must be a real (float) array of shape (n, 3), got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {a.shape}")
    if a.dtype not in (np.float64, np.float32) or not a.dtype.isnative:
        a = a.astype(np.float64)
    return a


def _as_tets(cells: ArrayLike) -> np.ndarray:
    a = np.asarray(cells)
    if a.size == 0 and a.dtype.kind == "f":  # [] or np.empty((0, 4))
        a = a.astype(np.int64)
    if a.dtype.kind not in "iu":
        raise ValueError(f"cells must be an integer array of point indices, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 4:
        raise ValueError(
            f"cells must have shape (m, 4) (tetrahedra), got {a.shape}; "
            "for VTK-style cells pass (types, offsets, connectivity)"
        )
    if a.dtype not in (np.int64, np.int32, np.uint32, np.uint64) or not a.dtype.isnative:
        a = a.astype(np.int64 if a.dtype.kind == "i" else np.uint64)
    return a


def _as_values(name: str, values: ArrayLike, where: str) -> np.ndarray:
    a = np.asarray(values)
    if a.dtype.kind not in "fiub":
        raise ValueError(f"{where}['{name}'] must be a real array, got dtype {a.dtype}")
    if not (a.ndim == 1 or (a.ndim == 2 and a.shape[1] in (1, 3))):
        raise ValueError(
            f"{where}['{name}'] must have shape (k,) or (k, 3) (a vector: magnitude plus _x, _y, _z), got {a.shape}"
        )
    if a.dtype not in (np.float64, np.float32) or not a.dtype.isnative:
        a = a.astype(np.float64)
    return a


def _fields(point_data: Optional[Mapping[str, ArrayLike]], cell_data: Optional[Mapping[str, ArrayLike]]):
    fields = []
    for association, data in (("point", point_data), ("cell", cell_data)):
        for name, values in (data or {}).items():
            fields.append((str(name), association, _as_values(str(name), values, f"{association}_data")))
    return fields


def _split_vtk_cells(types: ArrayLike, offsets: ArrayLike, connectivity: ArrayLike, strict: bool, source: str):
    """VTK-style cells -> ((m, 4) tets, indices of the cells kept).

    ``offsets`` has one entry more than there are cells, starting at 0 (VTK 9, PyVista's ``offset``), or
    one entry per cell giving where each cell ends (the VTU file convention). ``strict`` accepts
    tetrahedra only; otherwise quadratic tetrahedra are taken through their corners and cells of lower
    dimension are skipped with a warning, as the readers do.
    """
    types = np.asarray(types).astype(np.int64, copy=False).ravel()
    offsets = np.asarray(offsets).astype(np.int64, copy=False).ravel()
    connectivity = np.asarray(connectivity)
    if connectivity.dtype.kind not in "iu":
        raise ValueError(f"connectivity must be an integer array, got dtype {connectivity.dtype}")
    connectivity = connectivity.ravel()
    m = len(types)
    if len(offsets) == m + 1:
        if m and offsets[0] != 0:
            raise ValueError(f"offsets has {m + 1} entries for {m} cells, so it must start at 0, not {offsets[0]}")
        starts, ends = offsets[:-1], offsets[1:]
    elif len(offsets) == m:
        ends = offsets
        starts = np.concatenate([[0], offsets[:-1]]).astype(np.int64)
    else:
        raise ValueError(f"{len(offsets)} offsets for {m} cells (expected {m + 1}, or {m} end offsets)")
    bad = np.flatnonzero((starts > ends) | (ends > len(connectivity)) | (starts < 0))
    if len(bad):
        i = int(bad[0])
        raise ValueError(f"cell {i} has an invalid offset range {starts[i]}..{ends[i]} ({len(connectivity)} connectivity entries)")
    counts = ends - starts
    if strict:
        other = np.flatnonzero(types != VTK_TETRA)
        if len(other):
            i, t = int(other[0]), int(types[other[0]])
            raise ValueError(
                f"cell {i} is a {_type_name(t)} (VTK type {t}): this cell type is not supported yet; "
                "only tetrahedra (VTK type 10) are supported for now"
            )
        keep = np.arange(m)
    else:
        dims = np.array([VTK_CELL_TYPES.get(int(t), ("", -1))[1] for t in np.unique(types)]) if m else np.array([])
        dim_of = dict(zip(np.unique(types).tolist(), dims.tolist())) if m else {}
        unknown = [t for t, d in dim_of.items() if d < 0]
        if unknown:
            i = int(np.flatnonzero(types == unknown[0])[0])
            raise ValueError(f"{source}cell {i} has cell type {unknown[0]}, which is not a VTK cell type")
        volumes = [t for t, d in dim_of.items() if d == 3 and t not in (VTK_TETRA, VTK_QUADRATIC_TETRA)]
        if volumes:
            i = int(np.flatnonzero(np.isin(types, volumes))[0])
            t = int(types[i])
            raise ValueError(
                f"{source}cell {i} is a {_type_name(t)} (VTK type {t}): this cell type is not supported yet; "
                "only tetrahedra (10) and quadratic tetrahedra (24) can be used for now"
                + ("" if t not in (11, 12) else " (PyVista's triangulate() splits such cells into tetrahedra)")
            )
        keep = np.flatnonzero((types == VTK_TETRA) | (types == VTK_QUADRATIC_TETRA))
        skipped = {t: int(np.count_nonzero(types == t)) for t, d in dim_of.items() if d < 3}
        if skipped:
            summary = ", ".join(f"{n} {_type_name(t)}" for t, n in sorted(skipped.items()))
            warnings.warn(f"{source}skipped {summary} cell(s): only 3D cells are rendered", stacklevel=3)
        quadratic = int(np.count_nonzero(types == VTK_QUADRATIC_TETRA))
        if quadratic:
            warnings.warn(f"{source}{quadratic} quadratic tetrahedra rendered through their corner nodes", stacklevel=3)
    needed = np.where(types[keep] == VTK_QUADRATIC_TETRA, 10, 4)
    wrong = np.flatnonzero(counts[keep] != needed)
    if len(wrong):
        i = int(keep[wrong[0]])
        raise ValueError(
            f"cell {i} is a {_type_name(int(types[i]))}, which has {int(needed[wrong[0]])} points, "
            f"but it lists {int(counts[i])}"
        )
    if len(keep) == 0:
        return np.empty((0, 4), dtype=np.int64), keep
    index = starts[keep][:, None] + np.arange(4)[None, :]
    return connectivity[index], keep


class Mesh:
    """A tetrahedral mesh with named scalar fields, ready to render (its face connectivity is built once).

    ``points`` is an (n, 3) array of any real dtype and layout (C or Fortran order, strided views are
    fine), ``cells`` an (m, 4) integer array of point indices; both are copied once, straight into the
    engine's own arrays. ``cells`` may also be VTK-style ``(types, offsets, connectivity)``, with only
    tetrahedra (VTK type 10) accepted for now. ``point_data`` and ``cell_data`` map names to arrays of one
    value per point or cell; an (n, 3) array is a vector and becomes its magnitude under the name plus
    ``NAME_x``, ``NAME_y``, ``NAME_z``, as the file readers do (a name used twice gets ``_cell`` appended).

    With ``reorder`` (the default, as on the command line) Prep I renumbers points and cells along a
    space-filling curve, which makes rendering much faster when the given order is not spatial; the
    mesh still shows its points, cells and fields in the order given, so nothing else changes.

    Invalid input raises :class:`ValueError` with the engine's message: wrong shapes, non-finite
    coordinates, indices out of range or negative, a point used twice in a cell, fields of the wrong
    length, a face shared by more than two cells.

    >>> import numpy as np, tetray
    >>> points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float32)
    >>> cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    >>> mesh = tetray.Mesh(points, cells, point_data={"t": np.arange(5.0)}, cell_data={"id": [0, 1]})
    >>> mesh
    <tetray.Mesh: 5 points, 2 tetrahedra, fields: t (point), id (cell)>
    >>> mesh.point_data["t"]
    array([0., 1., 2., 3., 4.])
    >>> tetray.Mesh(points, [[0, 1, 2, 7]])
    Traceback (most recent call last):
    ...
    ValueError: cell 0 refers to point 7, but there are only 5 points
    """

    __slots__ = ("_native",)

    def __init__(
        self,
        points: ArrayLike,
        cells: Union[ArrayLike, Tuple[ArrayLike, ArrayLike, ArrayLike]],
        point_data: Optional[Mapping[str, ArrayLike]] = None,
        cell_data: Optional[Mapping[str, ArrayLike]] = None,
        reorder: bool = True,
    ) -> None:
        pts = _as_points(points)
        if isinstance(cells, tuple) and len(cells) == 3:
            tets, _ = _split_vtk_cells(*cells, strict=True, source="")
        else:
            tets = cells
        self._native = _tetray.Mesh.from_arrays(pts, _as_tets(tets), _fields(point_data, cell_data), None, reorder)
        _warn(self._native)

    @classmethod
    def _wrap(cls, native: "_tetray.Mesh") -> "Mesh":
        mesh = cls.__new__(cls)
        mesh._native = native
        _warn(native)
        return mesh

    @property
    def warnings(self) -> List[str]:
        """What reading and Prep I warned of (skipped or corner-only cells, NaN values, zero-volume cells
        dropped from faces they over-shared), one message each; also given to :func:`warnings.warn` when
        the mesh is made, and in every rendered image's ``stats["warnings"]``."""
        return self._native.warnings

    @classmethod
    def _build(cls, points, tets, fields, name: Optional[str], reorder: bool = True) -> "Mesh":
        return cls._wrap(_tetray.Mesh.from_arrays(_as_points(points), _as_tets(tets), fields, name, reorder))

    @property
    def name(self) -> Optional[str]:
        """What error messages call the mesh: the file it was read from (as the CLI does), or None."""
        return self._native.name

    @property
    def n_points(self) -> int:
        return self._native.n_points

    @property
    def n_cells(self) -> int:
        """Number of tetrahedra."""
        return self._native.n_cells

    @property
    def n_boundary_faces(self) -> int:
        return self._native.n_boundary_faces

    @property
    def points(self) -> np.ndarray:
        """The points, a new (n, 3) float64 array."""
        return self._native.points()

    @property
    def cells(self) -> np.ndarray:
        """The tetrahedra, a new (m, 4) int64 array of point indices."""
        return self._native.cells()

    @property
    def fields(self) -> List[str]:
        """Field names in order (the first is rendered by default, or ``density`` when there is one)."""
        return self._native.field_names()

    def field(self, name: str) -> np.ndarray:
        """The values of field ``name`` (a new float64 array); KeyError naming the fields there are."""
        return self._native.field(name)[1]

    def association(self, name: str) -> str:
        """``"point"`` or ``"cell"``: where field ``name`` lives."""
        return self._native.field(name)[0]

    def _data(self, association: str) -> Dict[str, np.ndarray]:
        out = {}
        for name in self.fields:
            where, values = self._native.field(name)
            if where == association:
                out[name] = values
        return out

    @property
    def point_data(self) -> Dict[str, np.ndarray]:
        """Point fields, name -> new float64 array (changing the dict does not change the mesh; see add_field)."""
        return self._data("point")

    @property
    def cell_data(self) -> Dict[str, np.ndarray]:
        """Cell fields, name -> new float64 array."""
        return self._data("cell")

    def add_field(self, name: str, values: ArrayLike, association: Optional[str] = None) -> None:
        """Adds or replaces a field; ``association`` ("point" or "cell") defaults to whichever count matches.

        An (n, 3) array adds a vector: ``name`` its magnitude, ``name_x``, ``name_y``, ``name_z``.

        >>> mesh = tetray.Mesh.default_dataset(dims=(4, 4, 4))
        >>> mesh.add_field("x", mesh.points[:, 0])
        >>> mesh.fields
        ['density', 'radius', 'x']
        """
        a = _as_values(name, values, "values")
        if association is None:
            n = len(a)
            if n == self.n_points and n != self.n_cells:
                association = "point"
            elif n == self.n_cells and n != self.n_points:
                association = "cell"
            elif n == self.n_points:
                raise ValueError(f"field '{name}' has {n} values, as many as points and cells: give association")
            else:
                raise ValueError(
                    f"field '{name}' has {n} values, but the mesh has {self.n_points} points and {self.n_cells} cells"
                )
        self._native.add_field(name, association, a)

    @property
    def bounds(self) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]:
        """``((xmin, ymin, zmin), (xmax, ymax, zmax))`` of the points the cells use."""
        lo, hi = self._native.bounds()
        return tuple(lo), tuple(hi)  # type: ignore[return-value]

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal; the default opacity unit distance is 1/100 of it."""
        return self._native.diagonal()

    @property
    def read_s(self) -> float:
        """Seconds the file took to read (0 for meshes from arrays)."""
        return self._native.read_s

    @property
    def reorder_s(self) -> float:
        """Seconds Prep I spent renumbering points and cells for locality (0 with ``reorder=False``)."""
        return self._native.reorder_s

    @property
    def connectivity_s(self) -> float:
        """Seconds the face connectivity (Prep I) took to build."""
        return self._native.connectivity_s

    @classmethod
    def default_dataset(cls, dims: Optional[Tuple[int, int, int]] = None, reorder: bool = True) -> "Mesh":
        """The CLI's built-in dataset (``tetray render`` without a mesh), about 200 000 tetrahedra with
        fields ``density`` and ``radius``; ``dims`` (points per direction) makes another size of it.

        >>> tetray.Mesh.default_dataset(dims=(6, 5, 4)).n_cells
        300
        """
        return cls._wrap(_tetray.Mesh.default_dataset(None if dims is None else tuple(int(d) for d in dims), reorder))

    def to_meshio(self):
        """A ``meshio.Mesh`` with one "tetra" block and the fields (needs meshio)."""
        from .adapters import to_meshio

        return to_meshio(self)

    def to_pyvista(self):
        """A ``pyvista.UnstructuredGrid`` of tetrahedra with the fields (needs pyvista)."""
        from .adapters import to_pyvista

        return to_pyvista(self)

    def __repr__(self) -> str:
        fields = ", ".join(f"{n} ({self.association(n)})" for n in self.fields) or "none"
        name = f" {self.name}," if self.name else ""
        return f"<tetray.Mesh:{name} {self.n_points} points, {self.n_cells} tetrahedra, fields: {fields}>"


def _warn(native: "_tetray.Mesh") -> None:
    """Passes the native mesh's warnings to :func:`warnings.warn` (``FILE: message`` for a file)."""
    prefix = f"{native.name}: " if native.name else ""
    for message in native.warnings:
        warnings.warn(prefix + message, stacklevel=4)


def read(path: PathLike, q: Optional[PathLike] = None, reorder: bool = True) -> Mesh:
    """Reads a mesh file: legacy VTK (``.vtk``), VTU (``.vtu``), the ``.off`` tetra format, or a PLOT3D grid
    with its solution ``q`` (fields ``density``, ``momentum_x|y|z``, ``energy``, ``velocity_magnitude``,
    ``pressure``). Formats tetray does not know are read through meshio when it is installed.
    ``reorder`` is :class:`Mesh`'s.

    Errors are :class:`ReadError` (an :class:`OSError`) with the command line's message; a missing file
    raises one that is also a :class:`FileNotFoundError`.

    >>> try:
    ...     tetray.read("no/such/file.vtk")
    ... except FileNotFoundError as e:
    ...     print(e)
    no/such/file.vtk: cannot read the file: No such file or directory (os error 2)
    """
    path = os.fspath(path)
    q = None if q is None else os.fspath(q)
    try:
        return Mesh._wrap(_tetray.read_mesh(path, q, reorder))
    except _errors.ReadError as e:
        if getattr(e, "unrecognised", False):
            error = e
        else:
            raise _errors.specialise(e) from None
    return _read_with_meshio(path, str(error), reorder)


def _read_with_meshio(path: str, message: str, reorder: bool) -> Mesh:
    try:
        import meshio
    except ImportError:
        raise _errors.ReadError(f"{message}; other formats are read through meshio, which is not installed (pip install meshio)") from None
    try:
        m = meshio.read(path)
    except Exception as e:  # meshio raises many kinds of errors
        raise _errors.ReadError(f"{path}: neither tetray nor meshio can read it: {e}") from e
    from .adapters import from_meshio

    try:
        return from_meshio(m, name=path, reorder=reorder)
    except ValueError as e:
        raise _errors.ReadError(f"{path}: {e}") from None
