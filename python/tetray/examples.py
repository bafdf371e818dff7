"""Example datasets, one call away: the seed paper's NASA grids and the other meshes tetray is tested on.

``load(name)`` (or ``load_blunt_fin()`` and the like, one per dataset) downloads a dataset's files from
the public repositories they come from the first time, checks their sha256, keeps them in the user's
cache directory and reads them into a :class:`tetray.Mesh` (a PLOT3D grid with its solution), as
``pyvista.examples`` does. Downloads go through pooch.

>>> import tetray.examples
>>> tetray.examples.names()[:3]
['blunt_fin', 'combustion_chamber', 'lox_post']
>>> fin = tetray.examples.dataset("blunt_fin")
>>> fin.scalar, fin.q, round(fin.size / 1e6, 1)
('density', 'blunt_fin/bluntfinq.bin', 1.3)
>>> mesh = tetray.examples.load("blunt_fin")                    # doctest: +SKIP
>>> image = tetray.render(mesh, fin.scalar, size=256)            # doctest: +SKIP

The registry is the one ``tetray fetch`` reads (``tetray fetch --list`` shows it), compiled into the
native module, and so is the cache: files fetched from Python open on the command line as
``example:NAME`` and the other way round. Environment variables:

- ``TETRAY_DATA_DIR``: the cache directory (default: pooch's ``os_cache("tetray")``, e.g.
  ``~/.cache/tetray`` on Linux).
- ``TETRAY_DATA_URL``: a base URL that replaces the upstream ones (a mirror, or a test server): a file
  ``blunt_fin/bluntfinq.bin`` comes from ``$TETRAY_DATA_URL/blunt_fin/bluntfinq.bin``.
- ``TETRAY_DATA_REGISTRY``: a registry file in the form of ``datasets.json`` to use instead of the
  built-in one.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

from . import _tetray
from ._mesh import Mesh, read


class FetchError(OSError):
    """A dataset file could not be downloaded: an HTTP error, a connection that failed or broke off, or
    bytes whose sha256 is not the registered one. Nothing is left in the cache for that file. The message
    names the dataset, the file, the URL and what went wrong."""


FetchError.__module__ = "tetray.examples"


@dataclass(frozen=True)
class DataFile:
    """One file of a dataset: its name in the cache, the URL it comes from, its size and sha256."""

    name: str
    url: str
    size: int
    sha256: str


@dataclass(frozen=True)
class Dataset:
    """A dataset of the registry: its files, the one to read as the mesh, its PLOT3D solution ``q`` (or
    None) and a field worth rendering (``scalar``)."""

    name: str
    description: str
    mesh: str
    q: Optional[str]
    scalar: Optional[str]
    files: Tuple[DataFile, ...]

    @property
    def size(self) -> int:
        """Bytes of all its files."""
        return sum(f.size for f in self.files)


@dataclass(frozen=True)
class LocalDataset:
    """A dataset's files in the cache: ``mesh`` and ``q`` to read, every file in ``files``."""

    name: str
    mesh: Path
    q: Optional[Path]
    scalar: Optional[str]
    files: Tuple[Path, ...]


def datasets() -> List[Dataset]:
    """Every dataset of the registry, in its order."""
    try:
        document = json.loads(_tetray.datasets())
    except ValueError as e:  # a bad $TETRAY_DATA_REGISTRY: the message names the file and the place in it
        raise ValueError(str(e)) from None
    return [
        Dataset(
            name=d["name"],
            description=d["description"],
            mesh=d["mesh"],
            q=d.get("q"),
            scalar=d.get("scalar"),
            files=tuple(DataFile(f["name"], f["url"], f["size"], f["sha256"]) for f in d["files"]),
        )
        for d in document["datasets"]
    ]


def names() -> List[str]:
    """The datasets' names, for :func:`load` and ``tetray fetch`` (``example:NAME`` on the command line)."""
    return [d.name for d in datasets()]


def dataset(name: str) -> Dataset:
    """The registry's entry for ``name``; a ValueError lists the names there are.

    >>> tetray.examples.dataset("lox_post").scalar
    'velocity_magnitude'
    >>> tetray.examples.dataset("nasa")
    Traceback (most recent call last):
    ...
    ValueError: no dataset named 'nasa'; the datasets are: blunt_fin, combustion_chamber, lox_post, ...
    """
    every = datasets()
    for d in every:
        if d.name == name:
            return d
    raise ValueError(f"no dataset named {name!r}; the datasets are: {', '.join(d.name for d in every)}")


def cache_dir() -> Path:
    """Where the files are kept: ``$TETRAY_DATA_DIR``, else pooch's ``os_cache("tetray")`` (the command
    line's cache too)."""
    return Path(_tetray.data_dir())


def _downloader(progress: Optional[bool]):
    import pooch

    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        try:
            import tqdm  # noqa: F401  (pooch's progress bar)
        except ImportError:
            progress = False
    # requests' (connect, read) timeouts: a server that stalls fails the download instead of hanging.
    return pooch.HTTPDownloader(progressbar=bool(progress), timeout=(30, 60))


def fetch(name: str, progress: Optional[bool] = None) -> LocalDataset:
    """Makes sure every file of dataset ``name`` is in the cache with its registered sha256, downloading
    those that are missing or differ, and returns their paths. ``progress`` shows a progress bar (needs
    tqdm); None shows one when stderr is a terminal. Raises :class:`FetchError`.
    """
    import pooch
    import requests

    entry = dataset(name)
    base = os.environ.get("TETRAY_DATA_URL", "").strip()
    root = cache_dir()
    store = pooch.create(
        path=root,
        base_url=base.rstrip("/") + "/" if base else "",
        registry={f.name: f"sha256:{f.sha256}" for f in entry.files},
        urls={} if base else {f.name: f.url for f in entry.files},
        retry_if_failed=0,
    )
    downloader = _downloader(progress)
    for f in entry.files:
        url = store.get_url(f.name)
        try:
            store.fetch(f.name, downloader=downloader)
        except ValueError as e:  # pooch's hash check
            raise FetchError(f"{name}: {f.name} downloaded from {url} is not the registered file: {e}; nothing was stored") from e
        except (requests.RequestException, OSError) as e:
            raise FetchError(f"{name}: cannot download {f.name} from {url}: {e}") from e
    local = lambda file: root.joinpath(*file.split("/"))  # noqa: E731
    return LocalDataset(
        name=name,
        mesh=local(entry.mesh),
        q=None if entry.q is None else local(entry.q),
        scalar=entry.scalar,
        files=tuple(local(f.name) for f in entry.files),
    )


def load(name: str, reorder: bool = True, progress: Optional[bool] = None) -> Mesh:
    """Dataset ``name`` as a :class:`tetray.Mesh`: :func:`fetch`, then :func:`tetray.read` of its mesh
    with its PLOT3D solution. Its suggested field is ``dataset(name).scalar``."""
    local = fetch(name, progress=progress)
    return read(local.mesh, q=local.q, reorder=reorder)


def _loader(entry: Dataset) -> Callable[..., Mesh]:
    def loader(reorder: bool = True, progress: Optional[bool] = None) -> Mesh:
        return load(entry.name, reorder=reorder, progress=progress)

    loader.__name__ = loader.__qualname__ = f"load_{entry.name}"
    loader.__module__ = __name__
    field = f" Render its ``{entry.scalar}``." if entry.scalar else ""
    size = f"{entry.size / 1e6:.1f} MB" if entry.size >= 100_000 else f"{entry.size / 1e3:.0f} kB"
    loader.__doc__ = f"{entry.description} ({size} to download once).{field} ``load({entry.name!r})``."
    return loader


# One load_NAME() per dataset of the registry, so that the names complete in an editor or notebook. A
# broken $TETRAY_DATA_REGISTRY must not break `import tetray`: its error comes with the first call.
try:
    _LOADERS: Dict[str, Callable[..., Mesh]] = {f"load_{d.name}": _loader(d) for d in datasets()}
except ValueError:
    _LOADERS = {}
globals().update(_LOADERS)



def __getattr__(attribute: str) -> Callable[..., Mesh]:
    """``load_NAME`` for a dataset of the registry in force now (``$TETRAY_DATA_REGISTRY`` may have changed
    since the import)."""
    if attribute.startswith("load_"):
        for d in datasets():
            if d.name == attribute[len("load_"):]:
                return _loader(d)
    raise AttributeError(f"module {__name__!r} has no attribute {attribute!r}")


__all__ = ["DataFile", "Dataset", "FetchError", "LocalDataset", "cache_dir", "dataset", "datasets", "fetch", "load", "names", *_LOADERS]
