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
) -> Path:
    """Legacy VTK ASCII with every float written exactly (repr round-trips)."""
    lines: List[str] = ["# vtk DataFile Version 3.0", "tetray test mesh", "ASCII", "DATASET UNSTRUCTURED_GRID"]
    lines.append(f"POINTS {len(points)} double")
    lines += [" ".join(repr(float(c)) for c in p) for p in points]
    lines.append(f"CELLS {len(cells)} {5 * len(cells)}")
    lines += ["4 " + " ".join(str(int(v)) for v in c) for c in cells]
    lines.append(f"CELL_TYPES {len(cells)}")
    lines += ["10"] * len(cells)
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
