"""The image from Python equals the CLI's (`--float-output out.npy`) bit for bit, and errors read the same."""

from __future__ import annotations

import numpy as np
import pytest

import tetray
from conftest import cli_error, cli_image, shared, write_vtk

TF_TEXT = "# test\n0 0 0 0.2 0\n60 0.1 0.2 0.9 0.5\n128 0.9 0.8 0.1 3\n200 1 0.2 0.1 1\n255 1 1 1 8\n"


def num(x: float) -> str:
    return repr(float(x))


def vec(v) -> str:
    return ",".join(num(c) for c in v)


@pytest.fixture(scope="module")
def vtk_file(small, tmp_path_factory):
    """The small mesh as legacy VTK, with a vector and a cell field."""
    path = tmp_path_factory.mktemp("parity") / "small.vtk"
    points = small.points
    velocity = np.column_stack([np.sin(points[:, 0]), points[:, 1] ** 2, -points[:, 2]])
    cell_id = np.arange(small.n_cells, dtype=np.float64) % 17
    write_vtk(path, points, small.cells, {"density": small.point_data["density"], "velocity": velocity}, {"block": cell_id})
    return path


def test_default_dataset_default_settings(cli, tmp_path):
    expected = cli_image(cli, tmp_path, ["--size", "96x64"])
    image = tetray.render(tetray.Mesh.default_dataset(), size=(96, 64))
    assert image.rgba.dtype == expected.dtype and image.rgba.shape == expected.shape
    np.testing.assert_array_equal(image.rgba, expected)
    assert image.stats["active_pixels"] > 0


@pytest.mark.parametrize(
    "case",
    ["defaults", "mip", "iso-shade-clip", "iso-shade-flat", "degenerate", "tf-range-bunyk", "ortho-zoom", "vector", "cell-field", "look-at", "look-at-ortho", "early-progressive", "unit-distance"],
)
def test_file_and_arrays_match_the_cli(cli, tmp_path, vtk_file, small, case):
    tf_path = tmp_path / "test.tf"
    tf_path.write_text(TF_TEXT)
    file_mesh = tetray.read(vtk_file)
    arrays_mesh = tetray.Mesh(
        np.asfortranarray(small.points.astype(np.float32)),  # other dtype and layout, same values
        small.cells.astype(np.uint32),
        point_data={"density": file_mesh.field("density"), "velocity": np.column_stack([file_mesh.field(f"velocity_{a}") for a in "xyz"])},
        cell_data={"block": file_mesh.field("block")},
    )
    assert arrays_mesh.fields == file_mesh.fields == ["density", "velocity", "velocity_x", "velocity_y", "velocity_z", "block"]
    size = (48, 40)
    args = ["--size", f"{size[0]}x{size[1]}"]
    kwargs = {}
    camera_of = lambda m: None  # noqa: E731
    if case == "mip":
        args += ["--integrator", "mip", "--scalar", "velocity_y"]
        kwargs = dict(integrator="mip", scalar="velocity_y")
    elif case == "iso-shade-clip":
        args += ["--iso", "0.3:1,0.5,0:0.8", "--iso", "0.5", "--shade", "--clip=0,1,0:-0.2,1,0.5"]
        kwargs = dict(isosurfaces=[(0.3, (1, 0.5, 0), 0.8), 0.5], shade=True, clip_planes=[((0, 1, 0), (-0.2, 1, 0.5))])
    elif case == "iso-shade-flat":
        args += ["--iso", "0.3:1,0.5,0:0.8", "--shade", "--normals", "flat"]
        kwargs = dict(isosurfaces=[(0.3, (1, 0.5, 0), 0.8)], shade=True, normals="flat")
    elif case == "degenerate":
        args += ["--degenerate-fix", "supersample", "--azimuth", "0", "--elevation", "0", "--ortho"]
        kwargs = dict(degenerate_fix="supersample")
        camera_of = lambda m: tetray.Camera.orbit(m, azimuth=0, elevation=0, orthographic=True)  # noqa: E731
    elif case == "tf-range-bunyk":
        args += ["--tf", tf_path, "--range", "-0.05", "0.7", "--integrator", "bunyk", "--azimuth", "-40", "--elevation", "65"]
        kwargs = dict(transfer_function=tetray.TransferFunction.from_file(tf_path), range=(-0.05, 0.7), integrator="bunyk")
        camera_of = lambda m: tetray.Camera.orbit(m, azimuth=-40, elevation=65)  # noqa: E731
    elif case == "ortho-zoom":
        args += ["--ortho", "--zoom", "1.7", "--roll", "33", "--azimuth", "100"]
        camera_of = lambda m: tetray.Camera.orbit(m, azimuth=100, roll=33, zoom=1.7, orthographic=True)  # noqa: E731
    elif case == "vector":
        args += ["--scalar", "velocity", "--view-angle", "45"]
        kwargs = dict(scalar="velocity")
        camera_of = lambda m: tetray.Camera.orbit(m, view_angle=45)  # noqa: E731
    elif case == "cell-field":
        args += ["--scalar", "block", "--tf", tf_path]
        kwargs = dict(scalar="block", transfer_function=tetray.TransferFunction.from_string(TF_TEXT))
    elif case == "look-at":
        position, focal, up = (3.5, 4.25, 6.0), (0.1, 1.0, -0.2), (0.0, 0.0, 1.0)
        args += [f"--position={vec(position)}", f"--focal={vec(focal)}", f"--up={vec(up)}", "--view-angle", "40"]
        camera_of = lambda m: tetray.Camera.look_at(position, focal, up, view_angle=40)  # noqa: E731
    elif case == "look-at-ortho":
        position, focal = (-4.0, 2.0, 5.0), (0.0, 1.0, 0.0)
        # `--position=-4,...`: clap would take a bare "-4.0,2.0,5.0" for an option
        args += [f"--position={vec(position)}", f"--focal={vec(focal)}", "--ortho", "--zoom", "1.25"]
        camera_of = lambda m: tetray.Camera.look_at(position, focal, parallel_scale=0.5 * m.diagonal / 1.25)  # noqa: E731
    elif case == "early-progressive":
        args += ["--early-termination", "--progressive", "--range", "0", "0.4"]
        kwargs = dict(early_termination=True, progressive=True, range=(0, 0.4))
    elif case == "unit-distance":
        args += ["--unit-distance", "0.01", "--early-termination", "0.5"]
        kwargs = dict(unit_distance=0.01, early_termination=0.5)
    expected = cli_image(cli, tmp_path, [vtk_file, *args])
    for mesh in (file_mesh, arrays_mesh):
        image = tetray.render(mesh, camera=camera_of(mesh), size=size, **kwargs)
        np.testing.assert_array_equal(image.rgba, expected, err_msg=f"{case}: {mesh}")
    # The float file Python writes is the CLI's, byte for byte.
    image.save(tmp_path / "py.npy")
    assert (tmp_path / "py.npy").read_bytes() == (tmp_path / "cli.npy").read_bytes()


def test_png_bytes_match_the_cli(cli, tmp_path, vtk_file):
    mesh = tetray.read(vtk_file)
    for background, arg in (((0.0, 0.0, 0.0), "0,0,0"), ((1.0, 0.5, 0.25), "1,0.5,0.25"), ("transparent", "transparent")):
        # tetray's colour bar goes into the CLI's PNG only; the encoding is what is compared.
        cli_image(cli, tmp_path, [vtk_file, "--size", "40", "--background", arg, "--no-colorbar"])
        image = tetray.render(mesh, size=40)
        image.save(tmp_path / "py.png", background=background)
        assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes(), arg
        assert image.to_png(background) == (tmp_path / "cli.png").read_bytes()


def test_blunt_fin_matches_the_cli(cli, tmp_path):
    xyz = shared("blunt_fin", "bluntfinxyz.bin")
    q = shared("blunt_fin", "bluntfinq.bin")
    expected = cli_image(cli, tmp_path, [xyz, "--q", q, "--size", "64x48", "--azimuth", "60"])
    mesh = tetray.read(xyz, q=q)
    assert "density" in mesh.fields and mesh.n_cells == 187395
    image = tetray.render(mesh, camera=tetray.Camera.orbit(mesh, azimuth=60), size=(64, 48))
    np.testing.assert_array_equal(image.rgba, expected)
    assert image.stats["scalar"] == "density" and image.stats["failed_rays"] == 0


def test_error_messages_match_the_cli(cli, tmp_path, vtk_file):
    mesh = tetray.read(vtk_file)
    with pytest.raises(ValueError) as e:
        tetray.render(mesh, "nope", size=8)
    assert str(e.value) == cli_error(cli, tmp_path, ["render", vtk_file, "--scalar", "nope", "--size", "8"])
    assert str(e.value).startswith(f"{vtk_file}: no field named 'nope'; the mesh has density, velocity")
    with pytest.raises(ValueError) as e:
        tetray.render(mesh, range=(1, 1), size=8)
    assert str(e.value) == cli_error(cli, tmp_path, ["render", vtk_file, "--range", "1", "1", "--size", "8"])

    bad = tmp_path / "bad.vtk"
    bad.write_text(vtk_file.read_text().replace("CELL_TYPES", "CELL_TYPES x", 1))
    with pytest.raises(tetray.ReadError) as e:
        tetray.read(bad)
    assert str(e.value) == cli_error(cli, tmp_path, ["render", bad])
    assert str(e.value).startswith(f"{bad}: line ")

    missing = tmp_path / "missing.vtu"
    with pytest.raises(FileNotFoundError) as e:
        tetray.read(missing)
    assert isinstance(e.value, tetray.ReadError) and e.value.errno == 2
    assert str(e.value) == cli_error(cli, tmp_path, ["render", missing])

    tf = tmp_path / "bad.tf"
    tf.write_text("0 0 0 0 0\n10 1 1 x 1\n")
    with pytest.raises(ValueError) as e:
        tetray.TransferFunction.from_file(tf)
    assert str(e.value) == cli_error(cli, tmp_path, ["render", vtk_file, "--tf", tf])
    with pytest.raises(FileNotFoundError) as e:
        tetray.TransferFunction.from_file(tmp_path / "none.tf")
    assert str(e.value) == cli_error(cli, tmp_path, ["render", vtk_file, "--tf", tmp_path / "none.tf"])

    with pytest.raises(ValueError) as e:
        tetray.Camera.orbit(mesh, zoom=0)
    assert str(e.value) == cli_error(cli, tmp_path, ["render", vtk_file, "--zoom", "0"])

    with pytest.raises(FileNotFoundError) as e:
        tetray.render(mesh, size=4).save(tmp_path / "no" / "dir" / "x.npy")
    assert str(e.value).startswith(f"cannot write {tmp_path / 'no' / 'dir' / 'x.npy'}: No such file or directory")


def test_a_saved_state_renders_like_the_cli(cli, tmp_path, vtk_file):
    """`tetray render --save-state` writes a view; Python renders it to the CLI's pixels, as a path, text or dict."""
    state_path = tmp_path / "view.json"
    args = [vtk_file, "--scalar", "velocity", "--size", "72x40", "--azimuth", "-35", "--colormap", "inferno",
            "--iso", "0.6:0.2,0.9,0.4:0.7", "--shade", "--clip", "0,0.2,0:0,1,0.3", "--save-state", state_path]
    expected = cli_image(cli, tmp_path, args)
    mesh = tetray.read(vtk_file)
    for state in (state_path, state_path.read_text(), __import__("json").loads(state_path.read_text())):
        image = tetray.render(mesh, state=state)
        np.testing.assert_array_equal(image.rgba, expected)
        assert image.stats["scalar"] == "velocity"
    assert tetray.render(mesh, state=state_path, size=(20, 10)).rgba.shape == (10, 20, 4)
    with pytest.raises(TypeError, match="state fixes camera"):
        tetray.render(mesh, state=state_path, camera=tetray.Camera.orbit(mesh))
    bad = state_path.read_text().replace('"integrator": "exact"', '"integrator": "fast"')
    with pytest.raises(ValueError, match="state: integrator: 'fast'"):
        tetray.render(mesh, state=bad)
