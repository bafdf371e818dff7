"""The notebook viewer: an anywidget widget around the same page and scheduler as ``tetray view``.

Use :func:`tetray.view`, which builds the view state and returns a :class:`Viewer`. The page is the
viewer's own ES modules joined into one (``crates/tetray-view/web/bundle.md``); its messages go to a
native ``tetray._tetray.ViewSession`` (the protocol in the crate doc of ``crates/tetray-view/src/lib.rs``), which renders
on its own threads outside the GIL. A daemon thread here takes the session's outgoing messages (waiting
with the GIL released) and sends them to the page: JSON text as a message, binary frames as
``{"type": "frame_bin"}`` with the frame's bytes as the message's one buffer.

Needs anywidget: ``pip install 'tetray[widget]'``.
"""

from __future__ import annotations

import json
import os
import threading
from typing import Any, Dict, List, Optional, Sequence, Union

try:
    import anywidget
    import traitlets
except ImportError as e:  # pragma: no cover - exercised only without anywidget
    raise ImportError(
        "tetray.view needs anywidget (a Jupyter widget toolkit): pip install 'tetray[widget]' "
        "(or pip install anywidget)"
    ) from e

from . import _tetray
from ._mesh import Mesh
from ._render import Image, _size, render

__all__ = ["Viewer"]

#: Seconds the drain thread waits for a message before it looks at its stop flag again.
_POLL_S = 0.1


class Viewer(anywidget.AnyWidget):
    """An interactive, progressive view of a mesh in a notebook (made by :func:`tetray.view`).

    Dragging renders coarse frames; a still view is refined pass by pass up to the exact image, the pixels
    of :func:`tetray.render` for the same :attr:`state`. The panels edit the field, transfer function,
    isosurfaces, clip planes and modes; "save state" on the page or :meth:`save_state` here writes the
    view for ``tetray render --state`` and ``tetray.render(mesh, state=...)``.
    """

    _esm = _tetray.viewer_bundle()
    #: The viewer's height in the notebook: pixels, or a CSS length such as ``"80vh"``.
    height = traitlets.Union([traitlets.Int(), traitlets.Unicode()], default_value=640).tag(sync=True)

    def __init__(self, session: "_tetray.ViewSession", mesh: Mesh, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._session = session
        self._mesh = mesh
        self._stop = threading.Event()
        self.on_msg(self._on_page_message)
        self._drain_thread = threading.Thread(target=self._drain, name="tetray view", daemon=True)
        self._drain_thread.start()

    # ---- messages ----

    def _on_page_message(self, _widget: Any, content: Any, _buffers: Optional[List[Any]] = None) -> None:
        """A message of the page (anywidget's ``model.send(obj)`` arrives as ``content``)."""
        if self._session.closed:
            return
        if isinstance(content, dict) and content.get("type") == "connect":
            self._session.connect()
        else:
            self._session.handle(json.dumps(content))

    def _drain(self) -> None:
        session = self._session
        while not self._stop.is_set():
            message = session.next_message(_POLL_S)
            if message is None:
                if session.closed:
                    return
                continue
            text, frame = message
            if text is not None:
                self.send(json.loads(text))
            else:
                self.send({"type": "frame_bin"}, buffers=[frame])

    # ---- the view ----

    @property
    def state(self) -> Dict[str, Any]:
        """The view state shown now (the page's last valid state), as a dict."""
        return json.loads(self._session.state_json())

    @property
    def meta(self) -> Dict[str, Any]:
        """The mesh as the page sees it: name, counts, bounds, fields and their ranges."""
        return json.loads(self._session.meta_json())

    def save_state(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes :attr:`state` as JSON, for ``tetray render --state`` or ``tetray.render(mesh, state=path)``."""
        text = self._session.state_json()
        with open(os.fspath(path), "w", encoding="utf-8") as f:
            f.write(text)

    def screenshot(self, width: Optional[int] = None, height: Optional[int] = None) -> bytes:
        """The PNG of the current view at ``width`` x ``height`` (default: the view's size), as the page's
        screenshot button makes it (background, colour bar and outline as the state says)."""
        if width is None or height is None:
            w, h = self.state["size"]
            width = w if width is None else width
            height = h if height is None else height
        return self._session.screenshot(int(width), int(height))

    def to_image(self, size: Union[None, int, Sequence[int]] = None) -> Image:
        """The current view rendered by :func:`tetray.render` (floats and statistics), at ``size``
        (default: the view's size)."""
        return render(self._mesh, state=self.state, size=None if size is None else _size(size))

    def close(self) -> None:
        """Stops rendering and the message thread, and closes the widget."""
        stop = getattr(self, "_stop", None)  # absent when __init__ failed early (close runs from __del__)
        if stop is not None:
            stop.set()
            self._session.close()
        thread = getattr(self, "_drain_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        super().close()
