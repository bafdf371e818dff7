"""The examples run: the orbit script (or its graceful skip) and the notebook's code, small."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import SHARED_DATA

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BLUNT_FIN = SHARED_DATA / "blunt_fin"


def test_orbit_script(tmp_path):
    pytest.importorskip("matplotlib", reason="the example needs matplotlib")
    out = tmp_path / "orbit.png"
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / "orbit.py"), "--frames", "2", "--size", "48", "--output", str(out)],
        capture_output=True, text=True, cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert r.returncode == 0, r.stderr
    if not (BLUNT_FIN / "bluntfinxyz.bin").exists():
        assert "skipping" in r.stdout
        pytest.skip(f"{BLUNT_FIN} is absent: the script skipped as it should")
    assert f"wrote {out}" in r.stdout and "0 failed rays" in r.stdout
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_orbit_script_skips_without_data(tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLES / "orbit.py"), "--data", str(tmp_path / "none")], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("skipping: the Blunt Fin data")


def test_notebook_is_clean_and_runs(tmp_path, monkeypatch):
    nb = json.loads((EXAMPLES / "orbit.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(c["outputs"] == [] and c["execution_count"] is None for c in code), "check the notebook in without outputs"
    pytest.importorskip("matplotlib", reason="the notebook needs matplotlib")
    if not (BLUNT_FIN / "bluntfinxyz.bin").exists():
        pytest.skip(f"{BLUNT_FIN} is absent")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for i, cell in enumerate(code):
        source = "".join(cell["source"])
        if i == 0:
            assert 'DATA = Path("../../../shared/data/blunt_fin")' in source and "FRAMES, SIZE = 8, 320" in source
            source = source.replace('Path("../../../shared/data/blunt_fin")', repr(str(BLUNT_FIN)).join(["Path(", ")"]))
            source = source.replace("FRAMES, SIZE = 8, 320", "FRAMES, SIZE = 2, 40")
        exec(compile(source, f"orbit.ipynb cell {i}", "exec"), namespace)
    plt.close("all")
    assert (tmp_path / "blunt_fin_orbit.png").exists() and (tmp_path / "blunt_fin.npy").exists()
    assert namespace["image"].stats["failed_rays"] == 0 and len(namespace["images"]) == 2
