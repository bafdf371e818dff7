"""Transfer functions: nodes, the paper's file format, matplotlib colormaps."""

from __future__ import annotations

import numpy as np
import pytest

import tetray


def test_nodes_and_sampling():
    tf = tetray.TransferFunction(color=[(0, 0, 0, 0), (0.5, 1, 0.5, 0), (1, 1, 1, 1)], opacity=np.array([[0, 0], [1, 4]]))
    assert tf.color_nodes.shape == (3, 4) and tf.opacity_nodes.shape == (2, 2)
    assert tf.breakpoints.tolist() == [0.0, 0.5, 1.0]
    np.testing.assert_array_equal(tf.sample(0.25), [0.5, 0.25, 0.0, 1.0])
    assert tf.sample(np.zeros((2, 3))).shape == (2, 3, 4)
    np.testing.assert_array_equal(tf.sample([-1, 2]), [[0, 0, 0, 0], [1, 1, 1, 4]])
    u = np.linspace(-0.5, 1.5, 201)
    np.testing.assert_allclose(tetray.TransferFunction.from_string(tf.to_string()).sample(u), tf.sample(u), atol=1e-15)
    assert tf == tetray.TransferFunction(tf.color_nodes, tf.opacity_nodes)
    assert tf != tetray.TransferFunction.default()
    assert "3 colour nodes, 2 opacity nodes" in repr(tf)


@pytest.mark.parametrize(
    "color, opacity, message",
    [
        ([], [(0, 1)], "needs at least one colour node and one opacity node"),
        ([(0, 0, 0, 0)], [(0, -1)], "opacity node 0 has opacity -1; it must be finite and >= 0"),
        ([(1, 0, 0, 0), (0, 0, 0, 0)], [(0, 1)], "node positions must be in non-decreasing order"),
        ([(float("nan"), 0, 0, 0)], [(0, 1)], "colour node 0 has a non-finite position NaN"),
        ([(0, 0, 0)], [(0, 1)], r"color must be a list of \(u, r, g, b\) nodes"),
        ([(0, 0, 0, 0)], [0, 1], r"opacity must be a list of \(u, opacity\) nodes"),
    ],
)
def test_bad_nodes(color, opacity, message):
    with pytest.raises(ValueError, match=message):
        tetray.TransferFunction(color, opacity)


def test_file_round_trip_and_errors(tmp_path):
    tf = tetray.TransferFunction.default()
    path = tmp_path / "default.tf"
    tf.save(path)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(tetray.TransferFunction.from_file(path).sample(u), tf.sample(u), atol=1e-15)
    same_nodes = tetray.TransferFunction([(0, 0, 0, 0), (1, 1, 1, 1)], [(0, 0), (1, 2)])
    same_nodes.save(path)
    assert tetray.TransferFunction.from_file(path) == same_nodes
    (tmp_path / "bad.tf").write_text("0 0 0 0 0\n300 1 1 1 1\n")
    with pytest.raises(ValueError, match=r"bad.tf: line 2: scalar 300 is outside \[0, 255\]"):
        tetray.TransferFunction.from_file(tmp_path / "bad.tf")
    with pytest.raises(FileNotFoundError, match="cannot read transfer function .*none.tf: No such file"):
        tetray.TransferFunction.from_file(tmp_path / "none.tf")
    with pytest.raises(ValueError, match="the transfer function file has no nodes"):
        tetray.TransferFunction.from_string("# empty\n")


def test_from_matplotlib(small):
    pytest.importorskip("matplotlib", reason="matplotlib is not installed")
    import matplotlib

    tf = tetray.TransferFunction.from_matplotlib("viridis")
    assert tf.color_nodes.shape == (33, 4)
    np.testing.assert_array_equal(tf.opacity_nodes, tetray.TransferFunction.default().opacity_nodes)
    u = np.linspace(0, 1, 33)
    np.testing.assert_allclose(tf.color_nodes[:, 1:], matplotlib.colormaps["viridis"](u)[:, :3])
    ramp = tetray.TransferFunction.from_matplotlib(matplotlib.colormaps["magma"], opacity=lambda u: 3 * u**2, samples=9)
    np.testing.assert_allclose(ramp.opacity_nodes[:, 1], 3 * np.linspace(0, 1, 9) ** 2)
    nodes = tetray.TransferFunction.from_matplotlib("plasma", opacity=[(0, 0), (0.5, 2), (1, 0)])
    assert nodes.opacity_nodes.tolist() == [[0, 0], [0.5, 2], [1, 0]]
    image = tetray.render(small, transfer_function=ramp, size=24)
    assert image.rgba.any()
    with pytest.raises(ValueError, match="samples must be at least 2"):
        tetray.TransferFunction.from_matplotlib("gray", samples=1)


def test_plot(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is not installed")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = tetray.TransferFunction.default().plot(data_range=(2.0, 5.0))
    assert ax.get_xlim() == (2.0, 5.0)
    ax.figure.savefig(tmp_path / "tf.png")
    plt.close(ax.figure)
