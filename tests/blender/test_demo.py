"""`make demo` end to end (its --quick form): booth photos to a composited shot, through the operators."""

import json
import pathlib
import subprocess
import sys

import bpy
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_quick_demo_makes_a_composited_shot_from_booth_photos(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py"), "--output", str(tmp_path), "--quick"],
                         capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["seconds"]) == 8  # every step reported its figures and its time
    for pose in "ABC":  # measured 0.38-0.42 % Chamfer, F 0.62-0.66 (320x240, hull only, Detail 96)
        scan = next(v for k, v in summary.items() if k.startswith(f"2. reconstruct Pose {pose}"))
        assert scan["chamfer_pct"] < 1.0 and scan["f_score"] > 0.35, scan
    shot = next(v for k, v in summary.items() if k.startswith("3b."))
    assert max(shot["registration_rms_pct"]) < 2.5, shot  # measured 0.8-1.1 %, against the true poses
    # the registered coarse scans' in-betweens: the interpolator holds the total area to the key poses'
    # blend; measured 0.59 % volume, 0.39 % mean edge-length change
    assert shot["area_pct"] < 0.05 and shot["volume_pct"] < 3.0 and shot["edge_length_pct"] < 1.5, shot
    # the body stays while the arm goes up: measured 0.018 % of the diagonal (each part following its
    # interpolated centroid, 0.3-1.5 %)
    assert shot["drift_pct_of_vertices_moving_under_0.1_and_0.5_pct"][0] < 0.1, shot
    aligned = next(v for k, v in summary.items() if k.startswith("4."))
    assert aligned["reprojection_px"] < 3.0 and aligned["warning"] is None, aligned  # measured 1.5-2.2 px

    first, last = shot["frames"]
    frames = sorted((tmp_path / "shot").glob("*.png"))
    assert len(frames) == last - first + 1 == 14  # 1 + 2 x (2 in-betweens + a key pose), on twos
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "demo.blend"))
    base = bpy.data.objects["Pose A scan"]
    names = [b.name for b in base.data.shape_keys.key_blocks]
    assert names[0] == "Basis" and {"EStop 1.000", "EStop 2.000"} <= set(names) and len(names) == 7
    # the later key poses were shot in the first one's booth and reuse its cameras, photo by photo
    cameras = {pose: {o.name.split(" ")[-1]: np.array(o.matrix_world)
                      for o in bpy.data.collections[f"EStop Cameras Pose {pose}"].objects} for pose in "ABC"}
    assert len(cameras["A"]) == 12 and all(
        cameras[pose].keys() == cameras["A"].keys() and
        all(np.allclose(cameras[pose][photo], cameras["A"][photo], atol=1e-5) for photo in cameras["A"]) for pose in "BC")

    def pixels(path):
        image = bpy.data.images.load(str(path))
        width, height = image.size
        values = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(values)
        bpy.data.images.remove(image)
        return values.reshape(height, width, 4)[..., :3]

    plate = pixels(tmp_path / "frames" / "clean_plate.png")
    for path in frames[2:4]:  # an in-between: the figure's render over the clean plate
        composited = pixels(path)
        assert composited.shape == plate.shape
        covered = np.abs(composited - plate).sum(axis=-1) > 0.1
        assert 0.02 < covered.mean() < 0.5  # the figure covers part of the frame, the plate shows elsewhere
    assert np.abs(pixels(frames[2]) - pixels(frames[3])).max() == 0  # on twos: one drawing, two frames
    assert np.abs(pixels(frames[0]) - pixels(frames[-1])).mean() > 0.002  # the arm moved
