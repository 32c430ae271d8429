import re

import bpy
import numpy as np
import pytest
from bpy_extras import anim_utils

from scene_helpers import mesh_object, select_pair, shape_key_positions
from core.arap import ArapInterpolator
from core.procedural import tentacle_character


@pytest.fixture
def pair():
    V0, V1, F = tentacle_character(200.0, rings=40, segments=16)
    source = mesh_object("Rest", V0, F)
    target = mesh_object("Curled", V1, F)
    select_pair(source, target)
    return source, target, (V0, V1, F)


def value_curves(obj):
    anim = obj.data.shape_keys.animation_data
    bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
    return {c.data_path: c for c in bag.fcurves}


def visible_pose(obj, frame):
    """Names of the shape keys at value 1 on ``frame`` (all others must be 0)."""
    bpy.context.scene.frame_set(frame)
    blocks = obj.data.shape_keys.key_blocks
    values = {b.name: b.value for b in blocks if b.name != "Basis"}
    assert all(v in (0.0, 1.0) for v in values.values()), values
    return [name for name, v in values.items() if v == 1.0]


def test_writes_named_inbetweens_with_arap_positions(pair):
    source, target, (V0, V1, F) = pair
    assert bpy.ops.estopmotion.interpolate(steps=4) == {'FINISHED'}
    names = [b.name for b in source.data.shape_keys.key_blocks]
    assert names == ["Basis", "EStop 0.200", "EStop 0.400", "EStop 0.600", "EStop 0.800", "EStop target"]
    expected = ArapInterpolator(V0, V1, F)(0.4)
    diag = np.linalg.norm(V0.max(0) - V0.min(0))
    assert np.abs(shape_key_positions(source, "EStop 0.400") - expected).max() < 1e-5 * diag
    assert np.abs(shape_key_positions(source, "EStop target") - V1).max() < 1e-5 * diag
    state = bpy.context.scene.estopmotion
    assert state.last_has_volume and 0 < state.last_area_distortion < 1e-3 and state.last_volume_distortion < 1e-3


def test_stepped_constant_keyframes_show_one_pose_per_frame(pair):
    source, _, _ = pair
    bpy.context.scene.frame_end = 3
    bpy.ops.estopmotion.interpolate(steps=3, frame_start=10, frame_step=2)
    curves = value_curves(source)
    assert set(curves) == {f'key_blocks["{n}"].value' for n in ("EStop 0.250", "EStop 0.500", "EStop 0.750", "EStop target")}
    assert all(p.interpolation == 'CONSTANT' for c in curves.values() for p in c.keyframe_points)
    shown = [visible_pose(source, f) for f in range(8, 21)]
    assert shown == [[], [], [], [], ["EStop 0.250"], ["EStop 0.250"], ["EStop 0.500"], ["EStop 0.500"],
                     ["EStop 0.750"], ["EStop 0.750"], ["EStop target"], ["EStop target"], ["EStop target"]]
    scene = bpy.context.scene
    assert scene.frame_end == 19  # extended to hold the target 2 frames from frame 18


def test_rerun_replaces_only_its_own_keys(pair):
    source, target, _ = pair
    source.shape_key_add(name="Basis")
    smile = source.shape_key_add(name="Smile")
    smile.value = 0.3
    smile.keyframe_insert("value", frame=5)
    bpy.ops.estopmotion.interpolate(steps=5)
    bpy.ops.estopmotion.interpolate(steps=2, method='LINEAR')
    names = [b.name for b in source.data.shape_keys.key_blocks]
    assert names == ["Basis", "Smile", "EStop 0.333", "EStop 0.667", "EStop target"]
    curves = value_curves(source)
    assert set(curves) == {'key_blocks["Smile"].value'} | {f'key_blocks["{n}"].value' for n in names[2:]}
    assert len(curves['key_blocks["EStop 0.333"].value'].keyframe_points) == 3


def test_target_by_name_in_another_object_space(pair):
    source, target, (V0, V1, F) = pair
    target.location = (3.0, -1.0, 2.0)
    target.rotation_euler = (0.0, 0.0, 1.2)
    bpy.context.view_layer.update()
    for obj in bpy.context.scene.objects:
        obj.select_set(obj is source)
    assert bpy.ops.estopmotion.interpolate(target="Curled", steps=1, keyframe=False) == {'FINISHED'}
    M = np.array(source.matrix_world.inverted() @ target.matrix_world)
    expected = V1 @ M[:3, :3].T + M[:3, 3]
    assert np.abs(shape_key_positions(source, "EStop target") - expected).max() < 1e-5
    assert source.data.shape_keys.animation_data is None


def snapshot(obj):
    key = obj.data.shape_keys
    return (None if key is None else [b.name for b in key.key_blocks],
            bpy.context.scene.frame_end, len(bpy.data.actions))


@pytest.mark.parametrize("make_bad, message", [
    (lambda s, t: _drop_vertex(t), "must share connectivity (610 vs 609 vertices): register them first"),
    (lambda s, t: _flip_face(t), "different faces"),
    (lambda s, t: t.select_set(False), "Select the target key pose too"),
    (lambda s, t: _add_camera_selected(t), "is a camera, not a mesh"),
])
def test_bad_input_reports_and_leaves_scene_unchanged(pair, make_bad, message):
    source, target, _ = pair
    make_bad(source, target)
    before = snapshot(source)
    with pytest.raises(RuntimeError, match=re.escape(message)):
        bpy.ops.estopmotion.interpolate()
    assert snapshot(source) == before


def test_missing_named_target_is_reported(pair):
    with pytest.raises(RuntimeError, match="no object named 'Nope'"):
        bpy.ops.estopmotion.interpolate(target="Nope")


def _drop_vertex(obj):
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    bm.verts.remove(bm.verts[-1])
    bm.to_mesh(obj.data)
    bm.free()


def _flip_face(obj):
    corners = np.empty(len(obj.data.loops), dtype=np.int32)
    obj.data.loops.foreach_get("vertex_index", corners)
    corners[[0, 1]] = corners[[1, 0]]
    obj.data.loops.foreach_set("vertex_index", corners)
    obj.data.update()


def _add_camera_selected(target):
    target.select_set(False)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.scene.collection.objects.link(cam)
    cam.select_set(True)


def test_undo_restores_the_scene(pair):
    """Background Blender pushes no undo step for an operator called from Python,
    so the test pushes the one the window manager pushes after an UNDO operator."""
    assert 'UNDO' in bpy.types.ESTOPMOTION_OT_interpolate.bl_options
    bpy.ops.ed.undo_push(message="before")
    bpy.ops.estopmotion.interpolate(steps=3)
    bpy.ops.ed.undo_push(message="Make In-betweens")
    assert len(bpy.data.objects["Rest"].data.shape_keys.key_blocks) == 5
    bpy.ops.ed.undo()
    assert bpy.data.objects["Rest"].data.shape_keys is None
    assert bpy.context.scene.estopmotion.last_source == ""
    bpy.ops.ed.redo()
    assert len(bpy.data.objects["Rest"].data.shape_keys.key_blocks) == 5


def test_quads_and_ngons_are_triangulated_for_the_solve():
    """Artists' meshes are mostly quads: the bridge triangulates through loop_triangles."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)  # quads + triangle fans
    source = bpy.context.active_object
    target = source.copy()
    target.data = source.data.copy()
    bpy.context.scene.collection.objects.link(target)
    co = np.empty(len(target.data.vertices) * 3, dtype=np.float32)
    target.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:, 2] *= 1.5  # stretch the copy
    target.data.vertices.foreach_set("co", co.ravel())
    target.data.update()
    select_pair(source, target)
    assert bpy.ops.estopmotion.interpolate(steps=1, keyframe=False) == {'FINISHED'}
    half = shape_key_positions(source, "EStop 0.500")
    base = shape_key_positions(source, "Basis")
    mesh = source.data
    mesh.calc_loop_triangles()
    tris = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    expected = ArapInterpolator(base, co.astype(np.float64), tris.reshape(-1, 3))(0.5)
    assert np.abs(half - expected).max() < 1e-5
    assert 2.4 < np.ptp(half[:, 2]) < 2.6  # half-way between heights 2 and 3


def test_meshes_without_faces_are_refused_cleanly():
    source = mesh_object("Dots", np.eye(3), np.zeros((0, 3), dtype=int))
    target = mesh_object("Dots moved", 2 * np.eye(3), np.zeros((0, 3), dtype=int))
    select_pair(source, target)
    with pytest.raises(RuntimeError, match="has no faces"):
        bpy.ops.estopmotion.interpolate()
    assert source.data.shape_keys is None and len(bpy.data.actions) == 0


def test_key_pose_holds_and_boil(pair):
    source, _, (V0, _, _) = pair
    bpy.context.scene.frame_end = 1
    bpy.ops.estopmotion.interpolate(steps=2, frame_start=1, frame_step=1, key_hold=3, boil=0.004, boil_seed=7)
    shown = [visible_pose_ignoring(source, f, "EStop boil") for f in range(1, 10)]
    assert shown == [[], [], [], ["EStop 0.333"], ["EStop 0.667"], ["EStop target"], ["EStop target"],
                     ["EStop target"], ["EStop target"]]
    assert bpy.context.scene.frame_end == 8
    boil = source.data.shape_keys.key_blocks["EStop boil"]
    offset = np.linalg.norm(shape_key_positions(source, "EStop boil") - V0, axis=1).max()
    assert np.isclose(offset, 0.004 * np.linalg.norm(np.ptp(V0, axis=0)), rtol=1e-4)
    weights = []
    for f in range(1, 9):
        bpy.context.scene.frame_set(f)
        weights.append(round(boil.value, 6))
    assert len(set(weights)) == 8 and all(-1 <= w <= 1 for w in weights)  # a new jitter every frame
    # the same seed gives the same boil; the keys are replaced, not added to
    bpy.ops.estopmotion.interpolate(steps=2, frame_start=1, key_hold=3, boil=0.004, boil_seed=7)
    assert [b.name for b in source.data.shape_keys.key_blocks].count("EStop boil") == 1
    bpy.context.scene.frame_set(1)
    assert round(source.data.shape_keys.key_blocks["EStop boil"].value, 6) == weights[0]


def visible_pose_ignoring(obj, frame, ignored):
    bpy.context.scene.frame_set(frame)
    return [b.name for b in obj.data.shape_keys.key_blocks if b.name not in ("Basis", ignored) and b.value == 1.0]
