"""Time series and animations: tetray.read_series (lazy steps) and tetray.animate (PNG frames, APNG, GIF,
MP4), read back."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import tetray
from conftest import write_vtk

PIL = pytest.importorskip("PIL.Image", reason="Pillow (matplotlib's dependency) decodes the APNG and GIF frames")


def _two_steps(tmp_path: Path, small: tetray.Mesh) -> str:
    """Two steps of a field on a fixed mesh, step 1's range twice step 0's; returns the glob."""
    p = small.points
    write_vtk(tmp_path / "run_0.vtk", p, small.cells, point_data={"heat": p[:, 0] ** 2 + p[:, 1]})
    write_vtk(tmp_path / "run_1.vtk", p, small.cells, point_data={"heat": 2.0 * (p[:, 1] ** 2 + p[:, 2])})
    return str(tmp_path / "run_*.vtk")


def _frames(path: Path):
    """Every frame of an animated PNG or GIF as (height, width, 4) uint8."""
    out = []
    with PIL.open(path) as im:
        for k in range(getattr(im, "n_frames", 1)):
            im.seek(k)
            out.append(np.asarray(im.convert("RGBA")))
    return out


def _png(path: Path) -> np.ndarray:
    with PIL.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def test_series_lists_steps_and_reads_them_lazily(tmp_path, small):
    series = tetray.read_series(_two_steps(tmp_path, small))
    assert len(series) == 2 and len(series.times) == 2 and len(series.labels) == 2
    assert [Path(f[0]).name for f in series.files] == ["run_0.vtk", "run_1.vtk"]
    step = series[1]
    assert isinstance(step, tetray.Mesh) and step.n_cells == small.n_cells
    np.testing.assert_array_equal(step.field("heat"), 2.0 * (small.points[:, 1] ** 2 + small.points[:, 2]))
    np.testing.assert_array_equal(series[-2].field("heat"), series[0].field("heat"))
    with pytest.raises(IndexError, match="2 steps"):
        series[2]
    assert [m.n_points for m in series] == [small.n_points] * 2
    lo, hi = series.field_range("heat")
    both = np.concatenate([series[0].field("heat"), series[1].field("heat")])
    assert (lo, hi) == (both.min(), both.max())


def test_an_orbit_into_apng_and_gif_holds_the_png_frames(tmp_path, small):
    pngs = tetray.animate(small, "density", tmp_path / "o.png", frames=3, size=(40, 30), progress=False)
    assert [Path(p).name for p in pngs] == ["o_000.png", "o_001.png", "o_002.png"]
    frames = [_png(Path(p)) for p in pngs]
    assert not np.array_equal(frames[0], frames[1]), "the orbit turns"
    (apng,) = tetray.animate(small, "density", tmp_path / "o.apng", frames=3, size=(40, 30), progress=False)
    decoded = _frames(Path(apng))
    assert len(decoded) == 3
    for k, (a, b) in enumerate(zip(decoded, frames)):
        assert a.shape == (30, 40, 4)
        np.testing.assert_array_equal(a, b, err_msg=f"APNG frame {k}")
    (gif,) = tetray.animate(small, "density", tmp_path / "o.gif", frames=3, size=(40, 30), progress=False)
    decoded = _frames(Path(gif))
    assert len(decoded) == 3
    for k, (a, b) in enumerate(zip(decoded, frames)):
        assert a.shape == (30, 40, 4)
        assert np.abs(a[..., :3].astype(int) - b[..., :3]).mean() < 3.0, f"GIF frame {k}"
    # Frame 1 is the image tetray.render makes of that view (azimuth 30 + 120) with tetray's transfer
    # function, made once.
    tf, chosen = tetray._tetray.default_transfer(small._native, "density", None, None)
    camera = tetray.Camera.orbit(small, azimuth=150.0)
    image = tetray.render(small, "density", camera, tetray.TransferFunction._wrap(tf), size=(40, 30), range=chosen)
    np.testing.assert_array_equal(frames[1], image.to_rgba8())
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["o.apng", "o.gif", "o_000.png", "o_001.png", "o_002.png"]


def _boxes(data: bytes, start: int = 0, end: int = -1):
    """The (type, payload start, payload end) of the ISO BMFF boxes in data[start:end]."""
    end = len(data) if end < 0 else end
    out = []
    while start + 8 <= end:
        size, kind = struct.unpack(">I4s", data[start : start + 8])
        assert size >= 8 and start + size <= end, f"box {kind!r} at {start}: size {size}"
        out.append((kind.decode(), start + 8, start + size))
        start += size
    return out


def test_an_mp4_has_one_h264_track_with_every_frame(tmp_path, small):
    (mp4,) = tetray.animate(small, "density", tmp_path / "o.mp4", frames=3, size=(40, 30), progress=False)
    data = Path(mp4).read_bytes()
    top = {kind: (a, b) for kind, a, b in _boxes(data)}
    assert {"ftyp", "moov", "mdat"} <= set(top)
    traks = [(a, b) for kind, a, b in _boxes(data, *top["moov"]) if kind == "trak"]
    assert len(traks) == 1

    def find(path, span):
        for kind, a, b in _boxes(data, *span):
            if kind == path[0]:
                return (a, b) if len(path) == 1 else find(path[1:], (a, b))
        raise AssertionError(f"no {path[0]} box")

    stbl = find(["mdia", "minf", "stbl"], traks[0])
    stsd = find(["stsd"], stbl)
    # stsd: version/flags, entry count, then the avc1 sample entry (78 bytes) holding avcC.
    avc1 = _boxes(data, stsd[0] + 8, stsd[1])[0]
    assert avc1[0] == "avc1"
    assert any(kind == "avcC" for kind, _, _ in _boxes(data, avc1[1] + 78, avc1[2]))
    stsz = find(["stsz"], stbl)
    sample_size, count = struct.unpack(">II", data[stsz[0] + 4 : stsz[0] + 12])
    assert count == 3


def test_a_series_animates_over_the_range_of_all_steps(tmp_path, small):
    series = tetray.read_series(_two_steps(tmp_path, small))
    tf = tetray.TransferFunction([[0, 0, 0, 1], [0.5, 0, 1, 0], [1, 1, 0, 0]], [[0, 0], [0.5, 0.6], [1, 1.2]])
    fixed = tetray.animate(series, "heat", tmp_path / "s.png", transfer_function=tf, size=24, progress=False)
    per = tetray.animate(
        series, "heat", tmp_path / "p.png", transfer_function=tf, size=24, range_per_step=True, progress=False
    )
    overall = series.field_range("heat")
    camera = tetray.Camera.orbit(series[0])
    for k in range(2):
        alone = tetray.render(series[k], "heat", camera, tf, size=24, range=overall).to_rgba8()
        own = tetray.render(series[k], "heat", camera, tf, size=24).to_rgba8()
        np.testing.assert_array_equal(_png(Path(fixed[k])), alone, err_msg=f"step {k} over all steps' range")
        np.testing.assert_array_equal(_png(Path(per[k])), own, err_msg=f"step {k} over its own range")
    assert not np.array_equal(_png(Path(fixed[0])), _png(Path(per[0])))


def test_a_failing_animation_leaves_no_file(tmp_path, small):
    p = small.points
    write_vtk(tmp_path / "run_0.vtk", p, small.cells, point_data={"heat": p[:, 0]})
    write_vtk(tmp_path / "run_1.vtk", p, small.cells, point_data={"other": p[:, 0]})
    series = tetray.read_series(str(tmp_path / "run_*.vtk"))
    with pytest.raises(ValueError, match="heat"):
        tetray.animate(series, "heat", tmp_path / "x.gif", size=16, progress=False)
    # Failing at the second frame, once the first is in the file: the file is discarded.
    tf = tetray.TransferFunction.default()
    with pytest.raises(ValueError, match="heat"):
        tetray.animate(series, "heat", tmp_path / "x.gif", size=16, transfer_function=tf, range_per_step=True, progress=False)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["run_0.vtk", "run_1.vtk"]
    with pytest.raises(ValueError, match="unknown image format"):
        tetray.animate(small, "density", tmp_path / "x.avi")
    with pytest.raises(TypeError, match="Series"):
        tetray.animate(small, "density", tmp_path / "x.gif", steps=[0])
