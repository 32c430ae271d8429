"""The headless shot script and the chain operator behind it."""

import json
import pathlib
import subprocess
import sys

import bpy
import igl
import numpy as np

from core.landmarks import LandmarkPair, save_landmarks
from core.procedural import tentacle_character
from registration_cases import farthest_points, remeshed

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_shot_file_to_blend_with_registered_key_poses_and_inbetweens(tmp_path):
    rest, curled, F = tentacle_character(90.0, rings=40, segments=16)
    _, curled_more, _ = tentacle_character(180.0, rings=40, segments=16)
    igl.write_triangle_mesh(str(tmp_path / "a.obj"), rest, F)
    igl.write_triangle_mesh(str(tmp_path / "b.obj"), curled, F)  # same connectivity as a: used as is
    scan, scan_faces = remeshed(curled_more, F, edge_percent=1.5)  # a scan: registered
    igl.write_triangle_mesh(str(tmp_path / "c.ply"), scan, scan_faces)
    chosen = farthest_points(rest, 12)
    pairs = [LandmarkPair(int(i), int(np.argmin(np.linalg.norm(scan - curled_more[i], axis=1)))) for i in chosen]
    save_landmarks(tmp_path / "a_to_c.json", pairs)
    (tmp_path / "shot.json").write_text(json.dumps({
        "key_poses": [{"mesh": "a.obj"}, {"mesh": "b.obj"}, {"mesh": "c.ply", "landmarks": "a_to_c.json"}],
        "in_betweens": 2, "frame_step": 2, "output": "out.blend"}))
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "shot.py"), str(tmp_path / "shot.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]

    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "out.blend"))
    a = bpy.data.objects["a"]
    names = [b.name for b in a.data.shape_keys.key_blocks]
    assert names == ["Basis", "EStop 0.333", "EStop 0.667", "EStop 1.000", "EStop 1.333", "EStop 1.667",
                     "EStop 2.000"]
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, 14)  # 7 poses, 2 frames each
    block = a.data.shape_keys.key_blocks["EStop 1.000"]
    co = np.empty(3 * len(block.points), dtype=np.float32)
    block.points.foreach_get("co", co)
    assert np.abs(co.reshape(-1, 3) - curled).max() < 1e-5  # the shared-connectivity pose, as it is
    block = a.data.shape_keys.key_blocks["EStop 2.000"]
    block.points.foreach_get("co", co)
    diagonal = np.linalg.norm(np.ptp(rest, axis=0))
    error = np.sqrt(((co.reshape(-1, 3) - curled_more) ** 2).sum(axis=1).mean()) / diagonal
    assert error < 0.01  # the registered scan: vertex i lands near the true point i


def test_make_shot_says_when_turntable_poses_were_not_solved_in_one_booth_frame(capsys):
    from scene_helpers import mesh_object

    rest, curled, F = tentacle_character(90.0, rings=20, segments=8)
    bpy.ops.estopmotion.add_key_pose(object=mesh_object("Pose A", rest, F).name)
    bpy.ops.estopmotion.add_key_pose(object=mesh_object("Pose B", curled, F).name)
    for pose in bpy.context.scene.estopmotion.key_poses:  # as Import Photos leaves them
        pose.photo_folder, pose.capture_mode = f"/photos/{pose.name}", 'TURNTABLE'
    capsys.readouterr()
    assert bpy.ops.estopmotion.register_chain(steps=1) == {'FINISHED'}
    assert "Pose B was reconstructed with cameras of its own" in capsys.readouterr().out
    bpy.context.scene.estopmotion.key_poses["Pose B"].booth_pose = "Pose A"
    assert bpy.ops.estopmotion.register_chain(steps=1) == {'FINISHED'}
    assert "cameras of its own" not in capsys.readouterr().out
