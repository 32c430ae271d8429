"""Stepped (CONSTANT) keyframes on shape-key values, on slotted actions (Blender 4.4+ and 5.x)."""

import numpy as np
from bpy_extras import anim_utils


def _value_path(name):
    return f'key_blocks["{name}"].value'


def _channelbag(key):
    anim = key.animation_data
    if anim is None or anim.action is None or anim.action_slot is None:
        return None
    return anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)


def remove_value_curves(key, names):
    """Deletes the F-curves animating the values of the named shape keys (others are untouched)."""
    bag = _channelbag(key)
    if bag is None:
        return
    paths = {_value_path(name) for name in names}
    for curve in [c for c in bag.fcurves if c.data_path in paths]:
        bag.fcurves.remove(curve)


def key_values_stepped(key, keyframes_by_name):
    """Writes ``name -> [(frame, value), ...]`` as CONSTANT keyframes on the shape-key values."""
    for name, frames in keyframes_by_name.items():
        block = key.key_blocks[name]
        # The first insert creates the action, its slot and the F-curve in any Blender version.
        block.value = frames[0][1]
        block.keyframe_insert("value", frame=frames[0][0])
        curve = _channelbag(key).fcurves.find(_value_path(name))
        points = curve.keyframe_points
        points.add(len(frames) - 1)
        points.foreach_set("co", np.array(frames, dtype=np.float32).ravel())
        for point in points:
            point.interpolation = 'CONSTANT'
        curve.update()
