"""Rendering: arguments, images, files, statistics."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import tetray

STATS_KEYS = {
    "width", "height", "points", "tets", "read_s", "connectivity_s", "prep2_s", "ray_casting_s", "rays",
    "active_pixels", "cell_steps", "steps_per_second_per_core", "tie_rays", "exact_rays", "planar_rays",
    "failed_rays", "nan_segments", "visible_boundary_faces", "entries", "frame_bytes", "bytes_per_tet",
    "peak_rss_bytes", "threads", "integrator", "scalar", "range", "unit_distance",
}


def test_image_and_stats(small):
    image = tetray.render(small, size=(40, 30))
    assert image.rgba.shape == (30, 40, 4) and image.rgba.dtype == np.float32
    assert (image.width, image.height) == (40, 30)
    assert image.rgba.flags.writeable and image.rgba.flags.c_contiguous
    assert STATS_KEYS <= set(image.stats)
    s = image.stats
    assert s["rays"] == 1200 and 0 < s["active_pixels"] <= 1200 and s["failed_rays"] == 0
    assert s["scalar"] == "density" and s["integrator"] == "exact" and s["threads"] == tetray.num_threads()
    lo, hi = s["range"]
    density = small.field("density")
    assert (lo, hi) == (density.min(), density.max())
    assert s["unit_distance"] == small.diagonal / 100
    assert np.all(image.alpha >= 0) and np.all(image.alpha <= 1)
    assert np.all(image.rgba[..., :3] <= image.alpha[..., None] + 1e-6)  # premultiplied
    assert repr(image) == f"<tetray.Image: 40x30, {s['active_pixels']} active pixels>"
    assert np.asarray(image) is image.rgba


def test_same_inputs_same_image_and_independent_options(small):
    a = tetray.render(small, size=33)
    b = tetray.render(small, size=(33, 33), progressive=True)
    np.testing.assert_array_equal(a.rgba, b.rgba)
    c = tetray.render(small, "radius", size=33)
    assert not np.array_equal(a.rgba, c.rgba)
    d = tetray.render(small, size=33, integrator="bunyk")
    assert d.stats["integrator"] == "bunyk" and not np.array_equal(a.rgba, d.rgba)
    e = tetray.render(small, size=33, early_termination=0.2)
    assert e.stats["cell_steps"] < a.stats["cell_steps"]


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(size=0), ValueError, "image size 0x0 must be at least 1x1 and at most 32768x32768"),
        (dict(size=(10, 40000)), ValueError, "image size 10x40000 must be"),
        (dict(size="big"), ValueError, "size must be"),
        (dict(integrator="fast"), ValueError, "integrator must be 'exact', 'bunyk' or 'mip', not 'fast'"),
        (dict(early_termination=1.5), ValueError, r"early_termination 1.5 must be in \(0, 1\]"),
        (dict(range=(2.0, 1.0)), ValueError, r"scalar range \[2, 1\] must be finite with low < high"),
        (dict(unit_distance=-1), ValueError, "opacity unit distance -1 must be finite and > 0"),
        (dict(scalar="nope"), ValueError, "no field named 'nope'; the mesh has density, radius"),
        (dict(progress="yes"), TypeError, "progress must be"),
        (dict(integrator="mip", isosurfaces=0.3), ValueError, "they do not combine with integrator 'mip'"),
        (dict(isosurfaces=[(0.3, (2, 0, 0))]), ValueError, r"isosurface colour \[2.0, 0.0, 0.0\] must have components in \[0, 1\]"),
        (dict(isosurfaces=[(0.3, (1, 0, 0), 1.5)]), ValueError, r"isosurface opacity 1.5 must be in \[0, 1\]"),
        (dict(isosurfaces=[(0.3, (1, 0, 0), 1, 2)]), ValueError, "an isosurface is value"),
        (dict(clip_planes=[((0, 0, 0), (0, 0, 0))]), ValueError, "has a zero normal"),
        (dict(clip_planes=[(0, 0, 0)]), ValueError, r"a clip plane is \(point, normal\)"),
        (dict(normals="phong"), ValueError, "normals must be 'smooth' or 'flat', not 'phong'"),
        (dict(degenerate_fix="blur"), ValueError, "degenerate_fix must be 'none', 'average' or 'supersample', not 'blur'"),
    ],
)
def test_bad_arguments(small, kwargs, error, message):
    with pytest.raises(error, match=message):
        tetray.render(small, **kwargs)


def test_mesh_without_fields_and_field_without_range():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    mesh = tetray.Mesh(points, [[0, 1, 2, 3]])
    # As on the command line: the shape as a uniform medium, with a note.
    with pytest.warns(UserWarning, match="the mesh has no field: rendering its shape as a uniform medium"):
        image = tetray.render(mesh, size=4)
    assert image.rgba[..., 3].max() > 0.1
    with pytest.raises(ValueError, match="the mesh has no scalar field to render"):
        tetray.render(mesh, "density", size=4)
    constant = tetray.Mesh(points, [[0, 1, 2, 3]], point_data={"material": [3.0] * 4})
    image = tetray.render(constant, size=4)
    assert image.stats["scalar"] == "material" and image.rgba[..., 3].max() > 0.1
    mesh = tetray.Mesh(points, [[0, 1, 2, 3]], point_data={"n": [np.nan] * 4})
    with pytest.raises(ValueError, match="field 'n' has no finite values, so it has no range"):
        tetray.render(mesh, size=4)
    image = tetray.render(mesh, size=4, range=(0, 1))
    assert image.stats["nan_segments"] > 0 and not image.rgba.any()
    with pytest.raises(TypeError, match="mesh must be a tetray.Mesh"):
        tetray.render(points)


def test_save_formats(small, tmp_path):
    image = tetray.render(small, size=(24, 16))
    image.save(tmp_path / "a.npy")
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), image.rgba)
    image.save(tmp_path / "a.PNG", background="transparent")
    assert (tmp_path / "a.PNG").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image.save(tmp_path / "a.pfm")
    data = (tmp_path / "a.pfm").read_bytes()
    assert data.startswith(b"PF\n24 16\n-1.0\n")
    body = np.frombuffer(data[len(b"PF\n24 16\n-1.0\n"):], dtype="<f4").reshape(16, 24, 3)
    np.testing.assert_array_equal(body[::-1], image.rgba[..., :3])
    with pytest.raises(OSError, match="unknown image format; use .png, .npy or .pfm"):
        image.save(tmp_path / "a.bmp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.PNG", "a.npy", "a.pfm"]  # nothing half-written
    with pytest.raises(ValueError, match=r"background '2,0,0' must have components in \[0, 1\]"):
        image.save(tmp_path / "b.png", background=(2, 0, 0))


def test_rgba8_and_png_agree(small):
    image = tetray.render(small, size=(20, 12))
    assert image._repr_png_() == image.to_png(tetray.DEFAULT_BACKGROUND)
    for background in ((0, 0, 0), (1, 1, 1), "transparent", "0.2,0.4,0.6"):
        pixels = image.to_rgba8(background)
        assert pixels.shape == (12, 20, 4) and pixels.dtype == np.uint8
        png = image.to_png(background)
        assert struct.unpack(">II", png[16:24]) == (20, 12)
    opaque = image.to_rgba8((1, 1, 1))
    assert np.all(opaque[..., 3] == 255)
    expected = np.floor(np.clip(image.rgba[..., :3] + (1 - np.clip(image.alpha, 0, 1))[..., None], 0, 1) * 255 + 0.5)
    np.testing.assert_allclose(opaque[..., :3], expected, atol=1)


def test_image_from_an_array_saves_like_a_render(small, tmp_path):
    image = tetray.render(small, size=8)
    copy = tetray.Image(image.rgba.astype(np.float64))
    assert copy.to_png() == image.to_png()
    with pytest.raises(ValueError, match="rgba must have shape"):
        tetray.Image(np.zeros((4, 4)))


def test_cameras(small):
    cam = tetray.Camera.orbit(small)
    assert cam == tetray.Camera.orbit(small, 30, 20, 0, 1, False, 30)
    assert tetray.render(small, camera=cam, size=16).rgba.tobytes() == tetray.render(small, size=16).rgba.tobytes()
    same = tetray.Camera(cam.position, cam.focal_point, cam.view_up, view_angle=cam.view_angle)
    assert same.position == cam.position and same.projection == "perspective"
    ortho = tetray.Camera.orbit(small, orthographic=True, zoom=2)
    assert ortho.projection == "orthographic" and ortho.view_angle is None
    assert ortho.parallel_scale == pytest.approx(small.diagonal / 4)
    assert tetray.Camera.orbit(small.bounds) == cam
    right, up, forward = cam.basis()
    assert abs(np.dot(right, up)) < 1e-12 and abs(np.dot(up, forward)) < 1e-12
    frames = tetray.Camera.orbit_frames(small, 4)
    assert frames[0] == cam and frames[2] == tetray.Camera.orbit(small, azimuth=210)
    assert "view_angle=30" in repr(cam)
    for kwargs, message in [
        (dict(view_angle=180), "view angle 180 degrees must be in \\(0, 180\\)"),
        (dict(zoom=-1), "zoom -1 must be finite and > 0"),
        (dict(azimuth=float("nan")), "camera angle has a non-finite component"),
    ]:
        with pytest.raises(ValueError, match=message):
            tetray.Camera.orbit(small, **kwargs)
    with pytest.raises(ValueError, match="the camera position and focal point are the same point"):
        tetray.Camera.look_at((1, 2, 3), (1, 2, 3))
    with pytest.raises(ValueError, match="the view-up vector is zero or parallel to the view direction"):
        tetray.Camera.look_at((0, 0, 1), (0, 0, 0), view_up=(0, 0, 2))
    with pytest.raises(ValueError, match="not both"):
        tetray.Camera.look_at((0, 0, 1), (0, 0, 0), view_angle=20, parallel_scale=1)
    with pytest.raises(ValueError, match="position must be three numbers"):
        tetray.Camera.look_at((0, 1), (0, 0, 0))


def test_normals_are_smooth_by_default_and_flat_on_request(small):
    value = float(np.mean(small.field("radius")))
    default = tetray.render(small, "radius", size=24, isosurfaces=value, shade=True)
    smooth = tetray.render(small, "radius", size=24, isosurfaces=value, shade=True, normals="smooth")
    flat = tetray.render(small, "radius", size=24, isosurfaces=value, shade=True, normals="flat")
    np.testing.assert_array_equal(default.rgba, smooth.rgba)
    assert not np.array_equal(smooth.rgba, flat.rgba)
    state = {"tetray_state": 1, "camera": {"position": [0, 0, 5], "focal_point": [0, 0, 0]}}
    with pytest.raises(TypeError, match="state fixes normals"):
        tetray.render(small, state=state, normals="flat")


def test_the_gpu_backend_renders_the_cpus_image(small):
    """backend="gpu" (the walk on the machine's GPU adapter: Mesa's lavapipe in CI) gives the CPU's image
    within 1e-4, exact and MIP, and says in the statistics how many pixels went back to the CPU."""
    for integrator in ("exact", "mip"):
        cpu = tetray.render(small, size=(40, 30), integrator=integrator)
        gpu = tetray.render(small, size=(40, 30), integrator=integrator, backend="gpu")
        assert np.abs(cpu.rgba - gpu.rgba).max() <= 1e-4
        assert cpu.rgba[..., 3].max() > 0
        assert 0 <= gpu.stats["gpu"]["fallback_pixels"] <= 40 * 30
        assert gpu.stats["gpu"]["adapter"]
        assert "gpu" not in cpu.stats
    with pytest.raises(ValueError, match="backend must be 'cpu' or 'gpu'"):
        tetray.render(small, size=8, backend="cuda")
    # Progressive on the GPU: one chunk of rays per pass at this size, each reported; a set token stops it.
    calls = []
    progressive = tetray.render(small, size=(40, 30), backend="gpu", progressive=True, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (4, 4), calls
    np.testing.assert_array_equal(progressive.rgba, tetray.render(small, size=(40, 30), backend="gpu").rgba)
    token = tetray.CancelToken()
    token.cancel()
    with pytest.raises(tetray.Cancelled):
        tetray.render(small, size=16, backend="gpu", cancel=token)
    with pytest.raises(ValueError, match="the bunyk integrator"):
        tetray.render(small, size=8, integrator="bunyk", backend="gpu")
