"""Meshes: from NumPy arrays, from files, and back."""

from __future__ import annotations

import os
import warnings
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _errors, _tetray

ArrayLike = Any
PathLike = Union[str, "os.PathLike[str]"]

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
            "for other cells give their VTK types as celltypes="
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


def _as_indices(what: str, values: ArrayLike) -> np.ndarray:
    """A 1-D int64 array of ``values`` (any integer dtype), for the engine's cell conversion."""
    a = np.asarray(values)
    if a.size == 0 and a.dtype.kind == "f":  # [] from a list
        a = a.astype(np.int64)
    if a.dtype.kind not in "iu":
        raise ValueError(f"{what} must be an integer array, got dtype {a.dtype}")
    if a.dtype.kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
        raise ValueError(f"{what} holds {a.max()}, more than the 2^63 - 1 an index can be")
    return np.ascontiguousarray(a.ravel(), dtype=np.int64)


def _vtk_cells(cells, celltypes) -> Tuple[np.ndarray, Optional[np.ndarray], np.ndarray]:
    """``(types, offsets or None, connectivity)`` as ``_tetray.Mesh.from_cells`` takes them, from
    ``cells`` and ``celltypes`` in the forms :class:`Mesh` accepts (see there)."""
    if celltypes is None:  # (types, offsets, connectivity)
        types, offsets, connectivity = cells
        return _as_indices("types", types), _as_indices("offsets", offsets), _as_indices("connectivity", connectivity)
    if isinstance(cells, tuple):
        if len(cells) != 2:
            raise ValueError(f"with celltypes, cells as a tuple must be (offsets, connectivity), got {len(cells)} items")
        offsets, connectivity = _as_indices("offsets", cells[0]), _as_indices("connectivity", cells[1])
    else:
        a = np.asarray(cells)
        if a.ndim == 2:  # one cell per row, all of one size
            offsets = np.arange(a.shape[0] + 1, dtype=np.int64) * a.shape[1]
            connectivity = _as_indices("cells", a)
        elif a.ndim == 1:  # VTK's flat legacy layout [n, i0, .., n, ...]
            offsets, connectivity = None, _as_indices("cells", a)
        else:
            raise ValueError(f"with celltypes, cells must be 1-D (VTK's [n, i0, .., n, ...]) or (m, k), got shape {a.shape}")
    types = np.asarray(celltypes)
    if types.ndim == 0:
        if offsets is None or isinstance(cells, tuple):
            raise ValueError(
                "a single celltypes value needs cells as an (m, k) array; "
                "with VTK's flat layout or (offsets, connectivity) give one type per cell"
            )
        types = np.full(len(offsets) - 1, types)
    return _as_indices("celltypes", types), offsets, connectivity


def _warn(messages: List[str], source: str, stacklevel: int) -> None:
    """The conversion's warnings as Python warnings, each prefixed with ``source``."""
    for message in messages:
        warnings.warn(f"{source}{message}", stacklevel=stacklevel + 1)


class Mesh:
    """A tetrahedral mesh with named scalar fields, ready to render (its face connectivity is built once).

    ``points`` is an (n, 3) array of any real dtype and layout (C or Fortran order, strided views are
    fine), ``cells`` an (m, 4) integer array of point indices; both are copied once, straight into the
    engine's own arrays. ``point_data`` and ``cell_data`` map names to arrays of one value per point or
    cell; an (n, 3) array is a vector and becomes its magnitude under the name plus ``NAME_x``,
    ``NAME_y``, ``NAME_z``, as the file readers do (a name used twice gets ``_cell`` appended).

    Cells of any VTK type (hexahedra, wedges, pyramids, voxels, prisms, quadratic and Lagrange cells)
    are taken with their VTK type codes, as PyVista's ``UnstructuredGrid`` takes them, in one of these
    forms:

    * ``cells`` in VTK's flat layout ``[n, i0, .., i(n-1), n, ...]`` and ``celltypes`` one per cell
      (PyVista's ``grid.cells`` and ``grid.celltypes``);
    * ``cells=(offsets, connectivity)`` and ``celltypes``: cell ``i`` is
      ``connectivity[offsets[i]:offsets[i + 1]]``, ``offsets`` having one entry more than there are cells,
      from 0 (VTK 9, PyVista's ``cell_offsets``), or one entry per cell giving where each ends (VTU files);
    * ``cells`` an (m, k) array of cells of k nodes and ``celltypes`` one per cell or a single type;
    * ``cells=(types, offsets, connectivity)`` without ``celltypes``.

    They are split into tetrahedra by the conversion the file readers use (``tetray::cells``), so they
    render exactly like the same cells read from a file; a cell's ``cell_data`` value goes to each of its
    tetrahedra. Cells of dimension 0 to 2 are skipped, higher-order cells are taken through their
    corners, and collapsed cells (listing a point twice) lose their flat tetrahedra, each with a
    warning; polyhedra are refused.

    With ``reorder`` (the default, as on the command line) Prep I renumbers points and cells along a
    space-filling curve, which makes rendering much faster when the given order is not spatial; the
    mesh still shows its points, cells and fields in the order given, so nothing else changes.

    Invalid input raises :class:`ValueError` with the engine's message: wrong shapes, non-finite
    coordinates, indices out of range or negative, a point used twice in a tetrahedron, unknown cell
    types or wrong node counts (naming the cell), fields of the wrong length, a face shared by more than
    two cells.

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

    A hexahedron (VTK type 12) with a pyramid (14) on its top face, in VTK's flat layout:

    >>> cube = [[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)]  # point 0 at the origin, x fastest
    >>> cells = [8, 0, 1, 3, 2, 4, 5, 7, 6, 5, 4, 5, 7, 6, 8]
    >>> mixed = tetray.Mesh(cube + [[0.5, 0.5, 2]], cells, celltypes=[12, 14], cell_data={"part": [1, 2]})
    >>> mixed
    <tetray.Mesh: 9 points, 8 tetrahedra, fields: part (cell)>
    >>> mixed.cell_data["part"]
    array([1., 1., 1., 1., 1., 1., 2., 2.])
    >>> tetray.Mesh(cube, [[0, 1, 3, 2, 4, 5, 7]], celltypes=12)
    Traceback (most recent call last):
    ...
    ValueError: cell 0 is a hexahedron, which has 8 points, but it lists 7
    """

    __slots__ = ("_native",)

    def __init__(
        self,
        points: ArrayLike,
        cells: Union[ArrayLike, Tuple[ArrayLike, ...]],
        point_data: Optional[Mapping[str, ArrayLike]] = None,
        cell_data: Optional[Mapping[str, ArrayLike]] = None,
        reorder: bool = True,
        *,
        celltypes: Optional[ArrayLike] = None,
    ) -> None:
        fields = _fields(point_data, cell_data)
        if celltypes is None and not (isinstance(cells, tuple) and len(cells) == 3):
            self._native = _tetray.Mesh.from_arrays(_as_points(points), _as_tets(cells), fields, None, reorder)
            _warn_native(self._native)
            return
        native = Mesh._from_cells(points, *_vtk_cells(cells, celltypes), fields, None, reorder, stacklevel=2)
        self._native = native._native

    @classmethod
    def _from_cells(
        cls, points, types, offsets, connectivity, fields, name: Optional[str], reorder: bool, stacklevel: int
    ) -> "Mesh":
        """Cells of any VTK type through the engine's conversion; its warnings become Python warnings
        attributed ``stacklevel`` frames above the caller."""
        native, messages = _tetray.Mesh.from_cells(_as_points(points), types, offsets, connectivity, fields, name, reorder)
        _warn(messages, f"{name}: " if name else "", stacklevel + 1)
        return cls._wrap(native)

    @classmethod
    def _wrap(cls, native: "_tetray.Mesh") -> "Mesh":
        mesh = cls.__new__(cls)
        mesh._native = native
        _warn_native(native)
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


def _warn_native(native: "_tetray.Mesh") -> None:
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
        message = str(e)  # the conversion's errors name the mesh already
        raise _errors.ReadError(message if message.startswith(f"{path}: ") else f"{path}: {message}") from None
