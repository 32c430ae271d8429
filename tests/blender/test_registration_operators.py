import json
import re
import time

import bpy
import numpy as np
import pytest

from registration_cases import ground_truth_rmse, registration_case
from scene_helpers import mesh_object, select_pair, shape_key_positions
from shared_data import require_shared


def landmarks_of(scene):
    return [(l.source_index, l.target_index, l.name) for l in scene.estopmotion.landmarks]


@pytest.fixture
def two_tetrahedra():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    source, target = mesh_object("A", V, F), mesh_object("B", V * 2, F)
    select_pair(source, target)
    return source, target


def test_add_remove_move_save_and_load_landmarks(two_tetrahedra, tmp_path):
    scene = bpy.context.scene
    bpy.ops.estopmotion.add_landmark(source_index=0, target_index=1, name="heel")
    bpy.ops.estopmotion.add_landmark(source_index=2, target_index=3)
    bpy.ops.estopmotion.add_landmark(source_index=3, target_index=0)
    assert landmarks_of(scene) == [(0, 1, "heel"), (2, 3, "Landmark 2"), (3, 0, "Landmark 3")]
    with pytest.raises(RuntimeError, match="'B' has 4 vertices: there is no vertex 9"):
        bpy.ops.estopmotion.add_landmark(source_index=0, target_index=9)
    scene.estopmotion.landmark_index = 2
    bpy.ops.estopmotion.move_landmark(direction='UP')
    assert [l[2] for l in landmarks_of(scene)] == ["heel", "Landmark 3", "Landmark 2"]
    path = tmp_path / "pairs.json"
    bpy.ops.estopmotion.save_landmarks(filepath=str(path))
    saved = json.loads(path.read_text())
    assert (saved["source"], saved["target"], len(saved["pairs"])) == ("A", "B", 3)
    bpy.ops.estopmotion.remove_landmark()
    assert len(scene.estopmotion.landmarks) == 2
    bpy.ops.estopmotion.clear_landmarks()
    bpy.ops.estopmotion.load_landmarks(filepath=str(path))
    assert [l[2] for l in landmarks_of(scene)] == ["heel", "Landmark 3", "Landmark 2"]
    (tmp_path / "bad.json").write_text("[]")
    with pytest.raises(RuntimeError, match="not an E-StopMotion landmark file"):
        bpy.ops.estopmotion.load_landmarks(filepath=str(tmp_path / "bad.json"))
    assert len(scene.estopmotion.landmarks) == 3  # unchanged by the failed load


def test_landmarks_from_edit_mode_selections_in_click_order(two_tetrahedra):
    import bmesh

    source, target = two_tetrahedra
    bpy.ops.object.mode_set(mode='EDIT')
    for obj, clicks in ((source, [3, 0, 2]), (target, [1, 2, 0])):
        bm = bmesh.from_edit_mesh(obj.data)
        bm.verts.ensure_lookup_table()
        for v in bm.verts:
            v.select = False
        bm.select_history.clear()
        for i in clicks:
            bm.verts[i].select = True
            bm.select_history.add(bm.verts[i])
        bmesh.update_edit_mesh(obj.data)
    bpy.ops.estopmotion.landmarks_from_selection()
    bpy.ops.object.mode_set(mode='OBJECT')
    assert [l[:2] for l in landmarks_of(bpy.context.scene)] == [(3, 1), (0, 2), (2, 0)]


def test_register_writes_the_registered_pose_heat_map_and_report(capsys):
    folder = require_shared("cheburashka")
    Vs, Fs, Vt, Ft, landmarks, truth = registration_case(folder, "poses-2_cheburashka-05")
    source, target = mesh_object("Rest", Vs, Fs), mesh_object("Scan", Vt, Ft, location=(2.0, 0.0, 0.0))
    target.rotation_euler = (0.0, 0.0, 0.5)  # another object transform: registered in the source's space
    bpy.context.view_layer.update()
    M = np.array(source.matrix_world.inverted() @ target.matrix_world)
    select_pair(source, target)
    for s, t in landmarks:
        bpy.ops.estopmotion.add_landmark(source_index=int(s), target_index=int(t))
    assert bpy.ops.estopmotion.register() == {'FINISHED'}
    registered = shape_key_positions(source, "EStop registered")
    assert ground_truth_rmse(registered, truth @ M[:3, :3].T + M[:3, 3], Vs) <= 0.009
    colours = source.data.color_attributes["EStop doubt"]
    assert colours.domain == 'POINT' and len(colours.data) == len(Vs)
    rgba = np.empty(4 * len(Vs), dtype=np.float32)
    colours.data.foreach_get("color", rgba)
    rgba = rgba.reshape(-1, 4)
    assert (rgba[:, 0] > rgba[:, 2]).mean() < 0.1  # a good fit: mostly blue (red is doubtful)
    state = bpy.context.scene.estopmotion
    # on the scan, but for the few vertices whose nearest surface faces the other way
    assert state.last_registration == "Rest -> Scan" and state.last_registration_rmse < 1e-3
    assert 0 < state.last_registration_hausdorff < 0.05
    assert re.search(r"RMSE [0-9.e-]+, Hausdorff", capsys.readouterr().out)
    # and the in-betweens run from Basis to it
    assert bpy.ops.estopmotion.interpolate(target_key="EStop registered", steps=3) == {'FINISHED'}
    assert np.abs(shape_key_positions(source, "EStop target") - registered).max() < 1e-5


def test_register_without_enough_landmarks_says_what_to_add_and_changes_nothing():
    from core.procedural import tentacle_character
    import igl

    V0, _, F = tentacle_character(0.0, rings=30, segments=12)
    ball, ball_faces = igl.icosahedron()
    source, target = mesh_object("Tentacle", V0, F), mesh_object("Ball", ball, ball_faces)
    select_pair(source, target)
    with pytest.raises(RuntimeError, match="add at least 3 landmark pairs"):
        bpy.ops.estopmotion.register()
    assert source.data.shape_keys is None and len(source.data.color_attributes) == 0


def test_job_runs_in_a_worker_and_cancels(extension):
    from estopmotion.core.errors import EStopError
    from estopmotion.estopmotion_addon.jobs import Job

    def work(progress):
        for i in range(200):
            if progress(i / 200, f"step {i}") is False:
                raise EStopError("Registration cancelled.")
            time.sleep(0.01)
        return "done"

    job = Job(work).start()
    time.sleep(0.05)
    assert not job.done and 0 < job.fraction < 1
    job.cancel()
    job.wait(5)
    assert job.done and job.result is None and "cancelled" in str(job.error)
    assert Job(lambda progress: 42).run_blocking().result == 42


def test_picking_a_transformed_object_and_landmark_warnings(two_tetrahedra, extension):
    from estopmotion.estopmotion_addon import overlay
    from estopmotion.operators.clicking import pick_on_object

    source, target = two_tetrahedra
    target.location = (5.0, 0.0, 0.0)
    target.scale = (0.5, 0.5, 0.5)
    bpy.context.view_layer.update()
    V = 2 * np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    # a ray down onto the target's world-space copy of vertex 3 (local (0, 0, 2), world (5, 0, 1))
    assert pick_on_object(target, V, F, (5.05, 0.05, 3.0), (0.0, 0.0, -1.0)) == 3
    assert pick_on_object(target, V, F, (0.05, 0.05, 3.0), (0.0, 0.0, -1.0)) is None
    bpy.ops.estopmotion.add_landmark(source_index=0, target_index=1)
    state = bpy.context.scene.estopmotion
    assert (state.landmark_source, state.landmark_target) == (source, target)
    assert "add at least 3" in state.landmark_warnings
    for s, t in ((1, 2), (2, 3), (3, 0)):
        bpy.ops.estopmotion.add_landmark(source_index=s, target_index=t)
    assert state.landmark_warnings == ""
    assert overlay._handles == []  # no drawing without a user interface
    assert not bpy.ops.estopmotion.pick_landmarks.poll()  # needs a 3D viewport to click in


def test_make_shot_names_the_region_of_a_far_pose_that_registered_badly(tmp_path, capsys):
    """Lion pose 1 to pose 5 (it lies down) through Make Shot: the registration is above 2 % of
    the size (2.96 % measured), so the shot must say where, with the artist's landmark names."""
    from core.landmarks import LandmarkPair, save_landmarks

    Vs, Fs, Vt, Ft, landmarks, truth = registration_case(require_shared("lion"), "5", 16, rest="1")
    pairs = [LandmarkPair(int(s), int(t), f"lion mark {k + 1}") for k, (s, t) in enumerate(landmarks)]
    save_landmarks(tmp_path / "lion.json", pairs)
    first, lying = mesh_object("Lion 1", Vs, Fs), mesh_object("Lion 5", Vt, Ft)
    assert bpy.ops.estopmotion.add_key_pose(object=first.name) == {'FINISHED'}
    assert bpy.ops.estopmotion.add_key_pose(object=lying.name, landmarks_file=str(tmp_path / "lion.json")) == {'FINISHED'}
    capsys.readouterr()
    assert bpy.ops.estopmotion.register_chain(steps=1) == {'FINISHED'}
    assert re.search(r"Lion 5: The registration looks wrong around lion mark \d+: ", capsys.readouterr().out)
    assert ground_truth_rmse(shape_key_positions(first, "EStop 1.000"), truth, Vs) < 0.045
