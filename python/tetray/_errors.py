"""Exceptions: the engine's and the readers' errors, with the command line's messages."""

from __future__ import annotations

import errno as _errno

from . import _tetray

ReadError = _tetray.ReadError
ReadError.__module__ = "tetray"
ReadError.__doc__ = """A mesh file could not be read (an :class:`OSError`).

Its message is the command line's: ``FILE: line N: ...`` for text, ``FILE: byte N: ...`` for binary data,
``FILE: cannot read the file: ...`` when it cannot be opened. A file that does not exist raises a
``ReadError`` that is also a :class:`FileNotFoundError` (and likewise :class:`PermissionError` and
:class:`IsADirectoryError`), so ``except FileNotFoundError`` works as for ``open``.
"""

Cancelled = _tetray.Cancelled
Cancelled.__module__ = "tetray"
Cancelled.__doc__ = """The render was stopped through its :class:`CancelToken` (message "rendering was cancelled").

Ctrl-C and exceptions raised by a ``progress`` callback also stop a render; those propagate as they are
(``KeyboardInterrupt``, ...).
"""


class FileNotFoundReadError(ReadError, FileNotFoundError):
    """A mesh file (or its PLOT3D solution) does not exist."""


class PermissionReadError(ReadError, PermissionError):
    """A mesh file may not be read."""


class IsADirectoryReadError(ReadError, IsADirectoryError):
    """A directory was given where a mesh file was expected."""


_BY_ERRNO = {
    _errno.ENOENT: FileNotFoundReadError,
    _errno.EACCES: PermissionReadError,
    _errno.EPERM: PermissionReadError,
    _errno.EISDIR: IsADirectoryReadError,
}


def specialise(error: ReadError) -> ReadError:
    """The ReadError to raise for ``error``: the matching OSError subclass when the file could not be opened."""
    cls = _BY_ERRNO.get(getattr(error, "errno", None) or -1)
    if cls is None:
        return error
    new = cls(str(error))
    new.errno = error.errno
    return new
