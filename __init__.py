"""E-StopMotion: key poses of a stop-motion character to as-rigid-as-possible in-betweens.

The extension's front door: registers the classes of its three packages in one
loop. The geometry lives in ``core`` (no bpy); see README.md.
"""

import bpy

from . import estopmotion_addon, operators, panels

_CLASSES = (*estopmotion_addon.CLASSES, *operators.CLASSES, *panels.CLASSES)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    estopmotion_addon.attach_state()


def unregister():
    estopmotion_addon.detach_state()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
