"""Building and reading small scenes in tests."""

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
