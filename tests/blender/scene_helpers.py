"""Building and reading small scenes in tests."""

import json
import subprocess
import warnings

import bpy
import numpy as np


def mesh_object(name, V, F, location=(0.0, 0.0, 0.0)):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(V).tolist(), [], np.asarray(F).tolist())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


def select_pair(source, target):
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    target.select_set(True)
    source.select_set(True)
    bpy.context.view_layer.objects.active = source


def shape_key_positions(obj, name):
    block = obj.data.shape_keys.key_blocks[name]
    co = np.empty(len(block.points) * 3, dtype=np.float32)
    block.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def clicks_on_frame(obj, count, seed=0):
    """``count`` (u, v, vertex) image points of ``obj``'s vertices that the scene camera sees, in
    pixels of the render size from the top-left corner, as an artist would click them."""
    from bpy_extras.object_utils import world_to_camera_view

    scene = bpy.context.scene
    bpy.context.view_layer.update()  # the camera's matrix_world
    width, height = scene.render.resolution_x, scene.render.resolution_y
    ndc = np.array([world_to_camera_view(scene, scene.camera, obj.matrix_world @ v.co)[:2] for v in obj.data.vertices])
    seen = np.flatnonzero((ndc > 0.05).all(axis=1) & (ndc < 0.95).all(axis=1))
    chosen = np.random.default_rng(seed).choice(seen, count, replace=False)
    return [(ndc[i, 0] * width, (1 - ndc[i, 1]) * height, int(i)) for i in chosen]


def _values(struct, seen):
    """Every property of ``struct``, into its property groups and collections, by value."""
    if struct.as_pointer() in seen:
        return "(seen)"
    seen.add(struct.as_pointer())
    out = {}
    for prop in struct.bl_rna.properties:
        key = prop.identifier
        if key in ("rna_type", "pixels", "has_data", "bindcode"):
            continue  # an image's pixels are loaded by reading them: not a draw's doing
        with warnings.catch_warnings():  # reading a deprecated property (Scene.use_nodes) warns
            warnings.simplefilter("ignore", DeprecationWarning)
            value = getattr(struct, key)
        if prop.type == 'POINTER':
            out[key] = _values(value, seen) if isinstance(value, bpy.types.PropertyGroup) else repr(value)
        elif prop.type == 'COLLECTION' and isinstance(struct, bpy.types.ShapeKey):
            continue  # its points: the values, names and relative keys are what a draw could touch
        elif prop.type == 'COLLECTION':
            out[key] = [_values(item, seen) if isinstance(item, (bpy.types.PropertyGroup, bpy.types.ShapeKey))
                        else repr(item) for item in value]
        else:
            out[key] = tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
    return out


def scene_state():
    """What a panel's draw or a refused step must not change: the extension's state, every scene,
    object, mesh (and its vertices), shape key, image, node tree, action and camera (by their
    properties), and which of them exist."""
    seen = set()
    collections = ("scenes", "objects", "meshes", "images", "node_groups", "actions", "cameras", "shape_keys")
    state = {name: {i.name: _values(i, seen) for i in getattr(bpy.data, name)} for name in collections}
    for scene in bpy.data.scenes:  # Blender 4.5's compositor tree belongs to the scene, not bpy.data
        tree = getattr(scene, "node_tree", None)
        state[f"compositor of {scene.name}"] = None if tree is None else (
            sorted((n.name, n.bl_idname, getattr(n, "is_active_output", None)) for n in tree.nodes), len(tree.links))
    for mesh in bpy.data.meshes:
        co = np.empty(3 * len(mesh.vertices), dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        state[f"vertices of {mesh.name}"] = (len(mesh.polygons), co.tobytes())
    state["mode"] = bpy.context.mode
    return state


def differences(before, after, path=""):
    """Where two ``scene_state`` snapshots differ, as paths with both values."""
    if isinstance(before, dict) and isinstance(after, dict):
        return [d for key in before.keys() | after.keys()
                for d in differences(before.get(key), after.get(key), f"{path}/{key}")]
    short = lambda value: repr(value)[:120]
    return [] if before == after else [f"{path}: {short(before)} -> {short(after)}"]


def child_result(command, timeout, env=None):
    """Runs a check script in a fresh Python (a crash fails the test, not the run) and returns the
    JSON of its last ``RESULT`` line."""
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
    lines = [line for line in run.stdout.splitlines() if line.startswith("RESULT ")]
    assert run.returncode == 0 and lines, f"exit {run.returncode}\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    return json.loads(lines[-1][len("RESULT "):])
