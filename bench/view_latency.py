"""How long `tetray view` makes the user wait: a WebSocket client (the page's protocol, crates/tetray-view/src/lib.rs) against
a running `tetray view`, timing

* **coarse**: a camera `state` with `interacting: true` sent -> its first coarse frame received (what a
  mouse drag feels like), many repetitions with slightly different cameras;
* **coarse, cancelling**: the same, sent while the final frame of a still state is being rendered (the
  first move of a drag that starts while the picture is still refining: the frame in flight must stop);
* **final**: a still state (`interacting: false`) sent -> its final (exact, PNG) frame received;

and, for the same views in the same run, `tetray render --state FILE --stats-json S.json`'s frame time
(Prep II + ray casting, the figure bench.py uses), so that the viewer's overhead over the engine
(progressive passes, encoding, the socket) is a ratio. Run through bench/view_latency.sh.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from websockets.sync.client import connect

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DATA = ROOT.parent / "shared" / "data"

COARSE_TARGET_MS = 50.0
FINAL_TARGET_RATIO = 1.2


def log(message: str) -> None:
    print(f"[view_latency] {message}", file=sys.stderr, flush=True)


def dataset_args(name: str, data: Path) -> List[str]:
    if name == "default":
        return []
    if name == "blunt_fin":
        return [str(data / "blunt_fin" / "bluntfinxyz.bin"), "--q", str(data / "blunt_fin" / "bluntfinq.bin")]
    raise SystemExit(f"unknown dataset {name!r} (blunt_fin, default)")


def percentile(values: List[float], p: float) -> float:
    """Linear interpolation between closest ranks (numpy's default)."""
    s = sorted(values)
    k = (len(s) - 1) * p / 100
    lo, hi = math.floor(k), math.ceil(k)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def summary(values: List[float]) -> Dict[str, float]:
    return {
        "n": len(values),
        "median": statistics.median(values),
        "p90": percentile(values, 90),
        "min": min(values),
        "max": max(values),
    }


def rotate(camera: dict, degrees: float) -> dict:
    """The camera turned by `degrees` about its view-up through the focal point (an azimuth)."""
    p, f, up = camera["position"], camera["focal_point"], camera["view_up"]
    n = math.sqrt(sum(c * c for c in up))
    k = [c / n for c in up]
    v = [p[i] - f[i] for i in range(3)]
    a = math.radians(degrees)
    cos, sin = math.cos(a), math.sin(a)
    kxv = [k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2], k[0] * v[1] - k[1] * v[0]]
    kdv = sum(k[i] * v[i] for i in range(3))
    r = [v[i] * cos + kxv[i] * sin + k[i] * kdv * (1 - cos) for i in range(3)]
    return {**camera, "position": [f[i] + r[i] for i in range(3)]}


class Viewer:
    """`tetray view` in a child process and one WebSocket session on it."""

    def __init__(self, tetray: Path, mesh_args: List[str], threads: Optional[int], log_path: Path):
        args = [str(tetray), "view", *mesh_args, "--no-browser", "--port", "0"]
        if threads:
            args += ["--threads", str(threads)]
        self.log_file = open(log_path, "wb")
        self.process = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self.log_file, text=True)
        line = self.process.stdout.readline().strip()
        if not line.startswith("tetray view: http://"):
            self.process.kill()
            raise SystemExit(f"tetray view printed {line!r}; see {log_path}")
        url = line.split(": ", 1)[1]
        self.hostport = url.split("://", 1)[1].split("/", 1)[0]
        self.token = url.split("token=", 1)[1]
        self.connection = connect(
            f"ws://{self.hostport}/ws",
            origin=f"http://{self.hostport}",
            additional_headers={"Authorization": f"Bearer {self.token}"},
            max_size=None,
            compression=None,
            open_timeout=60,
        )
        self.socket = self.connection.__enter__()
        hello = json.loads(self.socket.recv(timeout=60))
        assert hello["type"] == "hello", hello
        self.hello = hello
        self.seq = 0

    def send_state(self, state: dict, interacting: bool) -> Tuple[int, float]:
        self.seq += 1
        message = json.dumps({"type": "state", "seq": self.seq, "state": state, "interacting": interacting})
        t = time.perf_counter()
        self.socket.send(message)
        return self.seq, t

    def frame(self, timeout: float = 600) -> Tuple[dict, int, float]:
        """The next binary frame's header, payload size and arrival time (acknowledged at once); text
        messages in between must not be errors."""
        while True:
            message = self.socket.recv(timeout=timeout)
            t = time.perf_counter()
            if isinstance(message, str):
                m = json.loads(message)
                if m.get("type") == "error":
                    raise SystemExit(f"the server answered an error: {m}")
                continue
            n = int.from_bytes(message[:4], "little")
            header = json.loads(message[4 : 4 + n])
            self.socket.send(json.dumps({"type": "ack", "seq": header["seq"]}))
            return header, len(message) - 4 - n, t

    def wait(self, seq: int, final: bool, timeout: float = 600) -> Tuple[dict, float, List[dict]]:
        """The first frame of state `seq` (the final one if `final`), its arrival time, and the frames of
        that state received before it."""
        before: List[dict] = []
        deadline = time.perf_counter() + timeout
        while True:
            header, size, t = self.frame(timeout=max(1.0, deadline - time.perf_counter()))
            header["payload_bytes"] = size
            if header.get("kind") != "frame" or header["state_seq"] < seq:
                continue
            if not final or header.get("final"):
                return header, t, before
            before.append(header)

    def close(self) -> None:
        try:
            self.connection.__exit__(None, None, None)
        finally:
            if self.process.poll() is None:
                self.process.terminate()
                try:
                    self.process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self.process.kill()
            self.log_file.close()


def cli_frame_seconds(
    tetray: Path, mesh_args: List[str], state: dict, threads: Optional[int], work: Path, tag: str, progressive: bool
) -> dict:
    """One `tetray render --state` run: its Prep II + ray casting (and the rest of its statistics);
    `--progressive` renders coarse to fine as the viewer's still states do (the same image)."""
    state_file = work / f"{tag}.state.json"
    stats_file = work / f"{tag}.stats.json"
    state_file.write_text(json.dumps(state))
    width, height = state["size"]
    args = [
        str(tetray),
        "render",
        *mesh_args,
        "--state",
        str(state_file),
        "--size",
        f"{width}x{height}",
        "--stats-json",
        str(stats_file),
        "-o",
        str(work / f"{tag}.png"),
        "-q",
    ]
    if threads:
        args += ["--threads", str(threads)]
    if progressive:
        args.append("--progressive")
    subprocess.run(args, check=True, capture_output=True)
    stats = json.loads(stats_file.read_text())
    frame = stats["frames"][0] if isinstance(stats.get("frames"), list) else stats
    return {
        "frame_s": frame["prep2_s"] + frame["ray_casting_s"],
        "prep2_s": frame["prep2_s"],
        "ray_casting_s": frame["ray_casting_s"],
    }


def measure_size(viewer: Viewer, tetray: Path, mesh_args: List[str], size: int, args, work: Path) -> dict:
    base = dict(viewer.hello["state"])
    base["size"] = [size, size]
    camera0 = base["camera"]
    state_at = lambda degrees: {**base, "camera": rotate(camera0, degrees)}  # noqa: E731

    log(f"{size}²: warm-up (a still state to its final frame)")
    seq, t0 = viewer.send_state(state_at(0.0), interacting=False)
    header, t1, _ = viewer.wait(seq, final=True)
    log(f"{size}²: warm-up final in {1000 * (t1 - t0):.0f} ms")

    # Coarse frames, as a drag: each state sent once the previous one's coarse frame has arrived.
    coarse, coarse_server, coarse_render, strides = [], [], [], []
    for i in range(args.warmup + args.coarse_reps):
        degrees = 0.4 * (i + 1) * (1 if i % 2 == 0 else -1)
        seq, t0 = viewer.send_state(state_at(degrees), interacting=True)
        header, t1, _ = viewer.wait(seq, final=False)
        assert header["quality"] == "coarse" and header["stride"] > 1, header
        if i >= args.warmup:
            coarse.append(1000 * (t1 - t0))
            coarse_server.append(header["latency_ms"])
            coarse_render.append(header["render_ms"])
            strides.append(header["stride"])
    log(f"{size}²: coarse median {statistics.median(coarse):.1f} ms over {len(coarse)} (strides {sorted(set(strides))})")

    # A drag that starts while a final frame is being rendered: the interacting state cancels it.
    cancel, cancel_strides = [], []
    for i in range(args.cancel_reps):
        seq, _ = viewer.send_state(state_at(3.0 + 0.7 * i), interacting=False)
        time.sleep(args.cancel_after_ms / 1000)
        seq, t0 = viewer.send_state(state_at(3.2 + 0.7 * i), interacting=True)
        header, t1, _ = viewer.wait(seq, final=False)
        assert header["quality"] == "coarse", header
        cancel.append(1000 * (t1 - t0))
        cancel_strides.append(header["stride"])
    if cancel:
        log(f"{size}²: coarse while a final renders: median {statistics.median(cancel):.1f} ms")

    # Still states to their final frames, each a slightly different view, and the CLI on the same view
    # right after it: interleaved, so that a load change on the shared machine hits both alike.
    finals, final_server, final_engine, refining, cli, progressive, pair_ratios = [], [], [], [], [], [], []
    for j in range(args.final_reps):
        state = state_at(-2.0 - 1.1 * j)
        seq, t0 = viewer.send_state(state, interacting=False)
        header, t1, before = viewer.wait(seq, final=True)
        assert header["quality"] == "exact" and header["stride"] == 1, header
        finals.append(1000 * (t1 - t0))
        final_server.append(header["latency_ms"])
        final_engine.append(1000 * (header["stats"]["prep2_s"] + header["stats"]["ray_casting_s"]))
        refining.append([h["stride"] for h in before])
        runs = [
            cli_frame_seconds(tetray, mesh_args, state, args.threads, work, f"s{size}-v{j}-r{r}", False)
            for r in range(args.render_reps)
        ]
        cli += runs
        progressive += [
            cli_frame_seconds(tetray, mesh_args, state, args.threads, work, f"s{size}-v{j}-r{r}p", True)
            for r in range(args.render_reps)
        ]
        pair_ratios.append(finals[-1] / (1000 * statistics.median(r["frame_s"] for r in runs)))
    cli_ms = [1000 * c["frame_s"] for c in cli]
    progressive_ms = [1000 * c["frame_s"] for c in progressive]
    log(
        f"{size}²: final median {statistics.median(finals):.0f} ms over {len(finals)} (refining strides {refining[0]}); "
        f"tetray render median {statistics.median(cli_ms):.0f} ms, --progressive {statistics.median(progressive_ms):.0f} ms, over {len(cli_ms)}"
    )
    return {
        "size": size,
        "coarse_ms": summary(coarse),
        "coarse_server_latency_ms": summary(coarse_server),
        "coarse_render_ms": summary(coarse_render),
        "coarse_strides": strides,
        "cancel_ms": summary(cancel) if cancel else None,
        "cancel_strides": cancel_strides,
        "final_ms": summary(finals),
        "final_server_latency_ms": summary(final_server),
        "final_engine_ms": summary(final_engine),
        "refining_strides": refining,
        "render_ms": summary(cli_ms),
        "render_runs": cli,
        "render_progressive_ms": summary(progressive_ms),
        "render_progressive_runs": progressive,
        "final_over_render": statistics.median(finals) / statistics.median(cli_ms),
        "final_over_render_per_view": pair_ratios,
    }


def print_table(results: dict) -> None:
    rows = [("measure", "median ms", "p90 ms", "n", "target", "ratio", "")]
    for case in results["cases"]:
        s = case["size"]
        c, f, r = case["coarse_ms"], case["final_ms"], case["render_ms"]
        ok = lambda b: "ok" if b else "MISSED"  # noqa: E731
        rows.append(
            (
                f"{s}² state(interacting) -> first coarse",
                f"{c['median']:.1f}",
                f"{c['p90']:.1f}",
                str(c["n"]),
                f"< {COARSE_TARGET_MS:.0f} ms",
                f"{c['median'] / COARSE_TARGET_MS:.2f} of target",
                f"{ok(c['p90'] < COARSE_TARGET_MS)} (server {case['coarse_server_latency_ms']['median']:.1f}, render {case['coarse_render_ms']['median']:.1f}, stride {statistics.median(case['coarse_strides']):.0f})",
            )
        )
        if case["cancel_ms"]:
            k = case["cancel_ms"]
            rows.append(
                (
                    f"{s}²   same, cancelling a final in flight",
                    f"{k['median']:.1f}",
                    f"{k['p90']:.1f}",
                    str(k["n"]),
                    f"< {COARSE_TARGET_MS:.0f} ms",
                    f"{k['median'] / COARSE_TARGET_MS:.2f} of target",
                    ok(k["p90"] < COARSE_TARGET_MS),
                )
            )
        rows.append(
            (
                f"{s}² state(still) -> final frame",
                f"{f['median']:.0f}",
                f"{f['p90']:.0f}",
                str(f["n"]),
                "",
                "",
                f"server {case['final_server_latency_ms']['median']:.0f}, its Prep II + ray casting {case['final_engine_ms']['median']:.0f}",
            )
        )
        rows.append(
            (
                f"{s}² tetray render --state (Prep II + ray casting)",
                f"{r['median']:.0f}",
                f"{r['p90']:.0f}",
                str(r["n"]),
                "",
                "",
                "",
            )
        )
        g = case["render_progressive_ms"]
        rows.append(
            (
                f"{s}²   same with --progressive",
                f"{g['median']:.0f}",
                f"{g['p90']:.0f}",
                str(g["n"]),
                "",
                f"{g['median'] / r['median']:.2f}x",
                "the viewer's passes 8, 4, 2, 1",
            )
        )
        ratio = case["final_over_render"]
        per_view = case["final_over_render_per_view"]
        rows.append(
            (
                f"{s}²   final / tetray render",
                "",
                "",
                "",
                f"<= {FINAL_TARGET_RATIO}",
                f"{ratio:.2f}x",
                f"{ok(ratio <= FINAL_TARGET_RATIO)} (per view {', '.join(f'{x:.2f}' for x in per_view)})",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(6)]
    for row in rows:
        print(
            "  ".join(cell.ljust(widths[i]) if i == 0 else cell.rjust(widths[i]) for i, cell in enumerate(row[:6]))
            + ("  " + row[6] if row[6] else "")
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tetray", type=Path, default=ROOT / "target" / "release" / "tetray")
    parser.add_argument("--data", type=Path, default=DATA, help="the shared datasets (default ../shared/data)")
    parser.add_argument(
        "--dataset", choices=["blunt_fin", "default"], help="default: blunt_fin when --data has it, else the built-in dataset"
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[512, 1024])
    parser.add_argument("--coarse-reps", type=int, default=40, help="timed coarse frames per size")
    parser.add_argument("--warmup", type=int, default=5, help="coarse frames not timed first (the stride adapts)")
    parser.add_argument("--cancel-reps", type=int, default=10, help="coarse frames sent while a final renders")
    parser.add_argument("--cancel-after-ms", type=float, default=150, help="how long after the still state")
    parser.add_argument("--final-reps", type=int, default=5, help="final frames per size (each view also rendered by the CLI)")
    parser.add_argument("--render-reps", type=int, default=1, help="tetray render runs per view")
    parser.add_argument("--threads", type=int, help="worker threads for both (default: all cores)")
    parser.add_argument("--out", type=Path, default=HERE / "out" / "view_latency.json")
    parser.add_argument("--setup-seconds", type=float)
    args = parser.parse_args()

    dataset = args.dataset or ("blunt_fin" if (args.data / "blunt_fin" / "bluntfinxyz.bin").exists() else "default")
    if dataset == "default" and not args.dataset:
        log(f"{args.data}/blunt_fin is absent: the built-in default dataset instead")
    mesh_args = dataset_args(dataset, args.data)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = bool(
        subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "crates"], capture_output=True, text=True).stdout.strip()
    )
    results = {
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "loadavg_at_start": os.getloadavg(),
            "tetray_commit": commit,
            "tetray_dirty": dirty,
        },
        "setup_s": args.setup_seconds,
        "dataset": dataset,
        "settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "cases": [],
    }
    with tempfile.TemporaryDirectory(prefix="tetray-view-latency-") as tmp:
        work = Path(tmp)
        log(f"tetray view {' '.join(mesh_args) or '(default dataset)'}")
        viewer = Viewer(args.tetray, mesh_args, args.threads, args.out.with_suffix(".server.log"))
        try:
            hello = viewer.hello
            log(f"connected: session {hello['session']}, {hello['meta']['tets']} tets")
            for size in args.sizes:
                results["cases"].append(measure_size(viewer, args.tetray, mesh_args, size, args, work))
        finally:
            viewer.close()
    args.out.write_text(json.dumps(results, indent=1))
    print(
        f"\ntetray view latency, {dataset} ({hello['meta']['tets']} tets), {os.cpu_count()} cores, load {results['machine']['loadavg_at_start'][0]:.2f}, "
        f"tetray {commit}{' (crates dirty)' if dirty else ''}"
    )
    print_table(results)
    print(f"\n{args.out}")


if __name__ == "__main__":
    main()
