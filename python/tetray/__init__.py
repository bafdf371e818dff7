"""tetray: exact, watertight ray casting of tetrahedral meshes, from Python.

A volume renderer for tetrahedral meshes (Bunyk, Kaufman & Silva 1997, made exact): the Rust engine
renders on all cores with the GIL released, and the same inputs give the ``tetray`` command line's image
bit for bit.

>>> import numpy as np, tetray
>>> mesh = tetray.Mesh.default_dataset(dims=(10, 8, 6))          # or tetray.read("mesh.vtu"), Mesh(points, cells)
>>> camera = tetray.Camera.orbit(mesh, azimuth=45, elevation=15)
>>> tf = tetray.TransferFunction.default()
>>> image = tetray.render(mesh, "density", camera, tf, size=(64, 48))
>>> image.rgba.shape                                             # premultiplied RGBA, float32
(48, 64, 4)
>>> image.stats["failed_rays"]
0

``image.save("out.png")`` writes a PNG (``.npy`` and ``.pfm`` keep the floats), and in a notebook the
image shows itself. meshio and PyVista meshes come in through :func:`from_meshio` and :func:`from_pyvista`
and go back through :meth:`Mesh.to_meshio` and :meth:`Mesh.to_pyvista`. In Jupyter, :func:`view` shows an
interactive, progressive view of a mesh (``pip install 'tetray[widget]'``). :mod:`tetray.examples` fetches
the seed paper's datasets and others by name: ``tetray.examples.load("blunt_fin")``. Time series open with
:func:`read_series` (steps read lazily), and :func:`animate` writes an orbit or a series as PNG frames, an
animated PNG, a GIF or an MP4 video.
"""

from __future__ import annotations

from . import _tetray, examples
from ._animate import Series, animate, read_series
from ._camera import Camera
from ._errors import Cancelled, FileNotFoundReadError, IsADirectoryReadError, PermissionReadError, ReadError
from ._mesh import Mesh, read
from ._render import DEFAULT_BACKGROUND, CancelToken, Image, render
from ._transfer import TransferFunction
from ._view import view
from .adapters import from_meshio, from_pyvista, to_meshio, to_pyvista

__version__: str = _tetray.__version__

for _cls in (FileNotFoundReadError, PermissionReadError, IsADirectoryReadError):
    _cls.__module__ = "tetray"
del _cls


def num_threads() -> int:
    """Worker threads a render uses: all cores, unless ``RAYON_NUM_THREADS`` was set before the first render."""
    return _tetray.num_threads()


__all__ = [
    "Camera",
    "DEFAULT_BACKGROUND",
    "CancelToken",
    "Cancelled",
    "FileNotFoundReadError",
    "Image",
    "IsADirectoryReadError",
    "Mesh",
    "PermissionReadError",
    "ReadError",
    "Series",
    "TransferFunction",
    "animate",
    "from_meshio",
    "from_pyvista",
    "num_threads",
    "read",
    "read_series",
    "render",
    "to_meshio",
    "to_pyvista",
    "view",
]
