"""Which objects an operator works on: the active mesh is the source, the target is named or the other selected mesh."""

import bpy

from ..core.errors import EStopError


def source_and_target(context, target_name="", required=True):
    """``(source, target)`` mesh objects, or None when not ``required`` and they cannot be told."""
    try:
        source = context.active_object
        if source is None or source.type != 'MESH':
            raise EStopError("Make the source key pose (a mesh) the active object.")
        if target_name:
            target = bpy.data.objects.get(target_name)
            if target is None:
                raise EStopError(f"There is no object named '{target_name}': check the Target name.")
        else:
            target = _other_selected(context, source)
        if target is source:
            raise EStopError("Source and target are the same object: pick two key poses.")
        if target.type != 'MESH':
            raise EStopError(f"The target '{target.name}' is a {target.type.lower()}, not a mesh: pick a mesh object.")
        return source, target
    except EStopError:
        if required:
            raise
        return None


def _other_selected(context, source):
    others = [obj for obj in context.selected_objects if obj is not source]
    if not others:
        raise EStopError("Select the target key pose too (source active, target selected), or set Target.")
    meshes = [obj for obj in others if obj.type == 'MESH']
    if len(meshes) > 1:
        raise EStopError(f"{len(meshes)} other meshes are selected: select only the source and one target.")
    if not meshes:
        raise EStopError(f"The selected '{others[0].name}' is a {others[0].type.lower()}, not a mesh: select a mesh.")
    return meshes[0]
