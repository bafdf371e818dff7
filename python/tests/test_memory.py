"""No memory growth over repeated renders (images, meshes, errors and callbacks are all released)."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

import tetray
from conftest import rss_bytes

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")


def one_round(small, points, cells, density, i):
    image = tetray.render(small, size=(256, 256), progress=lambda d, t: None)  # 1 MiB of float pixels
    assert image.stats["failed_rays"] == 0
    image.to_png()
    mesh = tetray.Mesh(points, cells, point_data={"density": density})  # Prep I again
    mesh.add_field("i", np.full(mesh.n_points, float(i)))
    try:
        tetray.render(mesh, "nope", size=8)
    except ValueError:
        pass


def test_rss_stays_bounded_over_100_renders(small):
    points, cells, density = small.points, small.cells, small.field("density")
    for i in range(10):  # warm up: allocator pools, rayon's threads, lazily loaded code
        one_round(small, points, cells, density, i)
    gc.collect()
    before = rss_bytes()
    for i in range(100):
        one_round(small, points, cells, density, i)
    gc.collect()
    growth = rss_bytes() - before
    # A leaked image alone would be 1 MiB per round (100 MiB in all).
    assert growth < 24 * 2**20, f"RSS grew by {growth / 2**20:.1f} MiB over 100 renders"
