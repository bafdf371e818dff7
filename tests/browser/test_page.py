"""The page of `tetray view` in headless Chromium: it loads and shows an exact frame, a mouse drag moves
the camera through coarse frames to a new final frame, an opacity-node drag in the transfer-function
editor changes the picture, and the final canvas pixels are `tetray render --state`'s for the state the
page ended in. Screenshots of each step go to TETRAY_SCREENSHOTS."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import Page, render_state
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By

# Lossless final frame (PNG), drawn 1:1 without smoothing on a canvas of the state's size, opaque
# background (alpha 255 everywhere, so the canvas's premultiplied storage loses nothing), decoded with
# colorSpaceConversion "none" under --force-color-profile=srgb, device scale factor 1: every 8-bit
# value must arrive as the engine wrote it. Any difference is a defect, so the tolerance is 0.
PIXEL_TOLERANCE = 0


def drag(driver, element, steps, step=(14, 5), pause_s=0.03, release=True):
    """A left-button drag from the element's centre, `steps` moves of `step` CSS pixels."""
    chain = ActionChains(driver, duration=20)
    chain.move_to_element(element).click_and_hold()
    for _ in range(steps):
        chain.move_by_offset(*step).pause(pause_s)
    if release:
        chain.release()
    chain.perform()


def mean_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a[..., :3].astype(np.int16) - b[..., :3].astype(np.int16)).mean())


def test_page_loads_and_reaches_exact(default_server, browser, screenshots):
    page = Page(browser, default_server)
    header = page.open()
    assert header["final"] is True and header["quality"] == "exact", header
    assert header["stride"] == 1 and header["format"] == "png", header
    state = page.state()
    assert header["image_width"] == state["size"][0] and header["image_height"] == state["size"][1]
    assert page.quality_text() == "exact"
    pixels = page.canvas_rgba()
    assert pixels.shape[:2] == (state["size"][1], state["size"][0]), "the canvas is not the state's size"
    covered = (pixels[..., :3].max(axis=2) > 8).mean()
    assert covered > 0.02, f"the canvas is nearly empty ({covered:.1%} of pixels lit)"
    assert (pixels[..., 3] == 255).all(), "an opaque background should give alpha 255 everywhere"
    record = page.record()
    assert record["hello"]["meta"]["tets"] > 0
    assert page.errors() == []
    assert page.console_problems() == []
    page.screenshot(screenshots, "default-initial.png")


def test_mouse_drag_changes_camera_and_picture(default_server, browser, screenshots):
    page = Page(browser, default_server)
    page.open()
    before_state = page.state()
    before_pixels = page.canvas_rgba()
    frames_before = len(page.record()["frames"])
    pane = browser.find_element(By.CSS_SELECTOR, ".tv-pane")

    # Hold the button down mid-drag until a coarse frame is on the canvas: that is what the user sees.
    drag(browser, pane, steps=8, release=False)
    page.wait_for("window.tetrayViewer.lastFrame() && window.tetrayViewer.lastFrame().quality === 'coarse'", 30)
    assert page.quality_text() == "coarse"
    page.screenshot(screenshots, "default-dragging.png")
    ActionChains(browser, duration=20).move_by_offset(14, 5).release().perform()

    final = page.when_final()
    after_state = page.state()
    assert after_state["camera"]["position"] != before_state["camera"]["position"], "the drag did not move the camera"
    assert after_state["camera"]["focal_point"] == pytest.approx(before_state["camera"]["focal_point"]), (
        "a rotation keeps the focal point"
    )
    record = page.record()
    interacting = [m for m in record["sent"] if m["type"] == "state" and m["interacting"]]
    assert interacting, "no state with interacting: true was sent while dragging"
    frames = record["frames"][frames_before:]
    coarse = [f for f in frames if f["quality"] == "coarse"]
    assert coarse, f"no coarse frame while dragging: {[(f['quality'], f['stride']) for f in frames]}"
    for f in coarse:
        assert f["stride"] in (4, 8, 16) and f["format"] == "jpeg" and not f["final"], f
        assert f["width"] == -(-f["image_width"] // f["stride"]), f
    assert final["final"] and final["state_seq"] == page.seq()
    after_pixels = page.canvas_rgba()
    assert mean_abs_diff(before_pixels, after_pixels) > 0.5, "the picture did not change"
    assert page.quality_text() == "exact"
    assert page.console_problems() == []
    page.screenshot(screenshots, "default-after-drag.png")


def opacity_node_position(page: Page, plot, index: int):
    """Where the editor draws opacity node `index`, in CSS pixels from the plot canvas's centre
    (Selenium's offsets), by tf_editor.js's plotBox: pads 8/8/8/4, top = ui.tf_max_opacity or the
    largest node x 1.05 rounded up to 1, 2, 5 x 10^k (at least 1)."""
    state = page.state()
    u, o = state["transfer"]["opacity"][index]
    width, height = plot.size["width"], plot.size["height"]
    top = page.js(
        "const s = window.tetrayViewer.state(); const t = Number((s.ui || {}).tf_max_opacity);"
        "if (t > 0) return t;"
        "const m = Math.max(1e-12, ...s.transfer.opacity.map((n) => n[1])) * 1.05;"
        "const p = Math.pow(10, Math.floor(Math.log10(m)));"
        "return Math.max(1, ([1, 2, 5, 10].find((k) => k * p >= m) || 10) * p);"
    )
    x0, x1, y0, y1 = 8, width - 8, 8, height - 4
    x = x0 + u * (x1 - x0)
    y = y1 - min(o, top) / top * (y1 - y0)
    return x - width / 2, y - height / 2, (y1 - y0) / top


def test_transfer_function_drag_changes_picture(default_server, browser, screenshots):
    page = Page(browser, default_server)
    page.open()
    before_state = page.state()
    before_pixels = page.canvas_rgba()
    opacity = before_state["transfer"]["opacity"]
    # tetray's transfer function is clear where most of the volume is: raising its clearest interior node
    # adds emission across the picture.
    index = min(range(1, len(opacity) - 1), key=lambda i: opacity[i][1])
    plot = browser.find_element(By.CSS_SELECTOR, ".tv-tf-plot")
    page.js("arguments[0].scrollIntoView({block: 'center'});", plot)
    dx, dy, pixels_per_unit = opacity_node_position(page, plot, index)
    rise = min(40, int(dy + plot.size["height"] / 2 - 12))  # stay inside the plot
    assert rise > 5, "the node is already at the top of the plot"
    chain = ActionChains(browser, duration=20)
    chain.move_to_element_with_offset(plot, round(dx), round(dy)).click_and_hold()
    for _ in range(4):
        chain.move_by_offset(0, -rise // 4).pause(0.03)
    chain.release().perform()

    final = page.when_final()
    after = page.state()["transfer"]["opacity"]
    assert len(after) == len(opacity), f"the press added a node instead of picking node {index}: {after}"
    assert after[index][1] > opacity[index][1] + 0.5 * (rise / pixels_per_unit), (opacity[index], after[index])
    assert after[index][0] == pytest.approx(opacity[index][0], abs=0.02), "a vertical drag keeps the node's scalar"
    for i in set(range(len(after))) - {index}:
        assert after[i] == pytest.approx(opacity[i]), f"node {i} moved"
    assert final["final"] and final["state_seq"] == page.seq()
    after_pixels = page.canvas_rgba()
    diff = mean_abs_diff(before_pixels, after_pixels)
    assert diff > 0.5, f"the picture did not change (mean |diff| {diff:.3f})"
    assert after_pixels[..., :3].astype(float).mean() > before_pixels[..., :3].astype(float).mean(), "more opacity, more emission"
    assert page.console_problems() == []
    page.screenshot(screenshots, "default-tf-edit.png")


@pytest.mark.parametrize("dataset", ["default", "blunt_fin"])
def test_final_canvas_equals_tetray_render(dataset, request, browser, cli, screenshots, tmp_path):
    server = request.getfixturevalue(f"{dataset}_server")
    page = Page(browser, server)
    page.open()
    page.screenshot(screenshots, f"{dataset}-initial.png")
    # A camera the page computed (JS floats through JSON), not only the server's initial one.
    drag(browser, browser.find_element(By.CSS_SELECTOR, ".tv-pane"), steps=5, step=(-12, 9))
    header = page.when_final()
    assert header["final"] and header["format"] == "png"
    page.screenshot(screenshots, f"{dataset}-after-drag.png")
    canvas = page.canvas_rgba()

    status, body = server.get(f"/api/state?session={page.session_id()}")
    assert status == 200, body
    saved = json.loads(body)
    shown = page.state()
    for key in ("camera", "transfer", "size", "field"):
        assert saved.get(key) == shown.get(key), f"the server's {key} is not the page's: {saved.get(key)} vs {shown.get(key)}"
    (tmp_path / "page-state.json").write_text(json.dumps(shown, indent=1))

    # The canvas shows the volume; the state's colour bar and outline go into saved images only.
    engine = render_state(cli, server, {**saved, "colorbar": False, "outline": False}, tmp_path)
    assert engine.shape == canvas.shape, (engine.shape, canvas.shape)
    diff = np.abs(engine.astype(np.int16) - canvas.astype(np.int16))
    worst = int(diff.max())
    differing = int((diff.max(axis=2) > 0).sum())
    assert worst <= PIXEL_TOLERANCE, (
        f"{dataset}: canvas vs tetray render --state: largest difference {worst} (tolerance {PIXEL_TOLERANCE}), "
        f"{differing} of {diff.shape[0] * diff.shape[1]} pixels differ"
    )
    assert page.console_problems() == []
