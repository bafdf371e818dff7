"""Transfer functions: scalar -> colour and opacity, piecewise linear."""

from __future__ import annotations

import os
from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tetray

# The default transfer function's opacity ramp (clear lowest quarter, growing towards the top).
DEFAULT_OPACITY: Tuple[Tuple[float, float], ...] = ((0.0, 0.0), (0.25, 0.0), (0.6, 0.8), (1.0, 6.0))

OpacitySpec = Union[None, float, Sequence[Tuple[float, float]], Callable[[np.ndarray], Any]]


class TransferFunction:
    """Colour and opacity as piecewise-linear functions of the normalised scalar ``u``.

    ``u = (s - lo) / (hi - lo)`` for the render's scalar range ``[lo, hi]``; outside the first and last
    node the end values hold. ``color`` is a list of ``(u, r, g, b)`` with r, g, b in [0, 1], ``opacity``
    a list of ``(u, opacity)``; positions must not decrease (two nodes at one position make a step).
    Opacity is extinction per unit distance: thickness ``d`` of opacity ``o`` lets ``exp(-o d / unit)``
    of the light through, with the unit the bounding-box diagonal / 100 unless the render says otherwise.

    >>> tf = tetray.TransferFunction(color=[(0, 0, 0, 1), (1, 1, 0, 0)], opacity=[(0, 0), (1, 4)])
    >>> tf.sample([0.0, 0.5, 2.0])
    array([[0. , 0. , 1. , 0. ],
           [0.5, 0. , 0.5, 2. ],
           [1. , 0. , 0. , 4. ]])
    >>> tetray.TransferFunction(color=[(0, 2, 0, 0)], opacity=[(0, 1)])
    Traceback (most recent call last):
    ...
    ValueError: colour node 0 has [2.0, 0.0, 0.0]; colour components must be in [0, 1]
    """

    __slots__ = ("_native",)

    def __init__(self, color: Sequence[Sequence[float]], opacity: Sequence[Sequence[float]]) -> None:
        c = np.asarray(color, dtype=np.float64)
        o = np.asarray(opacity, dtype=np.float64)
        c = c.reshape(0, 4) if c.size == 0 else c  # let the engine say that nodes are missing
        o = o.reshape(0, 2) if o.size == 0 else o
        if c.ndim != 2 or c.shape[1] != 4:
            raise ValueError(f"color must be a list of (u, r, g, b) nodes, got shape {c.shape}")
        if o.ndim != 2 or o.shape[1] != 2:
            raise ValueError(f"opacity must be a list of (u, opacity) nodes, got shape {o.shape}")
        self._native = _tetray.TransferFunction([tuple(map(float, n)) for n in c], [tuple(map(float, n)) for n in o])

    @classmethod
    def _wrap(cls, native: "_tetray.TransferFunction") -> "TransferFunction":
        tf = cls.__new__(cls)
        tf._native = native
        return tf

    @classmethod
    def default(cls) -> "TransferFunction":
        """The built-in default, the command line's: viridis with an opacity ramp that leaves the lowest
        quarter of the range clear.

        >>> tetray.TransferFunction.default().opacity_nodes.tolist()
        [[0.0, 0.0], [0.25, 0.0], [0.6, 0.8], [1.0, 6.0]]
        """
        return cls._wrap(_tetray.TransferFunction.default())

    @classmethod
    def from_file(cls, path: Union[str, "os.PathLike[str]"]) -> "TransferFunction":
        """Reads the paper's format (the CLI's ``--tf``): one node per line, ``scalar r g b opacity`` with
        the scalar in [0, 255] (that is ``255 u``), ``#`` for comments. Errors have the CLI's messages:
        an OSError (FileNotFoundError, ...) when it cannot be read, a ValueError naming the line."""
        return cls._wrap(_tetray.TransferFunction.from_file(os.fspath(path)))

    @classmethod
    def from_string(cls, text: str) -> "TransferFunction":
        """Parses the paper's format from a string.

        >>> tf = tetray.TransferFunction.from_string("0 0 0 0 0\\n255 1 1 1 2\\n")
        >>> tf.opacity_nodes.tolist()
        [[0.0, 0.0], [1.0, 2.0]]
        """
        return cls._wrap(_tetray.TransferFunction.parse(text))

    @classmethod
    def from_matplotlib(
        cls,
        cmap: Any = "viridis",
        opacity: OpacitySpec = None,
        samples: int = 33,
    ) -> "TransferFunction":
        """Samples a matplotlib colormap (a name or a ``Colormap``) at ``samples`` evenly spaced positions.

        ``opacity`` is a list of ``(u, opacity)`` nodes, a constant, or a function of ``u`` (an array)
        sampled at the same positions; None takes the default ramp. Needs matplotlib.

        >>> tf = tetray.TransferFunction.from_matplotlib("gray", opacity=1.0, samples=3)
        >>> tf.color_nodes.round(3).tolist()
        [[0.0, 0.0, 0.0, 0.0], [0.5, 0.502, 0.502, 0.502], [1.0, 1.0, 1.0, 1.0]]
        """
        try:
            import matplotlib
        except ImportError:
            raise ImportError("TransferFunction.from_matplotlib needs matplotlib (pip install matplotlib)") from None
        if samples < 2:
            raise ValueError("samples must be at least 2")
        if isinstance(cmap, str):
            try:
                colormap = matplotlib.colormaps[cmap]
            except AttributeError:  # matplotlib < 3.5
                import matplotlib.cm

                colormap = matplotlib.cm.get_cmap(cmap)
        else:
            colormap = cmap
        u = np.linspace(0.0, 1.0, samples)
        rgb = np.clip(np.asarray(colormap(u), dtype=np.float64)[:, :3], 0.0, 1.0)
        color = np.column_stack([u, rgb])
        if opacity is None:
            nodes = np.asarray(DEFAULT_OPACITY, dtype=np.float64)
        elif callable(opacity):
            nodes = np.column_stack([u, np.broadcast_to(np.asarray(opacity(u), dtype=np.float64), u.shape)])
        elif np.ndim(opacity) == 0:
            nodes = np.array([[0.0, float(opacity)], [1.0, float(opacity)]])  # type: ignore[arg-type]
        else:
            nodes = np.asarray(opacity, dtype=np.float64)
        return cls(color, nodes)

    @property
    def color_nodes(self) -> np.ndarray:
        """The colour nodes, a (k, 4) array of ``(u, r, g, b)``."""
        return np.array(self._native.color_nodes, dtype=np.float64).reshape(-1, 4)

    @property
    def opacity_nodes(self) -> np.ndarray:
        """The opacity nodes, a (k, 2) array of ``(u, opacity)``."""
        return np.array(self._native.opacity_nodes, dtype=np.float64).reshape(-1, 2)

    @property
    def breakpoints(self) -> np.ndarray:
        """Every node position of either list, sorted, without repeats (where the integrator splits rays)."""
        return np.array(self._native.breakpoints, dtype=np.float64)

    def sample(self, u: Any) -> np.ndarray:
        """``(r, g, b, opacity)`` at each normalised scalar ``u``: an array of shape ``u.shape + (4,)``."""
        u = np.asarray(u, dtype=np.float64)
        return self._native.sample(u.ravel().tolist()).reshape(u.shape + (4,))

    def to_string(self) -> str:
        """The paper's format; ``from_string`` reads it back.

        The format has one list of nodes for colour and opacity together, so both are written at every
        breakpoint: the same function, but with more nodes where the lists differed, and an image
        rendered with it then agrees with this one to rounding, not bit for bit.
        """
        return self._native.to_paper_format()

    def save(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes :meth:`to_string` to ``path`` (for ``tetray render --tf``)."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.to_string())

    def plot(self, ax: Any = None, samples: int = 256, data_range: Optional[Tuple[float, float]] = None) -> Any:
        """Draws the transfer function with matplotlib: the colours as a bar, the opacity as a curve.

        ``data_range`` labels the axis in data units (``image.stats["range"]``) instead of ``u``. Returns
        the axes.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 2.2))
        lo, hi = data_range if data_range is not None else (0.0, 1.0)
        u = np.linspace(0.0, 1.0, samples)
        values = self.sample(u)
        x = lo + u * (hi - lo)
        top = max(float(values[:, 3].max()), 1e-12) * 1.05
        ax.imshow(values[None, :, :3], aspect="auto", extent=(lo, hi, 0.0, top), origin="lower", alpha=0.9)
        ax.plot(x, values[:, 3], color="black", lw=1.5, label="opacity")
        ax.set_xlim(lo, hi)
        ax.set_ylim(0.0, top)
        ax.set_xlabel("scalar" if data_range is not None else "u (normalised scalar)")
        ax.set_ylabel("opacity / unit distance")
        return ax

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TransferFunction) and self._native == other._native

    def __hash__(self) -> int:
        return hash(self.to_string())

    def __repr__(self) -> str:
        return f"<tetray.TransferFunction: {len(self._native.color_nodes)} colour nodes, {len(self._native.opacity_nodes)} opacity nodes>"
