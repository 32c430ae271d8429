"""Modal click-in-pairs operators: click one thing, then its match, and so on (landmarks, image points).

The loop lives in a plain class, ``PairClicks``, that the operator hands its events to: Blender's
bpy module cannot deliver window events, so tests drive a session with the same code the modal runs.
"""

import numpy as np
from bpy_extras import view3d_utils

from ..core.errors import EStopError
from ..core.nricp import pick_vertex
from .base import EStopOperator


def pick_on_object(obj, V, F, origin, direction):
    """The vertex of ``obj`` nearest to where a world-space ray hits it, or None."""
    inverse = np.array(obj.matrix_world.inverted())
    local_origin = inverse[:3, :3] @ np.asarray(origin) + inverse[:3, 3]
    local_direction = inverse[:3, :3] @ np.asarray(direction)
    hit = pick_vertex(local_origin, local_direction, V, F)
    return None if hit is None else hit[0]


def click_ray(context, xy):
    """World-space origin and direction of the view ray under a click."""
    region, view = context.region, context.region_data
    return view3d_utils.region_2d_to_origin_3d(region, view, xy), view3d_utils.region_2d_to_vector_3d(region, view, xy)


class PairClicks:
    """One click-in-pairs session. Left click: the first half of a pair, then the second; Ctrl+Z
    drops the half-made pair or the last one; Esc or right-click ends; anything else navigates.

    Subclasses implement ``start(context)`` (may raise EStopError), ``first`` and ``second``
    (a click's value, or None after reporting a miss), ``add(context, a, b)``, ``items(context)``
    (the list the pairs go to), ``prompt(context)`` and optionally ``done(context)``."""

    def __init__(self, context, report):
        self.report, self.pending = report, None
        self.start(context)
        self._status(context)

    def _status(self, context):
        context.area.header_text_set(f"{self.prompt(context)}   Ctrl+Z: undo last   Esc / right-click: done")

    def done(self, context):
        pass

    def handle(self, context, event):
        """The modal step for one event: Blender's operator return set."""
        context.area.tag_redraw()
        if event.value != 'PRESS':
            return {'PASS_THROUGH'}
        if event.type in {'ESC', 'RIGHTMOUSE'}:
            context.area.header_text_set(None)
            self.done(context)
            return {'FINISHED'}
        if event.type == 'Z' and event.ctrl:
            items = self.items(context)
            if self.pending is not None:
                self.pending = None
            elif len(items):
                items.remove(len(items) - 1)
        elif event.type == 'LEFTMOUSE':
            xy = (event.mouse_region_x, event.mouse_region_y)
            if self.pending is None:
                self.pending = self.first(context, xy)
            else:
                second = self.second(context, xy)
                if second is not None:
                    self.add(context, self.pending, second)
                    self.pending = None
        else:
            return {'PASS_THROUGH'}
        self._status(context)
        return {'RUNNING_MODAL'}


class ClickPairs(EStopOperator):
    """The modal operator shell of a ``PairClicks`` session (subclasses set ``session_class``)."""

    bl_options = {'REGISTER', 'UNDO'}
    session_class = PairClicks

    def invoke(self, context, event):
        try:
            self.session = self.session_class(context, self.report)
        except EStopError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        context.window_manager.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        return self.session.handle(context, event)
