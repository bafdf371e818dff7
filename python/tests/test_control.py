"""Progress callbacks, cancellation (CancelToken, exceptions from the callback, Ctrl-C), the GIL."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import tetray

# A frame of the default dataset that takes seconds on two cores, so that stopping it early shows.
LONG = dict(size=(1600, 1600))


def tiles(w: int, h: int, passes: int = 1) -> int:
    return -(-w // 16) * -(-h // 16) * passes


def test_progress_is_monotonic_and_ends_at_the_total(small):
    calls = []
    image = tetray.render(small, size=(100, 70), progress=lambda done, total: calls.append((done, total)))
    assert calls, "the callback is called at least once"
    total = tiles(100, 70)
    assert all(t == total for _, t in calls)
    dones = [d for d, _ in calls]
    assert dones == sorted(dones) and len(set(dones)) == len(dones) and dones[-1] == total
    assert image.stats["failed_rays"] == 0


def test_progress_on_a_long_render_reports_intermediate_counts(big):
    calls = []
    tetray.render(big, size=(700, 700), progressive=True, progress=lambda d, t: calls.append((d, t)))
    total = tiles(700, 700, passes=4)
    assert calls[-1] == (total, total)
    assert len(calls) >= 3 and any(0 < d < total for d, _ in calls)


def test_progress_true_uses_tqdm_or_stderr(small, capsys):
    tetray.render(small, size=64, progress=True)
    err = capsys.readouterr().err
    assert "tetray" in err or "100%" in err


def test_cancel_token_stops_promptly(big):
    token = tetray.CancelToken()
    assert not token.cancelled
    timer = threading.Timer(0.3, token.cancel)
    start = time.perf_counter()
    timer.start()
    calls = []
    with pytest.raises(tetray.Cancelled, match="rendering was cancelled"):
        tetray.render(big, cancel=token, progress=lambda d, t: calls.append((d, t)), **LONG)
    elapsed = time.perf_counter() - start
    done, total = calls[-1]
    assert total == tiles(*LONG["size"]) and done < total, "the last report says how far it got"
    timer.join()
    assert token.cancelled
    assert elapsed < 2.0, f"cancelled after {elapsed:.2f} s"
    token.reset()
    assert not token.cancelled
    assert tetray.render(big, size=8, cancel=token).rgba.shape == (8, 8, 4)  # a reset token can be used again


def test_a_set_token_cancels_before_any_tile(small):
    token = tetray.CancelToken()
    token.cancel()
    with pytest.raises(tetray.Cancelled):
        tetray.render(small, size=64, cancel=token)


def test_keyboard_interrupt_from_the_callback_cancels(big):
    seen = []

    def progress(done, total):
        seen.append((done, total, time.perf_counter()))
        if done > 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tetray.render(big, progress=progress, **LONG)
    after = time.perf_counter()
    done, total, raised_at = seen[-1]
    assert done < total, "the render stopped before it finished"
    assert after - raised_at < 0.5, f"took {after - raised_at:.2f} s to stop after the exception"


def test_other_exceptions_from_the_callback_propagate(small):
    class Boom(Exception):
        pass

    def progress(done, total):
        raise Boom(f"{done}/{total}")

    with pytest.raises(Boom):
        tetray.render(small, size=64, progress=progress)
    # The mesh is still usable afterwards.
    assert tetray.render(small, size=8).stats["failed_rays"] == 0


def test_ctrl_c_raises_keyboard_interrupt_promptly(big):
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are delivered to the main thread only")
    fired = []

    def handler(signum, frame):
        fired.append(time.perf_counter())
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            tetray.render(big, **LONG)
        stopped = time.perf_counter()
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert fired and stopped - fired[0] < 0.5, f"took {stopped - fired[0]:.2f} s after SIGINT"


def test_the_gil_is_released_while_rendering(big):
    count = 0
    stop = threading.Event()

    def spin():
        nonlocal count
        while not stop.is_set():
            count += 1

    worker = threading.Thread(target=spin)
    worker.start()
    try:
        start = time.perf_counter()
        tetray.render(big, size=(500, 500))
        elapsed = time.perf_counter() - start
    finally:
        stop.set()
        worker.join()
    # A thread holding the GIL for the whole render would leave the spinner at (almost) nothing.
    assert count > 10_000, f"{count} iterations in {elapsed:.2f} s"


def test_concurrent_renders_from_threads_agree(small):
    reference = tetray.render(small, size=48).rgba
    results = [None] * 4

    def work(i):
        results[i] = tetray.render(small, size=48).rgba

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, reference)
