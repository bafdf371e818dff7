"""Shared fixtures: small meshes, the CLI binary, the shared datasets, a legacy VTK writer."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np
import pytest

import tetray

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"


def cli_binary() -> Path:
    if os.environ.get("TETRAY_CLI"):
        return Path(os.environ["TETRAY_CLI"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    return target / "release" / "tetray"


@pytest.fixture(scope="session")
def cli() -> Path:
    path = cli_binary()
    if not path.exists():
        pytest.skip(f"the CLI binary {path} is not built: run `cargo build --release -p tetray-cli` (run_tests.sh does)")
    return path


def run_cli(cli: Path, args: Sequence[str], tmp_path: Path, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli), *map(str, args)], cwd=tmp_path, capture_output=True, text=True, check=check)


def cli_image(cli: Path, tmp_path: Path, args: Sequence[str]) -> np.ndarray:
    """Renders with `tetray render ARGS` and returns its --float-output."""
    out = tmp_path / "cli.npy"
    run_cli(cli, ["render", *args, "-o", tmp_path / "cli.png", "--float-output", out, "-q"], tmp_path)
    return np.load(out)


def cli_error(cli: Path, tmp_path: Path, args: Sequence[str]) -> str:
    """The message of a failing CLI run (`tetray: error: MESSAGE` on stderr's first line)."""
    r = run_cli(cli, args, tmp_path, check=False)
    assert r.returncode != 0, r
    errors = [line for line in r.stderr.splitlines() if line.startswith("tetray: error: ")]
    assert errors, r.stderr
    return errors[0][len("tetray: error: "):]


def shared(*parts: str) -> Path:
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (the shared datasets live in ../shared/data beside the repository)")
    return path


@pytest.fixture(scope="session")
def small() -> tetray.Mesh:
    """A small curvilinear tet mesh (the default dataset at 12x10x8 points: 3465 tets), points in float32."""
    base = tetray.Mesh.default_dataset(dims=(12, 10, 8))
    points = base.points.astype(np.float32).astype(np.float64)  # every dtype below holds these exactly
    return tetray.Mesh(points, base.cells, point_data=base.point_data)


@pytest.fixture(scope="session")
def big() -> tetray.Mesh:
    """The default dataset (about 200 000 tets), for renders that must take a while."""
    return tetray.Mesh.default_dataset()


def write_vtk(
    path: Path,
    points: np.ndarray,
    cells: np.ndarray,
    point_data: Optional[Dict[str, np.ndarray]] = None,
    cell_data: Optional[Dict[str, np.ndarray]] = None,
    celltypes: Optional[Sequence[int]] = None,
) -> Path:
    """Legacy VTK ASCII with every float written exactly (repr round-trips); ``cells`` are tetrahedra,
    or with ``celltypes`` (VTK's type codes) node lists of any length."""
    lines: List[str] = ["# vtk DataFile Version 3.0", "tetray test mesh", "ASCII", "DATASET UNSTRUCTURED_GRID"]
    lines.append(f"POINTS {len(points)} double")
    lines += [" ".join(repr(float(c)) for c in p) for p in points]
    lines.append(f"CELLS {len(cells)} {sum(len(c) + 1 for c in cells)}")
    lines += [f"{len(c)} " + " ".join(str(int(v)) for v in c) for c in cells]
    lines.append(f"CELL_TYPES {len(cells)}")
    lines += [str(int(t)) for t in celltypes] if celltypes is not None else ["10"] * len(cells)
    for keyword, data in (("POINT_DATA", point_data), ("CELL_DATA", cell_data)):
        if not data:
            continue
        n = len(next(iter(data.values())))
        lines.append(f"{keyword} {n}")
        for name, values in data.items():
            values = np.asarray(values, dtype=np.float64)
            if values.ndim == 2:
                lines.append(f"VECTORS {name} double")
                lines += [" ".join(repr(float(c)) for c in v) for v in values]
            else:
                lines += [f"SCALARS {name} double 1", "LOOKUP_TABLE default"]
                lines += [repr(float(v)) for v in values]
    path.write_text("\n".join(lines) + "\n")
    return path


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


# VTK cell type codes used by the mixed mesh.
VTK_TRIANGLE, VTK_TETRA, VTK_VOXEL, VTK_HEXAHEDRON, VTK_WEDGE, VTK_PYRAMID, VTK_QUADRATIC_TETRA = 5, 10, 11, 12, 13, 14, 24


def mixed_cells():
    """A conforming mesh of every linear cell kind, as VTK lists them: a perturbed 4x3x3 block of cells
    that are hexahedra, voxels, pairs of wedges or six pyramids about a centre point, capped by a row of
    tetrahedra (three of them quadratic), pyramids and one hexahedron collapsed onto its apex, plus a
    triangle (skipped). Returns ``(points, cells, celltypes, point_data, cell_data)`` with ``cells`` a
    list of node lists."""
    nx, ny, nz = 5, 4, 4
    rng = np.random.default_rng(17)
    points = [[i, j, k] for k in range(nz) for j in range(ny) for i in range(nx)]  # id i + nx (j + ny k)
    points = (np.array(points, dtype=np.float64) + rng.uniform(-0.15, 0.15, (len(points), 3))).tolist()

    def at(i, j, k):
        return i + nx * (j + ny * k)

    def add_point(p):
        points.append([float(c) for c in p])
        return len(points) - 1

    cells, types = [], []
    for k in range(nz - 1):
        for j in range(ny - 1):
            for i in range(nx - 1):
                c = {(dx, dy, dz): at(i + dx, j + dy, k + dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)}
                hexahedron = [c[0, 0, 0], c[1, 0, 0], c[1, 1, 0], c[0, 1, 0], c[0, 0, 1], c[1, 0, 1], c[1, 1, 1], c[0, 1, 1]]
                kind = (i + 2 * j + 3 * k) % 4
                if kind == 0:
                    cells.append(hexahedron), types.append(VTK_HEXAHEDRON)
                elif kind == 1:
                    cells.append([hexahedron[v] for v in (0, 1, 3, 2, 4, 5, 7, 6)]), types.append(VTK_VOXEL)
                elif kind == 2:
                    # Cut along the diagonal through the smallest id (c[0, 0, 0]): the neighbours' cut.
                    for a, b in ((1, 2), (2, 3)):
                        cells.append([hexahedron[0], hexahedron[a], hexahedron[b], hexahedron[4], hexahedron[4 + a], hexahedron[4 + b]])
                        types.append(VTK_WEDGE)
                else:
                    centre = add_point(np.mean([points[v] for v in hexahedron], axis=0))
                    for face in ((0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (3, 2, 6, 7), (0, 3, 7, 4), (1, 5, 6, 2)):
                        cells.append([hexahedron[v] for v in face] + [centre]), types.append(VTK_PYRAMID)
    for j in range(ny - 1):
        for i in range(nx - 1):
            quad = [at(i, j, nz - 1), at(i + 1, j, nz - 1), at(i + 1, j + 1, nz - 1), at(i, j + 1, nz - 1)]
            apex = add_point(np.mean([points[v] for v in quad], axis=0) + [0, 0, 0.7])
            kind = (i + j) % 4
            if kind == 0:
                cells.append(quad + [apex]), types.append(VTK_PYRAMID)
            elif kind == 1 and (i, j) == (1, 0):
                cells.append(quad + [apex] * 4), types.append(VTK_HEXAHEDRON)  # collapsed: a pyramid
            else:
                first = quad[0]  # the smallest id of the quad: the rule's diagonal is first-quad[2]
                for a, b in ((1, 2), (2, 3)):
                    tet = [first, quad[a], quad[b], apex]
                    if kind == 3 and a == 1:
                        mids = [add_point(np.mean([points[tet[x]], points[tet[y]]], axis=0)) for x, y in ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))]
                        cells.append(tet + mids), types.append(VTK_QUADRATIC_TETRA)
                    else:
                        cells.append(tet), types.append(VTK_TETRA)
    cells.append([0, 1, nx]), types.append(VTK_TRIANGLE)
    points = np.array(points)
    point_data = {
        "density": np.sin(points[:, 0]) * np.cos(points[:, 1]) + points[:, 2] / 4,
        "flow": np.column_stack([points[:, 1], -points[:, 0], points[:, 2] ** 2]),
    }
    cell_data = {"part": np.arange(len(cells), dtype=np.float64) % 5}
    return points, cells, types, point_data, cell_data
