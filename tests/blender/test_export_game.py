"""Each export, re-imported, gives back the poses."""

import json
import struct

import bpy
import igl
import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.procedural import tentacle_character
from scene_helpers import mesh_object, select_pair


@pytest.fixture
def keyed_blob():
    V0, V1, F = tentacle_character(150.0, rings=24, segments=10)
    source, target = mesh_object("Blob", V0, F), mesh_object("Curled", V1, F)
    select_pair(source, target)
    bpy.ops.estopmotion.interpolate(steps=2, frame_start=1, frame_step=1)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 4
    for obj in bpy.context.scene.objects:
        obj.select_set(obj is source)
    bpy.context.view_layer.objects.active = source
    key = source.data.shape_keys
    poses = {b.name: _points(b) for b in key.key_blocks}
    return source, poses


def _points(block):
    co = np.empty(3 * len(block.points), dtype=np.float32)
    block.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def _same_points(a, b, tol=1e-4):
    """Every point of a has one of b within tol and back (exporters may split or reorder vertices)."""
    return cKDTree(b).query(a)[0].max() < tol and cKDTree(a).query(b)[0].max() < tol


def _world(obj, V):
    M = np.array(obj.matrix_world)
    return V @ M[:3, :3].T + M[:3, 3]


def test_glb_has_morph_targets_and_a_step_animation(keyed_blob, tmp_path):
    source, poses = keyed_blob
    assert bpy.ops.estopmotion.export_game(filepath=str(tmp_path / "blob.glb"), format='GLB', fps=12) == {'FINISHED'}
    data = (tmp_path / "blob.glb").read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    gltf = json.loads(data[20:20 + length])
    assert len(gltf["meshes"][0]["primitives"][0]["targets"]) == len(poses) - 1
    samplers = [s for a in gltf["animations"] for s in a["samplers"]]
    assert samplers and all(s.get("interpolation") == "STEP" for s in samplers)
    # the weights: one pose per frame, 1 for the target shown and 0 for the others
    binary = data[20 + length + 8:]
    times, weights = (_accessor(gltf, binary, samplers[0][k]) for k in ("input", "output"))
    weights = weights.reshape(len(times), -1)
    shown = [np.flatnonzero(w > 0.5).tolist() for w in weights]
    assert np.allclose(weights.sum(axis=1)[1:], 1.0) and shown[:4] == [[], [0], [1], [2]]
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(tmp_path / "blob.glb"))
    imported = next(o for o in bpy.context.scene.objects if o.type == 'MESH')
    blocks = imported.data.shape_keys.key_blocks
    assert len(blocks) == len(poses)
    for block, original in zip(blocks, poses.values()):
        assert _same_points(_world(imported, _points(block)), original)


def _accessor(gltf, binary, index):
    accessor = gltf["accessors"][index]
    view = gltf["bufferViews"][accessor["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3}[accessor["type"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    return np.frombuffer(binary, dtype=np.float32, count=accessor["count"] * width, offset=start)


def _weights(key, frames):
    """{shape key: its weight at each frame} from the key's animation."""
    from estopmotion.estopmotion_addon.shape_key_animation import channelbag

    bag = channelbag(key)
    assert bag is not None, "the shape keys have no animation"
    return {c.data_path: [round(c.evaluate(f), 4) for f in frames] for c in bag.fcurves}


def test_fbx_has_blend_shapes_and_their_stepped_animation(keyed_blob, tmp_path):
    source, poses = keyed_blob
    frames = range(1, 5)
    weights = _weights(source.data.shape_keys, frames)
    assert weights['key_blocks["EStop 0.333"].value'] == [0, 1, 0, 0]  # one pose per frame, on ones
    bpy.ops.estopmotion.export_game(filepath=str(tmp_path / "blob.fbx"), format='FBX')
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(tmp_path / "blob.fbx"), anim_offset=0.0)
    imported = next(o for o in bpy.context.scene.objects if o.type == 'MESH')
    blocks = imported.data.shape_keys.key_blocks
    assert [b.name for b in blocks][1:] == list(poses)[1:]
    for block, original in zip(blocks, poses.values()):
        assert _same_points(_world(imported, _points(block)), original, tol=1e-3)
    assert _weights(imported.data.shape_keys, frames) == weights


def test_obj_sequence_has_one_mesh_per_frame(keyed_blob, tmp_path):
    source, poses = keyed_blob
    bpy.ops.estopmotion.export_game(filepath=str(tmp_path / "blob.obj"), format='OBJ')
    files = sorted(tmp_path.glob("blob*.obj"))
    assert len(files) == 4
    shown = ["Basis", "EStop 0.333", "EStop 0.667", "EStop target"]  # frames 1-4, on ones
    for path, name in zip(files, shown):
        V, _ = igl.read_triangle_mesh(str(path))
        assert _same_points(V, poses[name])
