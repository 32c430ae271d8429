"""Modal click-in-pairs operators: click one thing, then its match, and so on (landmarks, image points)."""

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


class ClickPairs(EStopOperator):
    """The modal loop of both pickers. Left click: the first half of a pair, then the second;
    Ctrl+Z drops the half-made pair or the last one; Esc or right-click ends; anything else
    navigates the view. Subclasses implement ``start`` (may raise EStopError), ``first``
    and ``second`` (a click's value, or None after reporting a miss), ``add(context, a, b)``,
    ``items(context)`` (the list the pairs go to), ``prompt(context)`` and optionally ``done``."""

    bl_options = {'REGISTER', 'UNDO'}

    def invoke(self, context, event):
        try:
            self.start(context)
        except EStopError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        self.pending = None
        context.window_manager.modal_handler_add(self)
        self._status(context)
        return {'RUNNING_MODAL'}

    def _status(self, context):
        context.area.header_text_set(f"{self.prompt(context)}   Ctrl+Z: undo last   Esc / right-click: done")

    def done(self, context):
        pass

    def modal(self, context, event):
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
            return {'PASS_THROUGH'}  # navigate the view as usual
        self._status(context)
        return {'RUNNING_MODAL'}
