"""The COLMAP-program route of the stereo step, on a ball with a bowl bitten out of its side.

A CUDA build of COLMAP cannot run on this machine, so a stand-in program plays its part from
what we hand it: it reads our text model the way COLMAP does (quaternion w x y z, x_cam = R X + t,
PINHOLE fx fy cx cy), traces the true depth of the shape at COLMAP's reduced size and writes it in
COLMAP's depth-map format. If we wrote the cameras, the depth range or the reading back wrong,
the fused surface would leave the shape; the bowl is a hollow no silhouette shows, so only the
depth maps can carve it.
"""

import os
import sys
import textwrap

import numpy as np
import pytest

from core.colmap_dense import read_colmap_array
from core.errors import EStopError
from core.reconstruct import ReconstructionOptions, reconstruct

SCENE = textwrap.dedent('''
    import numpy as np

    BITE_CENTRE, BITE_RADIUS = np.array([0.6, 0.0, 0.1]), 0.3


    def sdf(p):
        return np.maximum(np.linalg.norm(p, axis=-1) - 0.5, BITE_RADIUS - np.linalg.norm(p - BITE_CENTRE, axis=-1))


    def trace(C, rays):
        """Camera depth where each ray (camera z = 1) first meets the surface, 0 where it misses."""
        scale = np.linalg.norm(rays, axis=-1)
        t = np.ones(rays.shape[:-1])
        for _ in range(300):
            t = t + 0.9 * sdf(C + rays * t[..., None]) / scale
        return np.where(np.abs(sdf(C + rays * t[..., None])) < 1e-4, t, 0.0)
''')

FAKE_COLMAP = SCENE + textwrap.dedent('''
    import os, shutil, sys

    command, args = sys.argv[1], dict(zip(sys.argv[2::2], sys.argv[3::2]))
    with open(os.environ["FAKE_COLMAP_LOG"], "a") as log:
        log.write(" ".join(sys.argv[1:]) + "\\n")
    if os.environ.get("FAKE_COLMAP_FAIL") == command:
        print("Error: CUDA not available")
        sys.exit(1)
    if command == "image_undistorter":
        shutil.copytree(args["--input_path"], os.path.join(args["--output_path"], "sparse"))
        os.makedirs(os.path.join(args["--output_path"], "stereo", "depth_maps"))
        sys.exit(0)
    dense = args["--workspace_path"]
    cameras = {}
    for line in open(os.path.join(dense, "sparse", "cameras.txt")):
        i, model, w, h, fx, fy, cx, cy = line.split()
        cameras[i] = (int(w), int(h), float(fx), float(fy), float(cx), float(cy))
    images = [line.split() for line in open(os.path.join(dense, "sparse", "images.txt")) if line.strip()]
    size = int(args["--PatchMatchStereo.max_image_size"])
    near, far = float(args["--PatchMatchStereo.depth_min"]), float(args["--PatchMatchStereo.depth_max"])
    for n, (i, qw, qx, qy, qz, tx, ty, tz, camera, name) in enumerate(images, 1):
        print(f"Processing view {n} / {len(images)} for {name}")
        w, h, fx, fy, cx, cy = cameras[camera]
        s = min(1.0, size / max(w, h))
        W, H = round(w * s), round(h * s)
        a, b, c, d = (float(q) for q in (qw, qx, qy, qz))
        R = np.array([[1 - 2 * (c * c + d * d), 2 * (b * c - a * d), 2 * (b * d + a * c)],
                      [2 * (b * c + a * d), 1 - 2 * (b * b + d * d), 2 * (c * d - a * b)],
                      [2 * (b * d - a * c), 2 * (c * d + a * b), 1 - 2 * (b * b + c * c)]])
        t = np.array([float(tx), float(ty), float(tz)])
        v, u = np.mgrid[0:H, 0:W]
        rays = np.stack([((u + 0.5) / s - cx) / fx, ((v + 0.5) / s - cy) / fy, np.ones((H, W))], -1) @ R
        depth = trace(-R.T @ t, rays)
        depth[(depth < near) | (depth > far)] = 0.0
        with open(os.path.join(dense, "stereo", "depth_maps", name + ".geometric.bin"), "wb") as out:
            out.write(f"{W}&{H}&1&".encode())
            out.write(depth.astype(np.float32).tobytes())  # row by row, as COLMAP's Mat
''')
scene = {}
exec(SCENE, scene)


def ring(width=160, height=120, f=190.0):
    K = np.array([[f, 0, width / 2 + 3.5], [0, f, height / 2 - 2.0], [0, 0, 1]])
    cameras = []
    for elevation in (-35.0, 35.0):
        for k in range(6):
            a, e = 2 * np.pi * (k + 0.5 * (elevation > 0)) / 6, np.radians(elevation)
            eye = 3.0 * np.array([np.cos(e) * np.sin(a), -np.cos(e) * np.cos(a), np.sin(e)])
            forward = -eye / np.linalg.norm(eye)
            right = np.cross(forward, [0, 0, 1.0])
            right /= np.linalg.norm(right)
            R = np.stack([right, np.cross(forward, right), forward])
            cameras.append({"K": K, "R": R, "t": -R @ eye, "width": width, "height": height})
    return cameras


@pytest.fixture
def bitten_ball_photos(tmp_path):
    import pycolmap

    cameras = ring()
    for i, cam in enumerate(cameras):
        h, w = cam["height"], cam["width"]
        v, u = np.mgrid[0:h, 0:w]
        rays = np.stack([u + 0.5, v + 0.5, np.ones((h, w))], -1) @ np.linalg.inv(cam["K"]).T @ cam["R"]
        hit = scene["trace"](-cam["R"].T @ cam["t"], rays) > 0
        photo = np.where(hit[..., None], [190, 120, 70], [90, 95, 100]).astype(np.uint8)
        cam["path"] = str(tmp_path / f"view{i:02d}.png")
        pycolmap.Bitmap.from_array(photo).write(cam["path"])
    program = tmp_path / "colmap"
    program.write_text(f"#!{sys.executable}\n{FAKE_COLMAP}")
    program.chmod(0o755)
    os.environ["FAKE_COLMAP_LOG"] = str(tmp_path / "calls.log")
    yield cameras, str(program), tmp_path / "calls.log"
    os.environ.pop("FAKE_COLMAP_LOG")
    os.environ.pop("FAKE_COLMAP_FAIL", None)


def surface_error(result):
    """Mean distance of the result to the true surface, as a fraction of the ball's radius."""
    return np.abs(scene["sdf"](result.vertices)).mean() / 0.5


def test_a_colmap_program_makes_the_depth_maps_that_carve_the_hollow(bitten_ball_photos):
    cameras, program, log = bitten_ball_photos
    paths = [c["path"] for c in cameras]
    options = dict(mode="CALIBRATED", hull_resolution=64, poisson_depth=7, stereo_scale=2)
    hull = reconstruct(paths, cameras, ReconstructionOptions(stereo=False, **options))
    messages = []
    stereo = reconstruct(paths, cameras, ReconstructionOptions(colmap_binary=program, **options),
                         progress=lambda fraction, message: messages.append((fraction, message)))
    calls = log.read_text().splitlines()
    assert [c.split()[0] for c in calls] == ["image_undistorter", "patch_match_stereo"]
    assert "--PatchMatchStereo.geom_consistency true" in calls[1] and "max_image_size 80" in calls[1]
    assert any("COLMAP PatchMatch" in m for _, m in messages)
    fractions = [f for f, _ in messages]
    assert fractions == sorted(fractions)
    print(f"mean distance to the surface: hull {surface_error(hull):.4f}, COLMAP depths {surface_error(stereo):.4f}")
    assert surface_error(stereo) < 0.5 * surface_error(hull) and surface_error(stereo) < 0.01


def test_a_missing_or_failing_colmap_program_says_what_to_do(bitten_ball_photos):
    cameras, program, _ = bitten_ball_photos
    paths = [c["path"] for c in cameras]
    steps = []
    with pytest.raises(EStopError, match="no COLMAP program at '/nowhere/colmap'.*preferences"):
        reconstruct(paths, cameras, ReconstructionOptions(mode="CALIBRATED", hull_resolution=32,
                                                          colmap_binary="/nowhere/colmap"),
                    progress=lambda fraction, message: steps.append(message) or True)
    assert steps == []  # refused before the first step, not after the hull's minutes
    os.environ["FAKE_COLMAP_FAIL"] = "patch_match_stereo"
    with pytest.raises(EStopError, match=r"patch_match_stereo failed \(Error: CUDA not available\).*built with CUDA"):
        reconstruct(paths, cameras, ReconstructionOptions(mode="CALIBRATED", hull_resolution=32, colmap_binary=program))


def test_colmap_arrays_are_read_plane_by_plane_and_row_by_row(tmp_path):
    # what COLMAP's read_write_dense.py writes: transpose to (width, height, channels), then Fortran order
    array = np.arange(24, dtype=np.float32).reshape(3, 4, 2)  # 3 rows, 4 columns, 2 channels
    path = tmp_path / "normals.bin"
    path.write_bytes(b"4&3&2&" + array.transpose(1, 0, 2).reshape(-1, order="F").tobytes())
    assert np.array_equal(read_colmap_array(path), array)
    path.write_bytes(b"4&3&1&" + array[..., 0].T.reshape(-1, order="F").tobytes())
    assert np.array_equal(read_colmap_array(path), array[..., 0])
