"""Depth maps from a COLMAP program built with CUDA, for artists who have one.

pycolmap's wheels are CPU-only and its ``patch_match_stereo`` refuses without CUDA, so where the
artist points the preferences at a CUDA build of the ``colmap`` program, its PatchMatch stereo
replaces our plane sweep: we write the cameras as a COLMAP text model, run ``image_undistorter``
and ``patch_match_stereo`` (depth range from the hull's box), and read its geometric depth maps
back for our own fusion inside the hull.
"""

import os
import re
import shutil
import subprocess
import time

import numpy as np

from .errors import EStopError


def image_names(paths):
    """The folder that holds every photo, and each photo's name relative to it."""
    folder = os.path.commonpath([os.path.dirname(os.path.abspath(p)) for p in paths])
    return folder, [os.path.relpath(os.path.abspath(p), folder).replace(os.sep, "/") for p in paths]


def write_text_model(folder, cams, names, ids=None):
    """A COLMAP sparse model in text form: one PINHOLE camera per photo, no points; ``ids``: each
    photo's (image id, camera id), by default 1, 2, ... for both."""
    from scipy.spatial.transform import Rotation

    ids = ids or [(i, i) for i in range(1, len(cams) + 1)]
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "cameras.txt"), "w") as out:
        for (_, i), cam in zip(ids, cams):
            K = cam["K"]
            params = " ".join(f"{float(x):.17g}" for x in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
            out.write(f"{i} PINHOLE {cam['width']} {cam['height']} {params}\n")
    with open(os.path.join(folder, "images.txt"), "w") as out:
        for (image_id, camera_id), cam, name in zip(ids, cams, names):
            x, y, z, w = Rotation.from_matrix(cam["R"]).as_quat()
            pose = " ".join(f"{float(v):.17g}" for v in (w, x, y, z, *cam["t"]))
            out.write(f"{image_id} {pose} {camera_id} {name}\n\n")  # the empty line: no 2D points
    open(os.path.join(folder, "points3D.txt"), "w").close()


def read_colmap_array(path):
    """A COLMAP depth or normal map: the text ``width&height&channels&``, then float32 values,
    one channel plane after another, each row by row (COLMAP's ``Mat``)."""
    with open(path, "rb") as source:
        data = source.read()
    header = data.split(b"&", 3)
    if len(header) < 4:
        raise EStopError(f"'{os.path.basename(path)}' is not a COLMAP depth map.")
    width, height, channels = (int(x) for x in header[:3])
    planes = np.frombuffer(header[3], dtype=np.float32, count=width * height * channels)
    array = planes.reshape(channels, height, width).transpose(1, 2, 0)
    return array[..., 0] if channels == 1 else array


def _run(binary, arguments, report, within, message):
    """Runs ``binary arguments`` while reporting progress (COLMAP's 'Processing view i / n' lines)
    and honouring cancel, which stops the program."""
    process = subprocess.Popen([binary, *arguments], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, bufsize=1)
    lines = []
    try:
        for line in process.stdout:
            lines.append(line.rstrip())
            found = re.search(r"Processing view (\d+) / (\d+)", line)
            fraction = int(found[1]) / int(found[2]) if found else 0.0
            report(within[0] + (within[1] - within[0]) * fraction, message)
        process.wait()
    except BaseException:
        process.kill()
        process.wait()
        raise
    if process.returncode != 0:
        tail = next((line for line in reversed(lines) if line.strip()), "no output")
        raise EStopError(
            f"COLMAP's {arguments[0]} failed ({tail}). Check that '{binary}' is a COLMAP built with CUDA "
            "('colmap -h' says 'with CUDA'), or clear the COLMAP path in the preferences to use the CPU stereo.")


def require_colmap_program(binary):
    """Refuses a COLMAP path that names no program (checked before the reconstruction's minutes)."""
    if not (os.path.isfile(binary) and os.access(binary, os.X_OK)) and shutil.which(binary) is None:
        raise EStopError(f"There is no COLMAP program at '{binary}': set the path to colmap (colmap.exe on "
                         "Windows) in E-StopMotion's preferences, or clear it to use the CPU stereo.")


def colmap_depth_maps(binary, cams, masks, depth_range, scale, workspace, report):
    """Depth maps (camera z, NaN where unknown) of every camera at 1/``scale`` of its photo's size,
    by COLMAP's PatchMatch stereo with geometric consistency."""
    folder, names = image_names([c["path"] for c in cams])
    sparse, dense = os.path.join(workspace, "sparse"), os.path.join(workspace, "dense")
    write_text_model(sparse, cams, names)
    started = time.perf_counter()
    _run(binary, ["image_undistorter", "--image_path", folder, "--input_path", sparse, "--output_path", dense,
                  "--output_type", "COLMAP"], report, (0.0, 0.05), "Preparing COLMAP's workspace")
    size = max(max(c["width"], c["height"]) // scale for c in cams)
    _run(binary, ["patch_match_stereo", "--workspace_path", dense, "--workspace_format", "COLMAP",
                  "--PatchMatchStereo.geom_consistency", "true",
                  "--PatchMatchStereo.depth_min", f"{depth_range[0]:.6g}",
                  "--PatchMatchStereo.depth_max", f"{depth_range[1]:.6g}",
                  "--PatchMatchStereo.max_image_size", str(size)],
         report, (0.05, 1.0), f"COLMAP PatchMatch stereo (started {time.perf_counter() - started:.0f} s in)")
    depths = []
    for cam, name, mask in zip(cams, names, masks):
        path = os.path.join(dense, "stereo", "depth_maps", name + ".geometric.bin")
        shape = (cam["height"] // scale, cam["width"] // scale)
        if not os.path.isfile(path):  # COLMAP found no depth for this photo: leave it to the hull
            depths.append(np.full(shape, np.nan, dtype=np.float32))
            continue
        depth = read_colmap_array(path)
        # COLMAP rounds its own downscaled size: take each of our pixels' centre from its map
        rows = ((np.arange(shape[0]) + 0.5) * depth.shape[0] / shape[0]).astype(np.int64)
        cols = ((np.arange(shape[1]) + 0.5) * depth.shape[1] / shape[1]).astype(np.int64)
        depth = depth[np.ix_(rows, cols)].astype(np.float32)
        small_mask = mask[np.ix_(((np.arange(shape[0]) + 0.5) * scale).astype(np.int64),
                                 ((np.arange(shape[1]) + 0.5) * scale).astype(np.int64))]
        depth[(depth <= 0) | ~small_mask] = np.nan
        depths.append(depth)
    return depths
