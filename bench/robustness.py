#!/usr/bin/env python3
"""Counts degenerate and failed rays over many random views of the shared datasets.

For each dataset, renders N random views (seeded: azimuth, elevation, roll, zoom, perspective or
orthographic) at the given size with the tetray CLI and sums its counters: rays that needed exact
arithmetic, rays that took the symbolic tie rule, rays lying in a face plane, and failed rays (which
must be 0). Prints a table and exits non-zero if any ray failed.

    python3 bench/robustness.py [--views 100] [--size 512] [--seed 1]
"""
import argparse
import json
import os
import random
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data")
DATASETS = {
    "blunt_fin": ["blunt_fin/bluntfinxyz.bin", "--q", "blunt_fin/bluntfinq.bin", "--scalar", "density"],
    "combustion_chamber": ["combustion_chamber/combxyz.bin", "--q", "combustion_chamber/combq.bin", "--scalar", "density"],
    "lox_post": ["lox_post/postxyz.bin", "--q", "lox_post/postq.bin", "--scalar", "velocity_magnitude"],
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--views", type=int, default=100)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--tetray", default=os.path.join(ROOT, "target", "release", "tetray"))
    args = parser.parse_args()
    if not os.path.isdir(DATA):
        sys.exit(f"robustness: {DATA} is not there; nothing to measure")
    if not os.path.exists(args.tetray):
        subprocess.run(["cargo", "build", "--release", "-p", "tetray-cli"], cwd=ROOT, check=True)
    rng = random.Random(args.seed)
    print(f"{'dataset':<20} {'views':>5} {'rays':>10} {'active':>10} {'exact':>8} {'ties':>8} {'planar':>8} {'failed':>7}")
    any_failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for name, files in DATASETS.items():
            totals = dict(rays=0, active_pixels=0, exact_rays=0, tie_rays=0, planar_rays=0, failed_rays=0)
            mesh_args = [os.path.join(DATA, f) if i % 2 == 0 and i < 3 else f for i, f in enumerate(files)]
            for view in range(args.views):
                camera = ["--azimuth", f"{rng.uniform(-180, 180):.6f}", "--elevation", f"{rng.uniform(-89, 89):.6f}",
                          "--roll", f"{rng.uniform(0, 360):.6f}", "--zoom", f"{rng.uniform(0.8, 2.5):.6f}"]
                if view % 2:
                    camera.append("--ortho")
                stats = os.path.join(tmp, "s.json")
                cmd = [args.tetray, "render", *mesh_args, *camera, "--size", str(args.size), "-q",
                       "-o", os.path.join(tmp, "v.png"), "--stats-json", stats]
                subprocess.run(cmd, check=True)
                frame = json.load(open(stats))["frames"][0]
                totals["rays"] += frame["width"] * frame["height"]
                for key in ("active_pixels", "exact_rays", "tie_rays", "planar_rays", "failed_rays"):
                    totals[key] += frame[key]
            any_failed |= totals["failed_rays"] > 0
            print(f"{name:<20} {args.views:>5} {totals['rays']:>10} {totals['active_pixels']:>10} {totals['exact_rays']:>8} "
                  f"{totals['tie_rays']:>8} {totals['planar_rays']:>8} {totals['failed_rays']:>7}", flush=True)
    sys.exit(1 if any_failed else 0)


if __name__ == "__main__":
    main()
