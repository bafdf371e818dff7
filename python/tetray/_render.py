"""Rendering: one frame of a mesh to a float image."""

from __future__ import annotations

import numbers
import os
import sys
import warnings
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tetray
from ._camera import Camera
from ._mesh import Mesh
from ._transfer import TransferFunction

Background = Union[None, str, Sequence[float]]
ProgressCallback = Callable[[int, int], Any]

CancelToken = _tetray.CancelToken
CancelToken.__module__ = "tetray"


#: The command line's default background (``tetray::defaults::BACKGROUND``): a dark slate.
DEFAULT_BACKGROUND = (0.12, 0.12, 0.15)


class Image:
    """A rendered frame: premultiplied RGBA floats plus the frame's statistics.

    ``rgba`` is a (height, width, 4) float32 array (colour premultiplied by opacity, as the integrator left
    it); ``stats`` the figures of the CLI's ``--stats-json`` (``prep2_s``, ``ray_casting_s``,
    ``active_pixels``, ``cell_steps``, ``tie_rays``, ``exact_rays``, ``planar_rays``, ``failed_rays``, ...).
    In a notebook an Image shows itself (``_repr_png_``, over ``DEFAULT_BACKGROUND``).

    >>> image = tetray.render(tetray.Mesh.default_dataset(dims=(8, 7, 6)), size=(32, 24))
    >>> image.rgba.shape, image.rgba.dtype
    ((24, 32, 4), dtype('float32'))
    >>> image.stats["failed_rays"]
    0
    >>> image.to_png()[:4]
    b'\\x89PNG'
    """

    __slots__ = ("rgba", "stats")

    def __init__(self, rgba: np.ndarray, stats: Optional[Dict[str, Any]] = None) -> None:
        a = np.asarray(rgba)
        if a.ndim != 3 or a.shape[2] != 4:
            raise ValueError(f"rgba must have shape (height, width, 4), got {a.shape}")
        self.rgba = a
        self.stats: Dict[str, Any] = dict(stats or {})

    @property
    def width(self) -> int:
        return int(self.rgba.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgba.shape[0])

    @property
    def alpha(self) -> np.ndarray:
        """The opacity channel, (height, width)."""
        return self.rgba[:, :, 3]

    def _f32(self) -> np.ndarray:
        a = self.rgba
        return a if a.dtype == np.float32 and a.dtype.isnative else a.astype(np.float32)

    def save(self, path: Union[str, "os.PathLike[str]"], background: Background = DEFAULT_BACKGROUND) -> None:
        """Writes the image, the format from the extension, exactly as the CLI writes it.

        ``.png``: 8-bit, composited over ``background`` (an ``(r, g, b)`` in [0, 1], default the CLI's
        ``DEFAULT_BACKGROUND``; the PNG is opaque) or,
        with ``background="transparent"``, with the opacity in alpha. ``.npy``: the float image (H x W x 4
        float32, premultiplied; ``np.load`` reads it). ``.pfm``: the colour channels as floats. The file is
        written aside and renamed into place. Errors are OSErrors with the CLI's message.
        """
        _tetray.save_image(os.fspath(path), self._f32(), background)

    def to_png(self, background: Background = DEFAULT_BACKGROUND) -> bytes:
        """The PNG file's bytes (see :meth:`save`)."""
        return _tetray.encode_png(self._f32(), background)

    def to_rgba8(self, background: Background = DEFAULT_BACKGROUND) -> np.ndarray:
        """The PNG's pixels as a (height, width, 4) uint8 array, for ``matplotlib.pyplot.imshow``."""
        return _tetray.to_rgba8(self._f32(), background)

    def _repr_png_(self) -> bytes:
        return self.to_png()

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return self.rgba if dtype is None else self.rgba.astype(dtype)

    def __repr__(self) -> str:
        active = self.stats.get("active_pixels")
        extra = f", {active} active pixels" if active is not None else ""
        return f"<tetray.Image: {self.width}x{self.height}{extra}>"


def _size(size: Union[int, Sequence[int]]) -> Tuple[int, int]:
    if isinstance(size, (int, np.integer)):
        w = h = int(size)
    else:
        try:
            w, h = (int(s) for s in size)
        except (TypeError, ValueError):
            raise ValueError(f"size must be (width, height) or a single number, got {size!r}") from None
    if not (1 <= w <= 32768 and 1 <= h <= 32768):
        raise ValueError(f"image size {w}x{h} must be at least 1x1 and at most 32768x32768")
    return w, h


class _Bar:
    """tqdm when it is installed, else a percentage on stderr like the CLI's."""

    def __init__(self) -> None:
        self.bar: Any = None
        self.last = -10
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        self.tqdm = tqdm

    def __call__(self, done: int, total: int) -> None:
        if self.tqdm is not None:
            if self.bar is None:
                self.bar = self.tqdm(total=total, unit="tile", desc="tetray", leave=False)
            self.bar.update(done - self.bar.n)
        else:
            percent = 100 * done // max(total, 1)
            if percent >= self.last + 10 or done == total:
                self.last = percent
                sys.stderr.write(f"\rtetray: {percent:3d}%")
                if done == total:
                    sys.stderr.write("\n")
                sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


IsoSpec = Union[float, Sequence[Any], Dict[str, Any]]


def _isosurfaces(spec: Union[None, IsoSpec, Sequence[IsoSpec]]):
    if spec is None:
        return []
    if isinstance(spec, (numbers.Real, dict)):
        spec = [spec]  # type: ignore[list-item]
    out = []
    for item in spec:  # type: ignore[union-attr]
        if isinstance(item, dict):
            value, rgb, opacity = item["value"], item.get("color", (1.0, 1.0, 1.0)), item.get("opacity", 0.5)
        elif isinstance(item, numbers.Real):
            value, rgb, opacity = item, (1.0, 1.0, 1.0), 0.5
        else:
            parts = tuple(item)
            if not 1 <= len(parts) <= 3:
                raise ValueError(f"an isosurface is value, (value, (r, g, b)) or (value, (r, g, b), opacity), not {item!r}")
            value = parts[0]
            rgb = parts[1] if len(parts) > 1 else (1.0, 1.0, 1.0)
            opacity = parts[2] if len(parts) > 2 else 0.5
        out.append((float(value), tuple(float(c) for c in rgb), float(opacity)))
    return out


def _clip_planes(spec):
    if spec is None:
        return []
    planes = []
    for plane in spec:
        try:
            point, normal = plane
            planes.append((tuple(float(c) for c in point), tuple(float(c) for c in normal)))
        except (TypeError, ValueError):
            raise ValueError(f"a clip plane is (point, normal), two (x, y, z), not {plane!r}") from None
    return planes


def _state_json(state: Union[str, Dict[str, Any], "os.PathLike[str]"], size: Any) -> str:
    """The JSON text of a state given as a dict, JSON text or a file path, with ``size`` applied."""
    import json

    if isinstance(state, dict):
        value = dict(state)
    else:
        text = os.fspath(state)
        if isinstance(text, bytes):
            text = text.decode()
        if not text.lstrip().startswith("{"):
            with open(text, encoding="utf-8") as f:
                text = f.read()
        try:
            value = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"state: not valid JSON: {e}") from None
        if not isinstance(value, dict):
            raise ValueError("state: a view state is a JSON object")
    if size is not None:
        value["size"] = list(_size(size))
    return json.dumps(value)


def render(
    mesh: Mesh,
    scalar: Optional[str] = None,
    camera: Optional[Camera] = None,
    transfer_function: Optional[TransferFunction] = None,
    size: Union[None, int, Sequence[int]] = None,
    integrator: Optional[str] = None,
    range: Optional[Tuple[float, float]] = None,
    unit_distance: Optional[float] = None,
    early_termination: Union[None, bool, float] = None,
    progress: Union[None, bool, ProgressCallback] = None,
    cancel: Optional["_tetray.CancelToken"] = None,
    progressive: bool = False,
    isosurfaces: Union[None, IsoSpec, Sequence[IsoSpec]] = None,
    shade: Union[bool, Tuple[float, float, float, float]] = False,
    normals: Optional[str] = None,
    clip_planes: Optional[Sequence[Tuple[Sequence[float], Sequence[float]]]] = None,
    degenerate_fix: str = "none",
    state: Union[None, str, Dict[str, Any], "os.PathLike[str]"] = None,
    backend: str = "cpu",
) -> Image:
    """Renders one frame of ``mesh``; the same inputs give the command line's image bit for bit.

    - ``scalar``: the field to render; None takes ``density`` when it varies, else the first field that
      varies (the CLI's rule); a mesh whose fields are all constant, or that has none, renders its shape
      as a uniform translucent medium.
    - ``camera``: a :class:`Camera`; None is ``Camera.orbit(mesh)`` (azimuth 30, elevation 20).
    - ``transfer_function``: None makes one from the field's histogram, as the CLI does without
      ``--tf`` (``tetray.defaults`` in the Rust library: clear where most of the volume is, opaque where
      values are rare, cool-warm colours, optical depth 3 along a mean chord).
    - ``size``: ``(width, height)`` in pixels, or one number for a square.
    - ``integrator``: ``"exact"`` (closed-form emission-absorption), ``"bunyk"`` (the paper's formula) or
      ``"mip"`` (maximum intensity projection).
    - ``range``: ``(lo, hi)`` mapped onto the transfer function; None is the field's finite range.
    - ``unit_distance``: the opacity unit distance; None is the bounding-box diagonal / 100.
    - ``early_termination``: stop a ray once its opacity reaches this (True: 0.999); off by default.
    - ``progress``: a callable ``progress(tiles_done, tiles_total)``, called on this thread; True shows a
      tqdm bar (a percentage on stderr without tqdm).
    - ``cancel``: a :class:`CancelToken`; setting it (from any thread) raises :class:`Cancelled`.
    - ``progressive``: render coarse to fine (the image is the same).
    - ``isosurfaces``: surfaces composited in depth order with the volume (point data): a value, or
      ``(value, (r, g, b), opacity)`` (colour default white, opacity default 0.5), or a list of them.
    - ``shade``: gradient lighting with a headlight; True for the engine's default material, or
      ``(ambient, diffuse, specular, shininess)``.
    - ``normals``: the normals of isosurfaces and shading: ``"smooth"`` (None; point gradients, the
      volume-weighted average of the cells around each point, interpolated linearly in each cell) or
      ``"flat"`` (each cell's own gradient, faceted).
    - ``clip_planes``: ``[(point, normal), ...]``; each ray keeps the side the normals point to.
    - ``degenerate_fix``: ``"none"``, or the paper's ``"average"`` / ``"supersample"``, for comparison.
    - ``state``: a saved view (``tetray view``'s "save state", ``tetray render --save-state``): a dict,
      its JSON text, or the path of its file. It fixes the field, camera, transfer function, range, unit
      distance, integrator and modes (so those cannot be given with it); ``size`` may change its size.
      The pixels are the CLI's ``tetray render --state FILE``, bit for bit.
    - ``backend``: ``"cpu"`` (the exact engine) or ``"gpu"``: the walk on a GPU through wgpu, every ray it
      cannot certify rendered by the CPU engine (the CLI's ``--backend gpu``; within 1e-4 of the CPU's
      image). The GPU renders point and cell data with the exact integrator or MIP, with clipping planes,
      without isosurfaces, lighting or early termination; ``progress`` and ``cancel`` work as on the CPU.
      ``image.stats["gpu"]`` says how many pixels went back to the CPU.

    These are the CLI's ``--scalar``, ``--tf``, ``--size``, ``--integrator``, ``--range``,
    ``--unit-distance``, ``--early-termination``, ``--progressive``, ``--iso``, ``--shade``, ``--normals``, ``--clip`` and
    ``--degenerate-fix``.

    The GIL is released while the engine renders on all cores. Ctrl-C stops the render at its next tile
    and raises KeyboardInterrupt; an exception raised by ``progress`` stops it too and propagates.

    >>> mesh = tetray.Mesh.default_dataset(dims=(8, 7, 6))
    >>> image = tetray.render(mesh, "radius", size=16, integrator="bunyk", early_termination=True)
    >>> image.stats["scalar"], image.stats["integrator"], image.rgba.shape
    ('radius', 'bunyk', (16, 16, 4))
    >>> tetray.render(mesh, "pressure")
    Traceback (most recent call last):
    ...
    ValueError: default dataset: no field named 'pressure'; the mesh has density, radius
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a tetray.Mesh (see tetray.Mesh, read, from_meshio, from_pyvista), not {type(mesh).__name__}")
    if not mesh.fields:
        if scalar is not None:
            # The CLI's message (it says --q FILE).
            prefix = f"{mesh.name}: " if mesh.name else ""
            raise ValueError(
                f"{prefix}the mesh has no scalar field to render (a PLOT3D grid needs its solution file: read(grid, q=FILE))"
            )
        # As the CLI does: the shape as a uniform medium, on a copy that carries a constant field.
        warnings.warn(
            f"{mesh.name + ': ' if mesh.name else ''}the mesh has no field: rendering its shape as a uniform medium",
            stacklevel=2,
        )
        mesh = Mesh(mesh.points, mesh.cells, point_data={"uniform": np.zeros(mesh.n_points)})
    state_json = None
    if state is not None:
        fixed = {
            "scalar": scalar, "camera": camera, "transfer_function": transfer_function, "integrator": integrator,
            "range": range, "unit_distance": unit_distance, "early_termination": early_termination,
            "isosurfaces": isosurfaces, "shade": shade or None, "normals": normals, "clip_planes": clip_planes,
        }
        given = [name for name, value in fixed.items() if value is not None]
        if given:
            raise TypeError(f"state fixes {', '.join(given)}: give either a state or these, not both")
        state_json = _state_json(state, size)
        width = height = 1  # the state's size is used
    else:
        width, height = _size((512, 512) if size is None else size)
    if integrator is None:
        integrator = "exact"
    if camera is None:
        camera = Camera.orbit(mesh)
    if early_termination is True:
        early_termination = 0.999
    elif early_termination is False:
        early_termination = None
    if range is not None:
        lo, hi = range
        range = (float(lo), float(hi))
    bar: Optional[_Bar] = None
    callback: Optional[ProgressCallback] = None
    if progress is True:
        bar = callback = _Bar()
    elif callable(progress):
        callback = progress
    elif progress not in (None, False):
        raise TypeError("progress must be a callable progress(done, total), True or None")
    try:
        rgba, stats = _tetray.render(
            mesh._native,
            camera._native,
            None if transfer_function is None else transfer_function._native,
            width,
            height,
            scalar=scalar,
            state=state_json,
            integrator=integrator,
            range=range,
            unit_distance=None if unit_distance is None else float(unit_distance),
            early_termination=None if early_termination is None else float(early_termination),
            progressive=bool(progressive),
            isosurfaces=_isosurfaces(isosurfaces),
            shade=shade is True,
            lighting=None if isinstance(shade, bool) else tuple(float(c) for c in shade),
            normals="smooth" if normals is None else normals,
            clip_planes=_clip_planes(clip_planes),
            degenerate_fix=degenerate_fix,
            progress=callback,
            cancel=cancel,
            backend=backend,
        )
    finally:
        if bar is not None:
            bar.close()
    return Image(rgba, stats)
