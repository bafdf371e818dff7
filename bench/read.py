#!/usr/bin/env python3
"""Reading speed: tetray's readers against VTK's on the same large files, in one run.

Run it through `bench/read.sh` (which sets up the venv with vtk and builds the timing example). It writes a
tetrahedral mesh of about 5 M tets (an N^3-point image split by vtkDataSetTriangleFilter into 5 tets per
voxel: N = 100 gives 4.85 M tets, with a Float32 point scalar and a Float32 point vector) with VTK's own
writers in three encodings:

* `vtu-zlib`: vtkXMLUnstructuredGridWriter, appended raw data, vtkZLibDataCompressor (VTK's defaults:
  32 KiB blocks, level 5, UInt64 headers);
* `vtu-raw`: the same, uncompressed;
* `vtk-binary`: vtkUnstructuredGridWriter, BINARY (big-endian; VTK 9 writes the 5.1 layout, OFFSETS and
  CONNECTIVITY as vtktypeint64).

Then, `--reps` times and interleaved (tetray, VTK, next format, ...), each read runs in a fresh process:
tetray's `read_time` example (`tetray_io::read_with_report`: the bytes, decoding, the split into tets and the
engine's mesh validation, what `tetray render --stats-json` reports as `read_s`) and a Python worker that
times `vtkXMLUnstructuredGridReader` / `vtkUnstructuredGridReader` `Update()`. Both read from the page
cache (the first, untimed, round warms it). The table gives the best time of each, MB/s of the file, the
ratio VTK / tetray and the peak RSS (`VmHWM`) of each process; VTK's includes Python and the VTK libraries,
so its growth over the state after `import` is shown too. bench/out/read.json has every time.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

FORMATS = ["vtu-zlib", "vtu-raw", "vtk-binary"]
EXTENSIONS = {"vtu-zlib": "zlib.vtu", "vtu-raw": "raw.vtu", "vtk-binary": "binary.vtk"}


def vmhwm_bytes():
    """This process's peak RSS (`VmHWM`; ru_maxrss of a child is wrong after exec, see README)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return 0


def generate(directory, n, formats):
    """Writes the mesh in each format with VTK's writers; returns {format: path}."""
    import numpy as np
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkFiltersGeneral import vtkDataSetTriangleFilter
    from vtkmodules.vtkIOLegacy import vtkUnstructuredGridWriter
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    image = vtkImageData()
    image.SetDimensions(n, n, n)
    image.SetSpacing(1.0 / (n - 1), 1.0 / (n - 1), 1.0 / (n - 1))
    # Smooth fields that compress like simulation output does (not like zeros).
    axis = np.linspace(0.0, 1.0, n, dtype=np.float64)
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    density = (np.sin(6.0 * x) * np.cos(5.0 * y) + z * z).astype(np.float32).ravel()
    velocity = np.stack([np.sin(3 * y), np.cos(2 * z), x * y], axis=-1).astype(np.float32).reshape(-1, 3)
    for name, values in (("density", density), ("velocity", velocity)):
        array = numpy_to_vtk(values, deep=True)
        array.SetName(name)
        image.GetPointData().AddArray(array)
    split = vtkDataSetTriangleFilter()
    split.SetInputData(image)
    split.Update()
    grid = split.GetOutput()
    paths = {}
    for fmt in formats:
        path = Path(directory) / f"mesh{n}.{EXTENSIONS[fmt]}"
        paths[fmt] = str(path)
        if path.exists():
            continue
        if fmt == "vtk-binary":
            writer = vtkUnstructuredGridWriter()
            writer.SetFileTypeToBinary()
        else:
            writer = vtkXMLUnstructuredGridWriter()
            writer.SetDataModeToAppended()
            writer.EncodeAppendedDataOff()
            if fmt == "vtu-zlib":
                writer.SetCompressorTypeToZLib()
            else:
                writer.SetCompressorTypeToNone()
        writer.SetFileName(str(path))
        writer.SetInputData(grid)
        if not writer.Write():
            raise SystemExit(f"VTK could not write {path}")
    return paths, grid.GetNumberOfPoints(), grid.GetNumberOfCells()


def vtk_worker(fmt, path):
    """One timed VTK read in this process; prints a JSON line."""
    from vtkmodules.vtkIOLegacy import vtkUnstructuredGridReader
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    rss_after_import = vmhwm_bytes()
    reader = vtkUnstructuredGridReader() if fmt == "vtk-binary" else vtkXMLUnstructuredGridReader()
    if fmt == "vtk-binary":
        reader.ReadAllScalarsOn()
        reader.ReadAllVectorsOn()
    reader.SetFileName(path)
    start = time.perf_counter()
    reader.Update()
    read_s = time.perf_counter() - start
    out = reader.GetOutput()
    print(
        json.dumps(
            {
                "read_s": read_s,
                "points": out.GetNumberOfPoints(),
                "cells": out.GetNumberOfCells(),
                "rss_after_import_bytes": rss_after_import,
                "peak_rss_bytes": vmhwm_bytes(),
            }
        )
    )


def run_json(command):
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def machine():
    def git(*args):
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        except OSError:
            return ""

    cpu = ""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "cpu": cpu or platform.processor(),
        "cores": os.cpu_count(),
        "loadavg_at_start": os.getloadavg(),
        "tetray_commit": git("rev-parse", "--short", "HEAD"),
        "tetray_dirty": bool(git("status", "--porcelain", "crates")),
    }


def report(results):
    mb = 1 << 20
    print()
    print(f"{results['tets']} tets, {results['points']} points; best of {results['reps']} reads per reader")
    header = (
        f"{'file':<11} {'MiB':>6}  {'tetray s':>8} {'MiB/s':>6}  {'VTK s':>7} {'MiB/s':>6}  {'VTK/tetray':>10}  "
        f"{'tetray peak MiB':>15}  {'VTK peak MiB':>12} {'(import)':>8}"
    )
    print(header)
    print("-" * len(header))
    for fmt, row in results["formats"].items():
        size = row["bytes"] / mb
        t, v = min(row["tetray_s"]), min(row["vtk_s"])
        print(
            f"{fmt:<11} {size:>6.1f}  {t:>8.3f} {size / t:>6.0f}  {v:>7.3f} {size / v:>6.0f}  {v / t:>9.2f}x  "
            f"{row['tetray_peak_bytes'] / mb:>15.0f}  {row['vtk_peak_bytes'] / mb:>12.0f} "
            f"{row['vtk_import_bytes'] / mb:>8.0f}"
        )
    baselines = {f: r for f, r in results["formats"].items() if r.get("baseline_s")}
    if baselines:
        print(f"\nbaseline ({results.get('baseline', 'another build')}), same rounds:")
        for fmt, row in baselines.items():
            b, t = min(row["baseline_s"]), min(row["tetray_s"])
            print(
                f"{fmt:<11} baseline {b:.3f} s, peak {row['baseline_peak_bytes'] / mb:.0f} MiB; "
                f"this build {t:.3f} s ({b / t:.2f}x faster), peak {row['tetray_peak_bytes'] / mb:.0f} MiB"
            )
    print(
        "(VTK/tetray above 1: tetray is faster. VTK's peak includes Python and the VTK libraries; "
        "(import) is its RSS after import, before reading)"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--read-time", help="tetray-io's read_time example (bench/read.sh builds it)")
    parser.add_argument(
        "--baseline", help="another read_time binary (an earlier commit's) timed in the same rounds, for a before/after"
    )
    parser.add_argument("--n", type=int, default=100, help="points per side of the image (100: 4.85 M tets)")
    parser.add_argument("--reps", type=int, default=5, help="timed reads per reader and file (best is shown)")
    parser.add_argument("--formats", nargs="+", default=FORMATS, choices=FORMATS)
    parser.add_argument("--dir", help="where the files are written and reused (default: a temporary directory)")
    parser.add_argument("--json", default=str(HERE / "out" / "read.json"))
    parser.add_argument("--report", metavar="JSON", help="reprint the table of an earlier run")
    parser.add_argument("--vtk-worker", nargs=2, metavar=("FORMAT", "FILE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.vtk_worker:
        vtk_worker(*args.vtk_worker)
        return
    if args.report:
        report(json.loads(Path(args.report).read_text()))
        return
    if not args.read_time:
        parser.error("--read-time is needed (bench/read.sh passes it)")
    with tempfile.TemporaryDirectory(prefix="tetray-read-") as tmp:
        directory = args.dir or tmp
        os.makedirs(directory, exist_ok=True)
        start = time.perf_counter()
        paths, points, cells = generate(directory, args.n, args.formats)
        print(f"files written in {time.perf_counter() - start:.1f} s in {directory}", file=sys.stderr)
        results = {
            "machine": machine(),
            "n": args.n,
            "points": points,
            "tets": cells,
            "reps": args.reps,
            "baseline": args.baseline,
            "formats": {},
        }
        for fmt in args.formats:
            results["formats"][fmt] = {
                "file": paths[fmt],
                "bytes": os.path.getsize(paths[fmt]),
                "tetray_s": [],
                "vtk_s": [],
                "tetray_peak_bytes": 0,
                "vtk_peak_bytes": 0,
                "vtk_import_bytes": 0,
                "baseline_s": [],
                "baseline_peak_bytes": 0,
            }
        worker = [sys.executable, str(Path(__file__).resolve()), "--vtk-worker"]
        # Round 0 warms the page cache and is not counted.
        for rep in range(args.reps + 1):
            for fmt in args.formats:
                row = results["formats"][fmt]
                t = run_json([args.read_time, paths[fmt]])
                v = run_json([*worker, fmt, paths[fmt]])
                if t["tets"] != cells or v["cells"] != cells:
                    raise SystemExit(f"{fmt}: tetray read {t['tets']} tets, VTK {v['cells']} cells, expected {cells}")
                if rep == 0:
                    continue
                if args.baseline:
                    b = run_json([args.baseline, paths[fmt]])
                    row["baseline_s"].append(b["read_s"])
                    row["baseline_peak_bytes"] = max(row["baseline_peak_bytes"], b["peak_rss_bytes"])
                row["tetray_s"].append(t["read_s"])
                row["vtk_s"].append(v["read_s"])
                row["tetray_peak_bytes"] = max(row["tetray_peak_bytes"], t["peak_rss_bytes"])
                row["vtk_peak_bytes"] = max(row["vtk_peak_bytes"], v["peak_rss_bytes"])
                row["vtk_import_bytes"] = max(row["vtk_import_bytes"], v["rss_after_import_bytes"])
                print(f"  {fmt} round {rep}: tetray {t['read_s']:.3f} s, VTK {v['read_s']:.3f} s", file=sys.stderr)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=1))
    report(results)


if __name__ == "__main__":
    main()
