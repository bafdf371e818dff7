"""Time series and animations: :func:`read_series` and :func:`animate` (the CLI's ``tetray render --time``
and ``--frames`` with ``-o`` a ``.png``, ``.apng``, ``.gif`` or ``.mp4``)."""

from __future__ import annotations

import os
import sys
from typing import Any, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _errors, _tetray
from ._camera import Camera
from ._mesh import Mesh, _warn_native
from ._render import DEFAULT_BACKGROUND, Background, render
from ._transfer import TransferFunction

PathLike = Union[str, "os.PathLike[str]"]

_FORMATS = ("png", "apng", "gif", "mp4")


class Series:
    """The steps of a time series, read one at a time when indexed (nothing is read on opening but the
    list of steps).

    ``len(series)`` is the number of steps, ``series.times`` their times (None where the series gives
    none), ``series.labels`` their names, ``series[i]`` reads step ``i`` as a :class:`Mesh` (negative
    indices count from the end), and iterating reads them in order.
    """

    def __init__(self, native: "_tetray.Series", path: str, reorder: bool) -> None:
        self._native = native
        self._path = path
        self._reorder = reorder
        self._steps = native.steps()

    @property
    def path(self) -> str:
        """The series as it was given (a file or a pattern)."""
        return self._path

    @property
    def times(self) -> List[Optional[float]]:
        """Each step's time (a ``.pvd`` timestep, a Gmsh time, a pattern's number), or None."""
        return [s[1] for s in self._steps]

    @property
    def labels(self) -> List[str]:
        """Each step's label, as ``tetray info`` shows it."""
        return [s[2] for s in self._steps]

    @property
    def files(self) -> List[List[str]]:
        """The files each step is read from."""
        return [[os.fspath(f) for f in s[3]] for s in self._steps]

    def __len__(self) -> int:
        return len(self._steps)

    def _index(self, i: int) -> int:
        n = len(self._steps)
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"series indices are integers, not {type(i).__name__}")
        j = int(i) + n if i < 0 else int(i)
        if not 0 <= j < n:
            raise IndexError(f"{self._path}: step {i} is out of range ({n} steps)")
        return j

    def __getitem__(self, i: int) -> Mesh:
        try:
            native = self._native.read_step(self._index(i), self._reorder)
        except _errors.ReadError as e:
            raise _errors.specialise(e) from None
        _warn_native(native)
        return Mesh._wrap(native)

    def __iter__(self) -> Iterator[Mesh]:
        for i in range(len(self)):
            yield self[i]

    def field_range(self, scalar: str, steps: Optional[Sequence[int]] = None) -> Optional[Tuple[float, float]]:
        """The finite range of ``scalar`` over ``steps`` (default: all), reading one step at a time (None
        when no step has a finite value of it)."""
        lo, hi = np.inf, -np.inf
        for i in range(len(self)) if steps is None else steps:
            r = self._native.field_range(self._index(i), scalar)
            if r is not None:
                lo, hi = min(lo, r[0]), max(hi, r[1])
        return None if lo > hi else (float(lo), float(hi))

    def __repr__(self) -> str:
        return f"<tetray.Series: {self._path}, {len(self)} steps>"


def read_series(path: PathLike, q: Optional[PathLike] = None, piece: Optional[int] = None, reorder: bool = True) -> Series:
    """Opens a time series: a ``.pvd`` collection, a ``.pvtu`` or ``.vtm`` file, a numbered series given as
    a glob (``"run_*.vtu"``) or printf pattern (``"flow.%04d.vtk"``), a PLOT3D grid with ``q`` a pattern
    of Q files, a Gmsh file with several time steps, or a single mesh file (one step). Steps are read
    lazily: ``series[i]`` reads step ``i``. ``piece`` reads only that piece (0-based) of each step;
    ``reorder`` is :class:`Mesh`'s.

    >>> try:
    ...     tetray.read_series("no/such/run_*.vtu")
    ... except tetray.ReadError as e:
    ...     print("ReadError")
    ReadError
    """
    path = os.fspath(path)
    try:
        native = _tetray.Series.open(path, None if q is None else os.fspath(q), piece)
    except _errors.ReadError as e:
        raise _errors.specialise(e) from None
    return Series(native, path, reorder)


def _format(path: str, format: Optional[str]) -> str:
    if format is not None:
        if format.lower() not in _FORMATS:
            raise ValueError(f"format '{format}' is not one of {', '.join(_FORMATS)}")
        return format.lower()
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in _FORMATS:
        raise ValueError(f"{path}: unknown image format; use .png (frames), .apng, .gif or .mp4, or format=")
    return ext


def _numbered(path: str, frame: int, frames: int) -> str:
    """``out.png`` -> ``out_007.png`` (the CLI's names for the frames of an orbit)."""
    if frames <= 1:
        return path
    stem, ext = os.path.splitext(path)
    digits = max(3, len(str(frames - 1)))
    return f"{stem}_{frame:0{digits}d}{ext}"


class _Progress:
    """A tqdm bar over the frames when tqdm is installed and ``progress`` asks for one."""

    def __init__(self, total: int, enabled: Optional[bool]) -> None:
        self._bar = None
        if enabled is False or (enabled is None and not sys.stderr.isatty()):
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return
        self._bar = tqdm(total=total, unit="frame")

    def update(self) -> None:
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def animate(
    source: Union[Series, Mesh],
    scalar: Optional[str],
    path: PathLike,
    *,
    steps: Optional[Sequence[int]] = None,
    frames: Optional[int] = None,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    transfer_function: Optional[TransferFunction] = None,
    range: Optional[Tuple[float, float]] = None,
    range_per_step: bool = False,
    size: Union[None, int, Sequence[int]] = None,
    background: Background = DEFAULT_BACKGROUND,
    fps: int = 12,
    format: Optional[str] = None,
    progress: Optional[bool] = None,
    **render_options: Any,
) -> List[str]:
    """Renders an animation of ``scalar`` and writes it to ``path``: numbered PNG frames (``.png``:
    ``NAME_000.png``, ...), an animated PNG (``.apng``), a GIF (``.gif``) or an MP4 video (``.mp4``,
    H.264 coded losslessly); ``format`` overrides the extension. Returns the files written.

    - ``source`` a :class:`Mesh`: an orbit of ``frames`` views (default 36), azimuth steps of 360/frames.
    - ``source`` a :class:`Series`: one frame per step of ``steps`` (default: all), the camera turning
      360/``frames`` degrees from each step to the next when ``frames`` is given (still otherwise), as
      the CLI's ``--time`` with ``--frames``.
    - The colour range is the range of ``scalar`` over all the steps (read once, one at a time, before
      rendering) unless ``range`` is given or ``range_per_step`` is true; without ``transfer_function``
      the one tetray chooses is made once, from the first step's histogram over that range, so that
      every frame maps values to the same colours.
    - ``progress``: a tqdm bar over the frames (None: when stderr is a terminal and tqdm is installed).
    - ``render_options`` go to :func:`render` (``integrator``, ``unit_distance``, ``shade``, ...).

    The file is written aside and renamed into place when complete: an error or Ctrl-C leaves no partial
    ``.apng``/``.gif``/``.mp4`` (PNG frames already written stay, each complete).

    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> mesh = tetray.Mesh.default_dataset(dims=(6, 5, 4))
    >>> tetray.animate(mesh, "density", os.path.join(d, "spin.gif"), frames=3, size=16)[0].endswith("spin.gif")
    True
    """
    path = os.fspath(path)
    fmt = _format(path, format)
    if fps < 1:
        raise ValueError("fps must be at least 1")
    if frames is not None and frames < 1:
        raise ValueError("frames must be at least 1")
    if isinstance(source, Series):
        selected = list(range_(len(source))) if steps is None else [source._index(i) for i in steps]
        if not selected:
            raise ValueError("steps selects no step")
        turn = frames
        plan = [(s, 0.0 if turn is None else 360.0 * k / turn) for k, s in enumerate(selected)]
        first = source[selected[0]]
    elif isinstance(source, Mesh):
        if steps is not None:
            raise TypeError("steps needs a tetray.Series (tetray.read_series)")
        n = 36 if frames is None else frames
        plan = [(0, 360.0 * k / n) for k in range_(n)]
        first = source
    else:
        raise TypeError(f"source must be a tetray.Series or tetray.Mesh, not {type(source).__name__}")
    if scalar is None:
        if not first.fields:
            raise ValueError(f"{first.name or 'the mesh'}: no field to animate")
        scalar = "density" if "density" in first.fields else first.fields[0]
    fixed_range = None if range is None else (float(range[0]), float(range[1]))
    if fixed_range is None and isinstance(source, Series) and len(plan) > 1 and not range_per_step:
        fixed_range = source.field_range(scalar, [s for s, _ in plan])
    if transfer_function is None:
        native_tf, chosen_range = _tetray.default_transfer(
            first._native, scalar, fixed_range, render_options.get("unit_distance")
        )
        transfer_function = TransferFunction._wrap(native_tf)
        if not range_per_step:
            fixed_range = chosen_range
    bounds = first.bounds
    writer = None
    written: List[str] = []
    bar = _Progress(len(plan), progress)
    current_step, mesh = plan[0][0], first
    try:
        for k, (step, turn) in enumerate(plan):
            if step != current_step:
                mesh, current_step = source[step], step
            camera = Camera.orbit(bounds, azimuth=azimuth + turn, elevation=elevation)
            image = render(
                mesh, scalar, camera, transfer_function, size=size, range=fixed_range, **render_options
            )
            rgba8 = image.to_rgba8(background)
            if fmt == "png":
                out = _numbered(path, k, len(plan))
                image.save(out, background)
                written.append(out)
            else:
                if writer is None:
                    writer = _tetray.AnimationWriter(path, fmt, image.width, image.height, len(plan), int(fps))
                writer.add_frame(np.ascontiguousarray(rgba8))
            bar.update()
        if writer is not None:
            written.append(os.fspath(writer.finish()))
            writer = None
    finally:
        bar.close()
        if writer is not None:
            writer.discard()
    return written


range_ = range
