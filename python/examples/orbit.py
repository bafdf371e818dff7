"""Render an orbit around NASA's Blunt Fin (PLOT3D grid + solution) and show it beside its transfer function.

    python python/examples/orbit.py                      # 8 views at 320x320 -> blunt_fin_orbit.png
    python python/examples/orbit.py --frames 12 --size 512 --output fin.png --progress

The data are read from ../shared/data/blunt_fin beside the repository (or --data DIR); without them the
script says so and exits without error. Needs matplotlib (pip install matplotlib).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import tetray

DEFAULT_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "blunt_fin"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder with bluntfinxyz.bin and bluntfinq.bin")
    parser.add_argument("--frames", type=int, default=8, help="views around the fin (azimuth steps of 360/frames)")
    parser.add_argument("--size", type=int, default=320, help="pixels per view (square)")
    parser.add_argument("--scalar", default="density", help="field to render (density, pressure, velocity_magnitude, ...)")
    parser.add_argument("--output", type=Path, default=Path("blunt_fin_orbit.png"), help="the figure to write")
    parser.add_argument("--progress", action="store_true", help="show a progress bar per frame")
    args = parser.parse_args(argv)

    xyz, q = args.data / "bluntfinxyz.bin", args.data / "bluntfinq.bin"
    if not (xyz.exists() and q.exists()):
        print(f"skipping: the Blunt Fin data ({xyz} and {q}) are not there; pass --data DIR")
        return 0
    try:
        import matplotlib
    except ImportError:
        print("skipping: this example needs matplotlib (pip install matplotlib)")
        return 0
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mesh = tetray.read(xyz, q=q)  # 40 x 32 x 32 points, 5 tetrahedra per hexahedron
    print(mesh)
    # Free stream is clear; the shock in front of the fin and the wake show, hot colours densest.
    tf = tetray.TransferFunction.from_matplotlib("turbo", opacity=[(0.0, 0.0), (0.16, 0.0), (0.22, 0.6), (0.4, 2.0), (1.0, 6.0)])
    cameras = tetray.Camera.orbit_frames(mesh, args.frames, azimuth=35, elevation=25, zoom=1.2)
    images = []
    for i, camera in enumerate(cameras):
        image = tetray.render(mesh, args.scalar, camera, tf, size=args.size, progress=args.progress or None)
        s = image.stats
        print(
            f"frame {i + 1}/{len(cameras)}: Prep II {s['prep2_s']:.3f} s, ray casting {s['ray_casting_s']:.3f} s, "
            f"{s['active_pixels']} active pixels, {s['cell_steps']} cell steps, {s['failed_rays']} failed rays"
        )
        images.append(image)

    columns = min(4, len(images))
    rows = math.ceil(len(images) / columns)
    fig = plt.figure(figsize=(3 * columns, 3 * rows + 2.2), constrained_layout=True)
    grid = fig.add_gridspec(rows + 1, columns, height_ratios=[3] * rows + [2])
    for i, image in enumerate(images):
        ax = fig.add_subplot(grid[i // columns, i % columns])
        ax.imshow(image.to_rgba8((0, 0, 0)))
        ax.set_title(f"azimuth {35 + 360 * i / len(images):.0f}°", fontsize=9)
        ax.axis("off")
    tf.plot(ax=fig.add_subplot(grid[rows, :]), data_range=images[0].stats["range"])
    fig.suptitle(f"Blunt Fin, {args.scalar} ({mesh.n_cells} tetrahedra)")
    fig.savefig(args.output, dpi=100)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
