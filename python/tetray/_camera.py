"""Cameras, placed as VTK's vtkCamera places them (so views can be reproduced there)."""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple

from . import _tetray

Vec3 = Tuple[float, float, float]


def _bounds_of(target: Any) -> Tuple[Vec3, Vec3]:
    bounds = getattr(target, "bounds", target)
    lo, hi = bounds
    return tuple(float(v) for v in lo), tuple(float(v) for v in hi)  # type: ignore[return-value]


def _vec3(v: Sequence[float], what: str) -> Vec3:
    try:
        x, y, z = (float(c) for c in v)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be three numbers (x, y, z), got {v!r}") from None
    return (x, y, z)


class Camera:
    """Where the eye is, where it looks, and the projection.

    ``Camera(position, focal_point, view_up=(0, 1, 0), view_angle=30)`` is :meth:`look_at`; most views
    come from :meth:`orbit`, the command line's ``--azimuth/--elevation/--roll/--zoom`` placement.

    >>> mesh = tetray.Mesh.default_dataset(dims=(6, 5, 4))
    >>> cam = tetray.Camera.orbit(mesh, azimuth=0, elevation=0)
    >>> [round(c, 3) + 0.0 for c in cam.focal_point]                  # the bounding-box centre
    [0.0, 1.247, 0.0]
    >>> cam.projection, round(cam.view_angle, 9)
    ('perspective', 30.0)
    >>> tetray.Camera.look_at((0, 0, 5), (0, 0, 0), parallel_scale=2.0).projection
    'orthographic'
    """

    __slots__ = ("_native",)

    def __init__(
        self,
        position: Sequence[float],
        focal_point: Sequence[float],
        view_up: Sequence[float] = (0.0, 1.0, 0.0),
        view_angle: Optional[float] = None,
        parallel_scale: Optional[float] = None,
    ) -> None:
        if view_angle is not None and parallel_scale is not None:
            raise ValueError("give view_angle (perspective) or parallel_scale (orthographic), not both")
        self._native = _tetray.Camera.look_at(
            _vec3(position, "position"),
            _vec3(focal_point, "focal_point"),
            _vec3(view_up, "view_up"),
            30.0 if view_angle is None else float(view_angle),
            None if parallel_scale is None else float(parallel_scale),
        )

    @classmethod
    def _wrap(cls, native: "_tetray.Camera") -> "Camera":
        cam = cls.__new__(cls)
        cam._native = native
        return cam

    @classmethod
    def look_at(
        cls,
        position: Sequence[float],
        focal_point: Sequence[float],
        view_up: Sequence[float] = (0.0, 1.0, 0.0),
        view_angle: Optional[float] = None,
        parallel_scale: Optional[float] = None,
    ) -> "Camera":
        """A camera at ``position`` looking at ``focal_point`` (``view_up`` is made orthogonal).

        Perspective with ``view_angle`` degrees (full, vertical; default 30), or orthographic when
        ``parallel_scale`` (half the image height in world units) is given. The CLI's
        ``--position P --focal F --ortho --zoom Z`` is ``parallel_scale = mesh.diagonal / 2 / Z``.
        """
        return cls(position, focal_point, view_up, view_angle, parallel_scale)

    @classmethod
    def orbit(
        cls,
        mesh: Any,
        azimuth: float = 30.0,
        elevation: float = 20.0,
        roll: float = 0.0,
        zoom: float = 1.0,
        orthographic: bool = False,
        view_angle: float = 30.0,
    ) -> "Camera":
        """A camera looking at the centre of ``mesh``'s bounding box (a :class:`Mesh` or ``(min, max)``).

        It starts on +z with +y up (VTK's default view), then turns ``azimuth`` degrees about the view-up
        axis, ``elevation`` about the right axis and ``roll`` about the view direction. Its distance fits
        the bounding sphere into the view; ``zoom`` narrows the view angle (perspective) or the parallel
        scale (``orthographic``). The defaults are the command line's.
        """
        lo, hi = _bounds_of(mesh)
        native = _tetray.Camera.orbit(
            lo, hi, float(azimuth), float(elevation), float(roll), float(zoom), bool(orthographic), float(view_angle)
        )
        return cls._wrap(native)

    @classmethod
    def orbit_frames(cls, mesh: Any, frames: int, azimuth: float = 30.0, **orbit: Any) -> List["Camera"]:
        """``frames`` cameras around ``mesh`` in azimuth steps of 360/frames (the CLI's ``--frames N``).

        >>> len(tetray.Camera.orbit_frames(tetray.Mesh.default_dataset(dims=(4, 4, 4)), 12))
        12
        """
        if frames < 1:
            raise ValueError("frames must be at least 1")
        return [cls.orbit(mesh, azimuth=azimuth + 360.0 * i / frames, **orbit) for i in range(frames)]

    @property
    def position(self) -> Vec3:
        return tuple(self._native.position)  # type: ignore[return-value]

    @property
    def focal_point(self) -> Vec3:
        return tuple(self._native.focal_point)  # type: ignore[return-value]

    @property
    def view_up(self) -> Vec3:
        return tuple(self._native.view_up)  # type: ignore[return-value]

    @property
    def projection(self) -> str:
        """``"perspective"`` or ``"orthographic"``."""
        return self._native.projection

    @property
    def view_angle(self) -> Optional[float]:
        """Full vertical view angle in degrees (perspective), else None."""
        return self._native.view_angle

    @property
    def parallel_scale(self) -> Optional[float]:
        """Half the image height in world units (orthographic), else None."""
        return self._native.parallel_scale

    def basis(self) -> Tuple[Vec3, Vec3, Vec3]:
        """The orthonormal view basis ``(right, up, forward)``."""
        return tuple(tuple(v) for v in self._native.basis())  # type: ignore[return-value]

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Camera) and self._native == other._native

    def __hash__(self) -> int:
        return hash((self.position, self.focal_point, self.view_up, self.view_angle, self.parallel_scale))

    def __repr__(self) -> str:
        fmt = lambda v: "(" + ", ".join(f"{c:.6g}" for c in v) + ")"  # noqa: E731
        if self.view_angle is not None:
            proj = f"view_angle={self.view_angle:.6g}"
        else:
            proj = f"parallel_scale={self.parallel_scale:.6g}"
        return f"Camera(position={fmt(self.position)}, focal_point={fmt(self.focal_point)}, view_up={fmt(self.view_up)}, {proj})"
