"""Stepped (CONSTANT) keyframes on shape-key values, on slotted actions (Blender 4.4+ and 5.x)."""

import numpy as np
from bpy_extras import anim_utils

from ..core.errors import EStopError
from ..core.timing import boil_values, stepped_keyframes
from . import mesh_bridge


def _value_path(name):
    return f'key_blocks["{name}"].value'


def channelbag(data):
    """The F-curves' channelbag of an ID's slotted action (None before anything is keyed)."""
    anim = data.animation_data
    if anim is None or anim.action is None or anim.action_slot is None:
        return None
    return anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)


def remove_value_curves(key, names):
    """Deletes the F-curves animating the values of the named shape keys (others are untouched)."""
    bag = channelbag(key)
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
        curve = channelbag(key).fcurves.find(_value_path(name))
        points = curve.keyframe_points
        points.add(len(frames) - 1)
        points.foreach_set("co", np.array(frames, dtype=np.float32).ravel())
        for point in points:
            point.interpolation = 'CONSTANT'
        curve.update()


OWN_KEYS = "estopmotion_poses"  # ID property of a Key: the names of the shape keys E-StopMotion wrote


def own_key_names(key):
    """The shape keys of ``key`` that E-StopMotion wrote (a user's key is never one, whatever its name)."""
    if key is None:
        return set()
    return set(key.get(OWN_KEYS, ())) & {block.name for block in key.key_blocks}


def _check_replaceable(obj, written, stale):
    """Refuses before anything changes when the poses would overwrite a user's key, or remove a key
    that a user's key is relative to (Blender would silently make it relative to the Basis)."""
    key = obj.data.shape_keys
    if key is None:
        return
    own = own_key_names(key)
    taken = [name for name in written if name in key.key_blocks and name not in own]
    if taken:
        raise EStopError(f"'{obj.name}' has your own shape key '{taken[0]}', which has the name of a pose this "
                         "step writes: rename your key, then run it again.")
    for block in key.key_blocks:
        if block.name not in own and block.relative_key.name in stale:
            raise EStopError(f"Your shape key '{block.name}' is relative to '{block.relative_key.name}', which this "
                             "run no longer makes: make it relative to another key (Relative To), then run again.")


def write_stepped_poses(scene, obj, named_positions, frame_start=None, frame_step=1, holds=None, boil=None):
    """Replaces E-StopMotion's shape keys on ``obj`` by ``named_positions`` (in order).

    With a ``frame_start``, keys them for stepped playback: the rest shape on
    ``frame_start``, then each pose in turn for ``frame_step`` frames (or its
    entry of ``holds``, rest shape first); the scene's frame range grows to fit.
    ``boil`` = (name, displacement, seed) adds that shape key, keyed to a
    new seeded weight every frame. The timing is computed before anything is written.
    """
    names = [name for name, _ in named_positions]
    if frame_start is not None:
        keys, last_frame = stepped_keyframes(len(names) + 1, frame_start, frame_step, holds)
    if boil is not None:
        boil_name, displacement, seed = boil
        basis = mesh_bridge.vertex_array(obj)
        named_positions = list(named_positions) + [(boil_name, basis + displacement)]
    written = [name for name, _ in named_positions]
    stale = own_key_names(obj.data.shape_keys) - set(written)
    _check_replaceable(obj, written, stale)
    # Keys kept by name are overwritten in place, so keys relative to them stay so.
    removed = mesh_bridge.remove_shape_keys(obj, lambda name: name in stale)
    mesh_bridge.write_shape_keys(obj, named_positions)
    key = obj.data.shape_keys
    key[OWN_KEYS] = written
    if boil is not None:
        key.key_blocks[boil_name].slider_min = -1.0  # the jitter swells and dents
    remove_value_curves(key, set(removed) | {name for name, _ in named_positions})
    if frame_start is not None:
        frames = dict(zip(names, keys))
        if boil is not None:
            values = boil_values(last_frame - frame_start + 1, seed)
            frames[boil_name] = list(zip(range(frame_start, last_frame + 1), values.tolist()))
        key_values_stepped(key, frames)
        scene.frame_start = min(scene.frame_start, frame_start)
        scene.frame_end = max(scene.frame_end, last_frame)
        scene.frame_set(scene.frame_current)


def shown_pose_times(key, frames, pose_time):
    """For each frame, the time along the shot of the pose that shows, from the stepped value curves.

    ``pose_time(name)`` gives a shape key's time (None: not a pose of the shot); only the keys
    E-StopMotion wrote count. The rest shape, shown when none is on, is time 0.
    """
    bag = channelbag(key)
    own = own_key_names(key)
    curves = []
    if bag is not None:
        for curve in bag.fcurves:
            name = curve.data_path[len('key_blocks["'):-len('"].value')] if curve.data_path.endswith('"].value') else ""
            time = pose_time(name) if name in own else None
            if time is not None:
                curves.append((time, curve))
    times = []
    for frame in frames:
        on = [time for time, curve in curves if curve.evaluate(frame) >= 0.5]
        times.append(max(on) if on else 0.0)
    return times
