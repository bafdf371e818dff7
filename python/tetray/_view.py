"""``tetray.view``: the interactive viewer in a notebook (the widget lives in :mod:`tetray.widget`)."""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any, Dict, Optional, Sequence, Tuple, Union

from . import _tetray
from ._camera import Camera
from ._mesh import Mesh
from ._render import Background, IsoSpec, _clip_planes, _isosurfaces, _size, _state_json
from ._transfer import TransferFunction

if TYPE_CHECKING:  # pragma: no cover
    from .widget import Viewer


def _camera_json(camera: Camera) -> Dict[str, Any]:
    value: Dict[str, Any] = {
        "position": list(camera.position),
        "focal_point": list(camera.focal_point),
        "view_up": list(camera.view_up),
        "projection": camera.projection,
    }
    if camera.projection == "orthographic":
        value["parallel_scale"] = camera.parallel_scale
    else:
        value["view_angle"] = camera.view_angle
    return value


def _background_json(background: Background) -> Any:
    if isinstance(background, str):
        if background != "transparent":
            raise ValueError(f"background must be (r, g, b) or 'transparent', not {background!r}")
        return background
    try:
        r, g, b = (float(c) for c in background)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"background must be (r, g, b) or 'transparent', not {background!r}") from None
    return [r, g, b]


def view_state(
    mesh: Mesh,
    scalar: Optional[str] = None,
    camera: Optional[Camera] = None,
    transfer_function: Optional[TransferFunction] = None,
    size: Union[None, int, Sequence[int]] = None,
    integrator: Optional[str] = None,
    range: Optional[Tuple[float, float]] = None,
    unit_distance: Optional[float] = None,
    early_termination: Union[None, bool, float] = None,
    isosurfaces: Union[None, IsoSpec, Sequence[IsoSpec]] = None,
    shade: bool = False,
    clip_planes: Optional[Sequence[Tuple[Sequence[float], Sequence[float]]]] = None,
    background: Background = None,
    colorbar: Optional[bool] = None,
    outline: Optional[bool] = None,
) -> Dict[str, Any]:
    """The view state (a dict, the JSON of ``tetray render --save-state``) of :func:`tetray.render`'s
    options: the default view of ``mesh`` with the given ones changed."""
    state: Dict[str, Any] = json.loads(_tetray.initial_state_json(mesh._native, _size(size or (512, 512))))
    if scalar is not None:
        state["field"] = scalar
    if camera is not None:
        state["camera"] = _camera_json(camera)
    if transfer_function is not None:
        state["transfer"] = {
            "color": transfer_function.color_nodes.tolist(),
            "opacity": transfer_function.opacity_nodes.tolist(),
        }
    if range is not None:
        lo, hi = range
        state["transfer"]["range"] = [float(lo), float(hi)]
    if unit_distance is not None:
        state["unit_distance"] = float(unit_distance)
    if integrator is not None:
        state["integrator"] = integrator
    if early_termination is True:
        state["early_termination"] = 0.999
    elif early_termination not in (None, False):
        state["early_termination"] = float(early_termination)  # type: ignore[arg-type]
    if isosurfaces is not None:
        state["isosurfaces"] = [
            {"value": v, "color": list(rgb), "opacity": o} for v, rgb, o in _isosurfaces(isosurfaces)
        ]
    if not isinstance(shade, bool):
        raise ValueError("the viewer's shading is the default headlight: shade must be True or False")
    state["shade"] = shade
    if clip_planes is not None:
        state["clip_planes"] = [{"point": list(p), "normal": list(n)} for p, n in _clip_planes(clip_planes)]
    if background is not None:
        state["background"] = _background_json(background)
    if colorbar is not None:
        state["colorbar"] = bool(colorbar)
    if outline is not None:
        state["outline"] = bool(outline)
    return state


def view(
    mesh: Mesh,
    scalar: Optional[str] = None,
    state: Union[None, str, Dict[str, Any], "os.PathLike[str]"] = None,
    *,
    camera: Optional[Camera] = None,
    transfer_function: Optional[TransferFunction] = None,
    size: Union[None, int, Sequence[int]] = None,
    integrator: Optional[str] = None,
    range: Optional[Tuple[float, float]] = None,
    unit_distance: Optional[float] = None,
    early_termination: Union[None, bool, float] = None,
    isosurfaces: Union[None, IsoSpec, Sequence[IsoSpec]] = None,
    shade: bool = False,
    clip_planes: Optional[Sequence[Tuple[Sequence[float], Sequence[float]]]] = None,
    background: Background = None,
    colorbar: Optional[bool] = None,
    outline: Optional[bool] = None,
    height: Union[int, str] = 640,
    name: Optional[str] = None,
    backend: str = "cpu",
) -> "Viewer":
    """An interactive view of ``mesh`` in a Jupyter notebook: the viewer of ``tetray view`` as a widget.

    The view starts from ``state`` (a saved view: a dict, its JSON text or its file's path) or from
    :func:`tetray.render`'s options (``scalar``, ``camera``, ``transfer_function``, ``range``,
    ``unit_distance``, ``integrator``, ``early_termination``, ``isosurfaces``, ``shade``,
    ``clip_planes``; and ``background``, ``colorbar``, ``outline`` as ``tetray render`` draws them).
    The page renders at its own size; ``size`` is the state's size until the page has one (screenshots,
    :meth:`~tetray.widget.Viewer.to_image`). ``height`` is the viewer's height in pixels or a CSS length.
    ``name`` is the title the page shows (default: the mesh's name). ``backend="gpu"`` renders the frames
    on a GPU (as :func:`tetray.render`'s ``backend``), and on the CPU engine every state the GPU does not
    render (lighting, isosurfaces).

    Rendering runs on the engine's threads outside the GIL: dragging gives coarse frames, a still view
    is refined to the exact image, bit for bit :func:`tetray.render`'s for the same state. The widget's
    :attr:`~tetray.widget.Viewer.state`, :meth:`~tetray.widget.Viewer.save_state`,
    :meth:`~tetray.widget.Viewer.screenshot` and :meth:`~tetray.widget.Viewer.to_image` give the view
    back to Python; :meth:`~tetray.widget.Viewer.close` stops it.

    Needs anywidget (``pip install 'tetray[widget]'``); without it this raises ImportError.
    """
    try:
        from .widget import Viewer
    except ImportError as e:
        raise ImportError(str(e)) from e
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh must be a tetray.Mesh (see tetray.Mesh, read, from_meshio, from_pyvista), not {type(mesh).__name__}")
    options = {
        "scalar": scalar, "camera": camera, "transfer_function": transfer_function, "integrator": integrator,
        "range": range, "unit_distance": unit_distance, "early_termination": early_termination,
        "isosurfaces": isosurfaces, "shade": shade or None, "clip_planes": clip_planes,
        "background": background, "colorbar": colorbar, "outline": outline,
    }
    if state is not None:
        given = [key for key, value in options.items() if value is not None]
        if given:
            raise TypeError(f"state fixes {', '.join(given)}: give either a state or these, not both")
        state_text = _state_json(state, size)
    else:
        options["shade"] = shade
        state_text = json.dumps(view_state(mesh, size=size, **options))  # type: ignore[arg-type]
    session = _tetray.ViewSession(mesh._native, state_json=state_text, name=name, backend=backend)
    return Viewer(session, mesh, height=height)
