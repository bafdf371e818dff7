#!/usr/bin/env python3
"""tetray against VTK 9.7.1 on the seed paper's datasets, in one run.

Run it through `bench/run.sh` (which sets up the venv with vtk and numpy, EGL and the release CLI). For each
dataset and image size, every renderer runs in its own process, on the same tetrahedral mesh, with the same
camera, transfer function, scalar range, opacity unit distance, image size and black background:

* tetray (the CLI, `--stats-json`), exact and bunyk integrators;
* VTK's vtkUnstructuredGridVolumeRayCastMapper (Bunyk ray cast function) and vtkProjectedTetrahedraMapper
  (and vtkUnstructuredGridVolumeZSweepMapper with --zsweep).

Each renderer draws one first frame (reported separately: tetray's includes Prep I, VTK's its own set-up:
Bunyk's face lists, the pre-integration table, ...) and then --frames timed frames of the same view. The
table gives medians and ratios, peak RSS of each process and how far each image is from tetray's exact
image; bench/out/results.json has every number. See bench/README.md.
"""

import argparse
import json
import math
import os
import platform
import statistics
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

DATASETS = {
    "blunt_fin": {
        "title": "Blunt Fin",
        "xyz": "blunt_fin/bluntfinxyz.bin",
        "q": "blunt_fin/bluntfinq.bin",
        "tetray_scalar": "density",
        "vtk_function": 100,  # vtkMultiBlockPLOT3DReader: density
        "vtk_array": "Density",
    },
    "combustion_chamber": {
        "title": "Combustion Chamber",
        "xyz": "combustion_chamber/combxyz.bin",
        "q": "combustion_chamber/combq.bin",
        "tetray_scalar": "density",
        "vtk_function": 100,
        "vtk_array": "Density",
    },
    "lox_post": {
        "title": "LOX post",
        "xyz": "lox_post/postxyz.bin",
        "q": "lox_post/postq.bin",
        # rho is identically 1 in this solution; VTK's LOx example shows function 153, |rho u| / rho.
        "tetray_scalar": "velocity_magnitude",
        "vtk_function": 153,
        "vtk_array": "VelocityMagnitude",
    },
}

# The transfer function, in the paper's format (scalar in 0..255 over [lo, hi], r g b in [0, 1], opacity).
# Colour and opacity nodes coincide (the paper's format forces it): VTK's PartialPreIntegration splits a
# segment only at the colour nodes and the *first* opacity node (a loop bound bug), so with nodes that
# coincide it still splits at every node. Opacities stay <= 1 because vtkProjectedTetrahedraMapper stores
# them as 8-bit values (clamped to [0, 1]).
TRANSFER_FUNCTION = [
    (0.0, 0.00, 0.00, 0.00, 0.00),
    (40.0, 0.10, 0.20, 0.90, 0.02),
    (90.0, 0.00, 0.80, 0.90, 0.10),
    (140.0, 0.20, 0.90, 0.20, 0.30),
    (190.0, 1.00, 0.85, 0.10, 0.60),
    (255.0, 1.00, 0.15, 0.05, 1.00),
]

RENDERERS = [
    "tetray-exact",
    "tetray-exact-et",
    "tetray-bunyk",
    "tetray-mip",
    "tetray-exact-1ray",
    "tetray-mip-1ray",
    "vtk-raycast",
    "vtk-pt",
    "vtk-zsweep",
]
LABELS = {
    "tetray-exact": "tetray exact",
    "tetray-exact-et": "tetray ex ET",
    "tetray-bunyk": "tetray bunyk",
    "tetray-mip": "tetray MIP",
    # The walk one ray at a time (`--walk one-ray`): the renderer as it was before the eight-ray lanes,
    # the same arithmetic and image, for the lanes' speed-up in the same run.
    "tetray-exact-1ray": "exact, 1 ray",
    "tetray-mip-1ray": "MIP, 1 ray",
    # `--baseline`: the CLI built at another commit (bench/run.sh's BENCH_BASELINE), its default walk.
    "tetray-exact-base": "exact @ base",
    "tetray-mip-base": "MIP @ base",
    "vtk-raycast": "VTK ray cast",
    "vtk-pt": "VTK PT",
    "vtk-zsweep": "VTK ZSweep",
}
VTK_INTEGRATORS = {
    # name -> class (None: the mapper's own choice, which for point scalars with independent components is
    # vtkUnstructuredGridPreIntegration, a table built with vtkUnstructuredGridPartialPreIntegration).
    "default": None,
    "preintegration": "vtkUnstructuredGridPreIntegration",
    "partial": "vtkUnstructuredGridPartialPreIntegration",
    "linear": "vtkUnstructuredGridLinearRayIntegrator",
    "homogeneous": "vtkUnstructuredGridHomogeneousRayIntegrator",
}
# VTK's ray cast mapper stops a ray once its opacity reaches 0.99 (CastRays: `while (color[3] < 0.99)`);
# the "tetray ex ET" row renders tetray's exact image with the same early termination.
VTK_EARLY_TERMINATION = 0.99
# Image difference against tetray exact above which a row is flagged (8-bit units, all pixels).
FLAG_MEAN = 5.0
FLAG_FRACTION = 0.10


# --------------------------------------------------------------------------------------------------------
# Camera: tetray's Camera::orbit (crates/tetray/src/camera.rs), which follows vtkCamera, reimplemented so
# that both renderers get the same explicit position / focal point / view up / view angle.


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _normalize(a):
    n = math.sqrt(_dot(a, a))
    return [a[0] / n, a[1] / n, a[2] / n]


def _rotate(v, k, angle):
    s, c = math.sin(angle), math.cos(angle)
    kxv = _cross(k, v)
    kdv = _dot(k, v)
    return [v[i] * c + kxv[i] * s + k[i] * kdv * (1.0 - c) for i in range(3)]


def orbit_camera(bmin, bmax, azimuth=30.0, elevation=20.0, roll=0.0, view_angle=30.0):
    """The camera of `tetray render --azimuth A --elevation E --roll R --view-angle V` (zoom 1)."""
    center = [0.5 * (bmin[i] + bmax[i]) for i in range(3)]
    diagonal = math.sqrt(sum((bmax[i] - bmin[i]) ** 2 for i in range(3)))
    radius = max(0.5 * diagonal, sys.float_info.min)
    half = math.radians(0.5 * view_angle)
    distance = radius / math.sin(half)  # the bounding sphere just fits the vertical view angle
    direction = [0.0, 0.0, 1.0]  # focal point -> camera
    up = [0.0, 1.0, 0.0]
    direction = _rotate(direction, up, math.radians(azimuth))
    right = _normalize(_cross(up, direction))
    direction = _rotate(direction, right, math.radians(elevation))
    up = _normalize(_cross(direction, right))
    up = _rotate(up, direction, -math.radians(roll))
    position = [center[i] + distance * direction[i] for i in range(3)]
    return {"position": position, "focal_point": center, "view_up": up, "view_angle": view_angle}


# --------------------------------------------------------------------------------------------------------
# Processes


def read_status(pid="self"):
    """VmHWM and VmRSS of a process in bytes (Linux)."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(("VmHWM:", "VmRSS:")):
                    key, value = line.split(":", 1)
                    out[key] = int(value.split()[0]) * 1024
    except OSError:
        pass
    return out


def run_measured(cmd, log_path, timeout, env=None):
    """Runs `cmd` in its own process; returns (exit code or None on time-out, wall seconds, peak RSS bytes,
    stdout text). The peak is the largest VmHWM seen while polling /proc/PID/status every 20 ms (the
    renderers also report their own VmHWM at the end, which the callers take when larger). Not ru_maxrss:
    Linux carries the forking parent's high-water mark through exec into the child's ru_maxrss, so it
    would include this script's own memory."""
    with open(log_path, "w") as log:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, env=env, text=True)
        peak = [0]
        done = threading.Event()

        def poll():
            while not done.wait(0.02):
                peak[0] = max(peak[0], read_status(proc.pid).get("VmHWM", 0))
                if time.perf_counter() - start > timeout:
                    proc.kill()
                    peak.append("killed")
                    return

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        stdout = proc.stdout.read()
        proc.wait()
        wall = time.perf_counter() - start
        done.set()
        poller.join()
        proc.stdout.close()
    if "killed" in peak:
        return None, wall, peak[0], stdout
    return proc.returncode, wall, peak[0], stdout


def worker_result(stdout):
    for line in reversed(stdout.splitlines()):
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    return None


# --------------------------------------------------------------------------------------------------------
# VTK worker (runs in its own process: `bench.py --worker SPEC_JSON`)


def vtk_load(spec):
    """Reads the PLOT3D grid and solution and splits it into tets like the paper (5 per hexahedron)."""
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid
    from vtkmodules.vtkFiltersGeneral import vtkDataSetTriangleFilter
    from vtkmodules.vtkIOParallel import vtkMultiBlockPLOT3DReader

    reader = vtkMultiBlockPLOT3DReader()
    reader.SetXYZFileName(spec["xyz"])
    reader.SetQFileName(spec["q"])
    reader.AutoDetectFormatOn()
    reader.SetScalarFunctionNumber(spec["vtk_function"])
    reader.Update()
    grid = reader.GetOutput().GetBlock(0)
    tri = vtkDataSetTriangleFilter()
    tri.SetInputData(grid)
    tri.Update()
    mesh = vtkUnstructuredGrid()
    mesh.ShallowCopy(tri.GetOutput())
    # Keep only the rendered field (the reader also computes momentum, energy, IBlank).
    pd = mesh.GetPointData()
    for name in [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]:
        if name != spec["vtk_array"]:
            pd.RemoveArray(name)
    pd.SetActiveScalars(spec["vtk_array"])
    del reader, tri, grid
    return mesh


def vtk_meta(spec):
    from vtkmodules.util.numpy_support import vtk_to_numpy

    mesh = vtk_load(spec)
    pts = vtk_to_numpy(mesh.GetPoints().GetData()).astype("float64")
    lo, hi = mesh.GetPointData().GetArray(spec["vtk_array"]).GetRange()
    return {
        "points": mesh.GetNumberOfPoints(),
        "tets": mesh.GetNumberOfCells(),
        "bounds_min": pts.min(axis=0).tolist(),
        "bounds_max": pts.max(axis=0).tolist(),
        "range": [float(lo), float(hi)],
    }


def vtk_render(spec):
    import numpy as np
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkVersion
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (OpenGL implementations of the window etc.)
    import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401  (vtkOpenGLProjectedTetrahedraMapper)
    import vtkmodules.vtkRenderingVolume as rv
    from vtkmodules.vtkRenderingCore import (
        vtkColorTransferFunction,
        vtkRenderer,
        vtkRenderWindow,
        vtkVolume,
        vtkVolumeProperty,
        vtkWindowToImageFilter,
    )
    from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction

    info = {"vtk_version": vtkVersion.GetVTKVersion(), "rss_after_import": read_status().get("VmRSS")}
    t = time.perf_counter()
    mesh = vtk_load(spec)
    info["load_s"] = time.perf_counter() - t
    info["rss_after_load"] = read_status().get("VmRSS")
    info["tets"] = mesh.GetNumberOfCells()

    lo, hi = spec["range"]
    color = vtkColorTransferFunction()
    opacity = vtkPiecewiseFunction()
    for s, r, g, b, o in spec["tf"]:
        x = lo + (hi - lo) * s / 255.0
        color.AddRGBPoint(x, r, g, b)
        # Same number as tetray's: VTK's unstructured mappers read opacity / unit distance as an
        # extinction coefficient (see README), exactly tetray's model.
        opacity.AddPoint(x, o)
    prop = vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(spec["unit_distance"])
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    prop.IndependentComponentsOn()

    kind = spec["renderer"]
    if kind == "vtk-raycast":
        mapper = rv.vtkUnstructuredGridVolumeRayCastMapper()
        mapper.SetRayCastFunction(rv.vtkUnstructuredGridBunykRayCastFunction())
        integrator = VTK_INTEGRATORS[spec["vtk_integrator"]]
        if integrator:
            mapper.SetRayIntegrator(getattr(rv, integrator)())
        mapper.SetAutoAdjustSampleDistances(0)  # else it renders fewer rays to meet a frame rate
        mapper.SetImageSampleDistance(1.0)
        if spec.get("threads"):
            mapper.SetNumberOfThreads(spec["threads"])
        info["threads"] = mapper.GetNumberOfThreads()
        info["integrator"] = integrator or "vtkUnstructuredGridPreIntegration (mapper default)"
        info["ray_cast_function"] = mapper.GetRayCastFunction().GetClassName()
    elif kind == "vtk-zsweep":
        mapper = rv.vtkUnstructuredGridVolumeZSweepMapper()
        mapper.SetAutoAdjustSampleDistances(0)
        mapper.SetImageSampleDistance(1.0)
        info["threads"] = 1
        info["integrator"] = "mapper default"
    elif kind == "vtk-pt":
        mapper = rv.vtkProjectedTetrahedraMapper()
        info["threads"] = "llvmpipe"
        info["visibility_sort"] = mapper.GetVisibilitySort().GetClassName()
    else:
        raise ValueError(kind)
    info["mapper"] = mapper.GetClassName()
    mapper.SetInputData(mesh)
    mapper.SetScalarModeToUsePointFieldData()
    mapper.SelectScalarArray(spec["vtk_array"])

    volume = vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)
    width = height = spec["size"]
    ren = vtkRenderer()
    ren.SetBackground(0.0, 0.0, 0.0)
    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetMultiSamples(0)
    win.SetSize(width, height)
    win.AddRenderer(ren)
    t = time.perf_counter()
    win.Render()  # the OpenGL context, before the volume is added: not part of any frame
    info["context_s"] = time.perf_counter() - t
    info["render_window"] = win.GetClassName()
    ren.AddVolume(volume)
    cam = ren.GetActiveCamera()
    c = spec["camera"]
    cam.SetPosition(*c["position"])
    cam.SetFocalPoint(*c["focal_point"])
    cam.SetViewUp(*c["view_up"])
    cam.SetViewAngle(c["view_angle"])
    ren.ResetCameraClippingRange()

    times = []
    for _ in range(spec["frames"] + 1):
        cam.Modified()
        t = time.perf_counter()
        win.Render()
        times.append(time.perf_counter() - t)
    info["first_s"] = times[0]
    info["frame_s"] = times[1:]

    grab = vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.ShouldRerenderOff()
    grab.Update()
    img = vtk_to_numpy(grab.GetOutput().GetPointData().GetScalars()).reshape(height, width, 3)[::-1]
    np.save(spec["image"], np.ascontiguousarray(img))
    status = read_status()
    info["vmhwm"] = status.get("VmHWM")
    return info


def worker_main(spec_json):
    spec = json.loads(spec_json)
    result = vtk_meta(spec) if spec["mode"] == "meta" else vtk_render(spec)
    sys.stdout.write("RESULT " + json.dumps(result) + "\n")
    sys.stdout.flush()


# --------------------------------------------------------------------------------------------------------
# Images


def to8(rgb):
    import numpy as np

    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)  # as tetray's PNG


def load_tetray_image(path):
    import numpy as np

    a = np.load(path)  # H x W x 4 premultiplied RGBA; over black, the colour is the RGB
    return to8(a[..., :3].astype(np.float64))


def image_difference(ref, img):
    import numpy as np

    d = np.abs(ref.astype(np.int16) - img.astype(np.int16))
    covered = (ref.max(axis=-1) > 0) | (img.max(axis=-1) > 0)
    per_channel = d.reshape(-1, 3).mean(axis=0)
    return {
        "mean_abs_rgb": [round(float(x), 3) for x in per_channel],
        "mean_abs": round(float(per_channel.max()), 3),
        "mean_abs_covered": round(float(d[covered].mean()), 3) if covered.any() else 0.0,
        "fraction_gt10": round(float((d.max(axis=-1) > 10).mean()), 5),
        "max_abs": int(d.max()),
        "covered_pixels": int(covered.sum()),
        "flagged": bool(per_channel.max() > FLAG_MEAN or (d.max(axis=-1) > 10).mean() > FLAG_FRACTION),
    }


def write_png(path, rgb):
    """A minimal 8-bit RGB PNG writer (no imaging library in the venv)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


def write_montage(path, images):
    """Images side by side, then |difference to the first| x4 for each of the others."""
    import numpy as np

    ref = images[0]
    row1 = np.concatenate(images, axis=1)
    diffs = [np.zeros_like(ref)] + [
        np.clip(np.abs(ref.astype(np.int16) - im.astype(np.int16)) * 4, 0, 255).astype(np.uint8) for im in images[1:]
    ]
    write_png(path, np.concatenate([row1, np.concatenate(diffs, axis=1)], axis=0))


# --------------------------------------------------------------------------------------------------------
# Renderer runs


def fmt_float(x):
    return repr(float(x))


def run_tetray(args, ds, meta, case, integrator, early_termination, outdir, timeout, walk="auto", baseline=False):
    cam = case["camera"]
    stem = outdir / (
        "tetray-" + integrator + ("-et" if early_termination else "") + ("-1ray" if walk != "auto" else "")
        + ("-base" if baseline else "")
    )  # fmt: skip
    frames = args.frames + 1
    cmd = [
        str(args.baseline if baseline else args.tetray), "render", str(ds["xyz_path"]), "--q", str(ds["q_path"]),
        "--scalar", ds["tetray_scalar"],
        "--size", str(case["size"]),
        "--frames", str(frames),
        "--position", ",".join(fmt_float(v) for v in cam["position"]),
        "--focal", ",".join(fmt_float(v) for v in cam["focal_point"]),
        "--up", ",".join(fmt_float(v) for v in cam["view_up"]),
        "--view-angle", fmt_float(cam["view_angle"]),
        "--tf", str(case["tf_path"]),
        "--range", fmt_float(meta["range"][0]), fmt_float(meta["range"][1]),
        "--unit-distance", fmt_float(case["unit_distance"]),
        "--integrator", integrator,
        "--background", "0,0,0",
        "--stats-json", f"{stem}.json",
        "--float-output", f"{stem}.npy",
        "-o", f"{stem}.png",
        "--quiet",
    ]  # fmt: skip
    if not baseline:  # a baseline may predate --walk; it runs its own default
        cmd += ["--walk", walk]
    if early_termination:
        cmd += ["--early-termination", fmt_float(early_termination)]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    rc, wall, rss, _ = run_measured(cmd, f"{stem}.log", timeout)
    if rc != 0:
        return {"error": f"exit {rc}, see {stem}.log", "command": cmd}
    stats = json.loads(Path(f"{stem}.json").read_text())
    fr = stats["frames"]
    digits = max(3, len(str(frames - 1)))
    names = [f"{stem}_{i:0{digits}d}" for i in range(frames)] if frames > 1 else [str(stem)]
    image = load_tetray_image(f"{names[-1]}.npy")
    for n in names[:-1]:  # keep the last frame's files only
        for ext in (".npy", ".png"):
            Path(n + ext).unlink(missing_ok=True)
    per_frame = [f["prep2_s"] + f["ray_casting_s"] for f in fr]
    steady = fr[1:] if len(fr) > 1 else fr
    return {
        "read_s": fr[0]["read_s"],
        "prep1_s": fr[0].get("reorder_s", 0.0) + fr[0]["connectivity_s"],
        "first_s": fr[0].get("reorder_s", 0.0) + fr[0]["connectivity_s"] + per_frame[0],
        "frame_s": per_frame[1:] if len(per_frame) > 1 else per_frame,
        "prep2_s": [f["prep2_s"] for f in steady],
        "ray_casting_s": [f["ray_casting_s"] for f in steady],
        "steps_per_second_per_core": statistics.median(f["steps_per_second_per_core"] for f in steady),
        "cell_steps": fr[-1]["cell_steps"],
        "active_pixels": fr[-1]["active_pixels"],
        "failed_rays": max(f["failed_rays"] for f in fr),
        "threads": fr[0]["threads"],
        "tets": stats["tets"],
        "bytes_per_tet": stats.get("bytes_per_tet"),
        "peak_rss": max(rss, fr[-1]["peak_rss_bytes"] or 0),
        "peak_rss_polled": rss,
        "peak_rss_reported": fr[-1]["peak_rss_bytes"],
        "process_wall_s": wall,
        "image": image,
        "image_file": f"{names[-1]}.png",
        "command": cmd,
    }


def run_vtk(args, ds, meta, case, renderer, outdir, timeout, env):
    image_path = outdir / f"{renderer}.npy"
    spec = {
        "mode": "render",
        "renderer": renderer,
        "xyz": str(ds["xyz_path"]),
        "q": str(ds["q_path"]),
        "vtk_function": ds["vtk_function"],
        "vtk_array": ds["vtk_array"],
        "range": meta["range"],
        "tf": TRANSFER_FUNCTION,
        "unit_distance": case["unit_distance"],
        "camera": case["camera"],
        "size": case["size"],
        "frames": args.frames,
        "image": str(image_path),
        "vtk_integrator": args.vtk_integrator,
        "threads": args.threads,
    }
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)]
    rc, wall, rss, stdout = run_measured(cmd, outdir / f"{renderer}.log", timeout, env)
    res = worker_result(stdout)
    if rc != 0 or res is None:
        why = "timed out" if rc is None else f"exit {rc}"
        return {"error": f"{why}, see {outdir / (renderer + '.log')}"}
    import numpy as np

    res["image"] = np.load(image_path)
    image_path.unlink()
    write_png(outdir / f"{renderer}.png", res["image"])
    res["image_file"] = str(outdir / f"{renderer}.png")
    res["peak_rss"] = max(rss, res.get("vmhwm") or 0)
    res["peak_rss_polled"] = rss
    res["process_wall_s"] = wall
    return res


def verify_camera(args, ds, meta, tf_path, outdir):
    """Renders a small image with tetray's own orbit and with the Python camera: they must agree."""
    import numpy as np

    cam = orbit_camera(meta["bounds_min"], meta["bounds_max"], args.azimuth, args.elevation, args.roll)
    common = [
        str(args.tetray), "render", str(ds["xyz_path"]), "--q", str(ds["q_path"]), "--scalar", ds["tetray_scalar"],
        "--size", "96", "--tf", str(tf_path), "--quiet",
    ]  # fmt: skip
    a = outdir / "camera-orbit"
    b = outdir / "camera-explicit"
    subprocess.run(
        common + ["--azimuth", fmt_float(args.azimuth), "--elevation", fmt_float(args.elevation),
                  "--roll", fmt_float(args.roll), "-o", f"{a}.png", "--float-output", f"{a}.npy"],
        check=True,
    )  # fmt: skip
    subprocess.run(
        common + ["--position", ",".join(map(fmt_float, cam["position"])),
                  "--focal", ",".join(map(fmt_float, cam["focal_point"])),
                  "--up", ",".join(map(fmt_float, cam["view_up"])), "-o", f"{b}.png", "--float-output", f"{b}.npy"],
        check=True,
    )  # fmt: skip
    diff = float(np.abs(np.load(f"{a}.npy") - np.load(f"{b}.npy")).max())
    for p in (a, b):
        for ext in (".png", ".npy"):
            Path(f"{p}{ext}").unlink(missing_ok=True)
    return diff


# --------------------------------------------------------------------------------------------------------
# Report


def med(xs):
    return statistics.median(xs) if xs else float("nan")


def mb(b):
    return b / 1048576.0 if b else float("nan")


def print_case(title, tets, size, frames, rows):
    print(f"\n{title} ({tets:,} tets), {size}x{size}, median of {frames} frames after the first".replace(",", " "))
    head = (
        f"{'renderer':<14} {'frame s':>8} {'first s':>8} {'x tetray':>9} {'peak MB':>8} {'x RSS':>6} "
        f"{'img Δ mean (R,G,B)':>22} {'>10':>7} {'flag':>5} {'Msteps/s/core':>14} {'thr':>4}"
    )
    print(head)
    print("-" * len(head))
    ref = rows.get("tetray-exact")
    for name, r in rows.items():
        if "error" in r:
            print(f"{LABELS[name]:<14} {r['error']}")
            continue
        f = med(r["frame_s"])
        ratio = f / med(ref["frame_s"]) if ref and "error" not in ref else float("nan")
        rss_ratio = r["peak_rss"] / ref["peak_rss"] if ref and "error" not in ref else float("nan")
        d = r.get("diff")
        if d is None:
            dtxt, ftxt, flag = "reference", "", ""
        else:
            dtxt = f"{d['mean_abs']:.2f} ({','.join(f'{x:.1f}' for x in d['mean_abs_rgb'])})"
            ftxt = f"{100 * d['fraction_gt10']:.1f}%"
            flag = "FLAG" if d["flagged"] else "ok"
            if name in ("tetray-bunyk", "tetray-mip", "tetray-mip-1ray", "tetray-mip-base"):
                flag = "model"  # another optical model (additive opacity, MIP): not expected to match
        steps = f"{r['steps_per_second_per_core'] / 1e6:.2f}" if "steps_per_second_per_core" in r else ""
        print(
            f"{LABELS[name]:<14} {f:>8.3f} {r['first_s']:>8.3f} {ratio:>9.2f} {mb(r['peak_rss']):>8.0f} "
            f"{rss_ratio:>6.2f} {dtxt:>22} {ftxt:>7} {flag:>5} {steps:>14} {str(r.get('threads', '')):>4}"
        )


def summary_table(results):
    print("\nSummary (medians; ratios are VTK / tetray exact)")
    head = (
        f"{'dataset':<20} {'size':>5} {'exact s':>8} {'ex ET s':>8} {'bunyk s':>8} {'VTK RC s':>9} {'RC/ex':>6} {'VTK PT s':>9} "
        f"{'PT/ex':>6} {'RC/ET':>6} {'RSS ex MB':>10} {'RSS RC MB':>10} {'RSS PT MB':>10} {'Δ RC':>6} {'Δ PT':>6} "
        f"{'Msteps/s/core ex, 1 ray, x':>27} {'MIP, 1 ray, x':>20}"
        + (f" {'ex, base, x':>18} {'MIP, base, x':>18}" if results["settings"].get("baseline") else "")
    )
    print(head)
    print("-" * len(head))
    for case in results["cases"]:
        r = case["renderers"]

        def t(name):
            x = r.get(name)
            return med(x["frame_s"]) if x and "error" not in x else float("nan")

        def rss(name):
            x = r.get(name)
            return mb(x["peak_rss"]) if x and "error" not in x else float("nan")

        def d(name):
            x = r.get(name)
            return x["diff"]["mean_abs"] if x and "diff" in x else float("nan")

        def steps(name):
            x = r.get(name)
            return x["steps_per_second_per_core"] / 1e6 if x and "steps_per_second_per_core" in x else float("nan")

        def speedup(fast, slow):
            a, b = steps(fast), steps(slow)
            return f"{a:.1f}, {b:.1f}, {a / b:.2f}"

        ex = t("tetray-exact")
        print(
            f"{case['title']:<20} {case['size']:>5} {ex:>8.3f} {t('tetray-exact-et'):>8.3f} {t('tetray-bunyk'):>8.3f} {t('vtk-raycast'):>9.3f} "
            f"{t('vtk-raycast') / ex:>6.2f} {t('vtk-pt'):>9.3f} {t('vtk-pt') / ex:>6.2f} {t('vtk-raycast') / t('tetray-exact-et'):>6.2f} "
            f"{rss('tetray-exact'):>10.0f} {rss('vtk-raycast'):>10.0f} {rss('vtk-pt'):>10.0f} {d('vtk-raycast'):>6.2f} {d('vtk-pt'):>6.2f} "
            f"{speedup('tetray-exact', 'tetray-exact-1ray'):>27} {speedup('tetray-mip', 'tetray-mip-1ray'):>20}"
            + (
                f" {speedup('tetray-exact', 'tetray-exact-base'):>18} {speedup('tetray-mip', 'tetray-mip-base'):>18}"
                if results["settings"].get("baseline")
                else ""
            )
        )
    if results["settings"].get("baseline"):
        print(f"base: {results['settings']['baseline']}")


def strip_images(obj):
    if isinstance(obj, dict):
        return {k: strip_images(v) for k, v in obj.items() if k != "image"}
    if isinstance(obj, list):
        return [strip_images(v) for v in obj]
    return obj


def machine_info():
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()}
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info["loadavg_at_start"] = os.getloadavg()
    try:
        info["tetray_commit"] = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
        info["tetray_dirty"] = bool(
            subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "crates"], capture_output=True, text=True)
            .stdout.strip()
        )
    except OSError:
        pass
    return info


def report(results):
    for case in results["cases"]:
        for r in case["renderers"].values():
            d = r.get("diff")
            if d:
                d["flagged"] = bool(d["mean_abs"] > FLAG_MEAN or d["fraction_gt10"] > FLAG_FRACTION)
        print_case(case["title"], case["tets"], case["size"], results["settings"]["frames"], case["renderers"])
    summary_table(results)
    m = results.get("machine", {})
    print(f"\n{m.get('cpu', '?')}, {m.get('cpus', '?')} cores, load average at start {m.get('loadavg_at_start')}; "
          f"setup {results.get('setup_s')} s, benchmark {results.get('bench_s', 0):.0f} s")  # fmt: skip


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--datasets", nargs="+", default=list(DATASETS), choices=list(DATASETS))
    p.add_argument("--sizes", nargs="+", type=int, default=[512, 1024])
    p.add_argument("--frames", type=int, default=3, help="timed frames after the first (default 3)")
    p.add_argument("--renderers", nargs="+", default=None, choices=RENDERERS,
                   help="default: all but vtk-zsweep")  # fmt: skip
    p.add_argument("--zsweep", action="store_true", help="also run vtkUnstructuredGridVolumeZSweepMapper (slow)")
    p.add_argument("--vtk-integrator", default="default", choices=list(VTK_INTEGRATORS),
                   help="ray integrator of VTK's ray cast mapper (default: the mapper's own choice)")  # fmt: skip
    p.add_argument("--threads", type=int, default=None, help="threads for tetray and VTK's ray cast mapper")
    p.add_argument("--azimuth", type=float, default=30.0)
    p.add_argument("--elevation", type=float, default=20.0)
    p.add_argument("--roll", type=float, default=0.0)
    p.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    p.add_argument("--tetray", type=Path, default=ROOT / "target" / "release" / "tetray")
    p.add_argument("--baseline", type=Path, default=None,
                   help="a tetray CLI built at another commit: adds its exact and MIP rows and their ratios")  # fmt: skip
    p.add_argument("--baseline-label", default=None, help="what --baseline is (default: its path)")
    p.add_argument("--out", type=Path, default=HERE / "out")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per renderer process")
    p.add_argument("--report", type=Path, metavar="RESULTS_JSON",
                   help="print the tables of an earlier run's results.json (flags by the current thresholds)")  # fmt: skip
    p.add_argument("--setup-seconds", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--worker", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker_main(args.worker)
        return
    if args.report:
        report(json.loads(args.report.read_text()))
        return
    if args.frames < 1:
        p.error("--frames must be at least 1")
    renderers = args.renderers or [r for r in RENDERERS if r != "vtk-zsweep"]
    if args.zsweep and "vtk-zsweep" not in renderers:
        renderers.append("vtk-zsweep")
    if not args.tetray.exists():
        p.error(f"{args.tetray} does not exist: cargo build --release -p tetray-cli (bench/run.sh does it)")
    if args.baseline:
        if not args.baseline.exists():
            p.error(f"--baseline {args.baseline} does not exist")
        renderers += [r for r in ("tetray-exact-base", "tetray-mip-base") if r not in renderers]
    env = dict(os.environ)
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    args.out.mkdir(parents=True, exist_ok=True)
    results = {
        "machine": machine_info(),
        "setup_s": args.setup_seconds,
        "settings": {
            "frames": args.frames,
            "renderers": renderers,
            "vtk_integrator": args.vtk_integrator,
            "threads": args.threads,
            "transfer_function": TRANSFER_FUNCTION,
            "orbit": {"azimuth": args.azimuth, "elevation": args.elevation, "roll": args.roll, "view_angle": 30.0},
            "flag": {"mean_abs": FLAG_MEAN, "fraction_gt10": FLAG_FRACTION},
            "baseline": (args.baseline_label or str(args.baseline)) if args.baseline else None,
        },
        "cases": [],
    }
    tf_path = args.out / "transfer_function.tf"
    tf_path.write_text(
        "# bench/bench.py: scalar(0..255) r g b opacity (extinction per unit distance)\n"
        + "".join(f"{s} {r} {g} {b} {o}\n" for s, r, g, b, o in TRANSFER_FUNCTION)
    )
    started = time.perf_counter()
    for key in args.datasets:
        ds = dict(DATASETS[key])
        ds["xyz_path"] = args.data / ds["xyz"]
        ds["q_path"] = args.data / ds["q"]
        if not ds["xyz_path"].exists():
            print(f"skipping {ds['title']}: {ds['xyz_path']} not found")
            continue
        spec = {"mode": "meta", "xyz": str(ds["xyz_path"]), "q": str(ds["q_path"]),
                "vtk_function": ds["vtk_function"], "vtk_array": ds["vtk_array"]}  # fmt: skip
        rc, _, _, stdout = run_measured(
            [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)],
            args.out / f"{key}-meta.log", args.timeout, env,
        )  # fmt: skip
        meta = worker_result(stdout)
        if rc != 0 or meta is None:
            print(f"skipping {ds['title']}: VTK could not read it (see {args.out / (key + '-meta.log')})")
            continue
        camera_check = verify_camera(args, ds, meta, tf_path, args.out)
        diagonal = math.dist(meta["bounds_min"], meta["bounds_max"])
        print(
            f"{ds['title']}: {meta['tets']} tets (VTK vtkDataSetTriangleFilter), scalar {ds['tetray_scalar']} "
            f"[{meta['range'][0]:.6g}, {meta['range'][1]:.6g}], unit distance {diagonal / 100:.6g}; camera check "
            f"(tetray orbit vs explicit Python camera): max |Δ| {camera_check:.2e}"
        )
        for size in args.sizes:
            case = {
                "dataset": key,
                "title": ds["title"],
                "size": size,
                "tets": meta["tets"],
                "points": meta["points"],
                "bounds": [meta["bounds_min"], meta["bounds_max"]],
                "range": meta["range"],
                "unit_distance": diagonal / 100.0,
                "camera": orbit_camera(meta["bounds_min"], meta["bounds_max"], args.azimuth, args.elevation, args.roll),
                "camera_check_max_abs": camera_check,
                "tf_path": str(tf_path),
                "renderers": {},
            }
            outdir = args.out / f"{key}-{size}"
            outdir.mkdir(exist_ok=True)
            for name in renderers:
                sys.stdout.write(f"  {size}x{size} {LABELS[name]} ...")
                sys.stdout.flush()
                t = time.perf_counter()
                if name.startswith("tetray-"):
                    integrator = name.split("-")[1]
                    et = VTK_EARLY_TERMINATION if name.endswith("-et") else None
                    walk = "one-ray" if name.endswith("-1ray") else "auto"
                    baseline = name.endswith("-base")
                    r = run_tetray(args, ds, meta, case, integrator, et, outdir, args.timeout, walk, baseline)
                else:
                    r = run_vtk(args, ds, meta, case, name, outdir, args.timeout, env)
                print(f" {time.perf_counter() - t:.1f} s" + (f" ({r['error']})" if "error" in r else ""))
                case["renderers"][name] = r
            ref = case["renderers"].get("tetray-exact")
            images = []
            if ref and "error" not in ref:
                images.append(ref["image"])
                for name, r in case["renderers"].items():
                    if name != "tetray-exact" and "error" not in r:
                        r["diff"] = image_difference(ref["image"], r["image"])
                        images.append(r["image"])
                write_montage(outdir / "montage.png", images)
                case["montage"] = str(outdir / "montage.png")
            for r in case["renderers"].values():
                r.pop("image", None)  # keep this process small: its children are measured, not it
            print_case(ds["title"], meta["tets"], size, args.frames, case["renderers"])
            results["cases"].append(case)
            (args.out / "results.json").write_text(json.dumps(strip_images(results), indent=1))
    results["bench_s"] = time.perf_counter() - started
    summary_table(results)
    (args.out / "results.json").write_text(json.dumps(strip_images(results), indent=1))
    print(f"\nsetup {args.setup_seconds or 0:.0f} s, benchmark {results['bench_s']:.0f} s; "
          f"wrote {args.out / 'results.json'} and a montage.png per case")  # fmt: skip


if __name__ == "__main__":
    main()
