"""Blender glue: scene state, the bpy <-> numpy mesh bridge, shape-key animation.

Nothing here imports operators or panels; they import this.
"""

import bpy

from . import overlay, preferences, properties

CLASSES = (*preferences.CLASSES, *properties.CLASSES)


def attach_state():
    """Hangs the extension's state on Scene (call after the classes are registered)."""
    bpy.types.Scene.estopmotion = bpy.props.PointerProperty(type=properties.EStopSceneState)
    overlay.install()


def detach_state():
    overlay.uninstall()
    del bpy.types.Scene.estopmotion
