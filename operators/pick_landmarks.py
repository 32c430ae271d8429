"""Click landmark pairs in the viewport: a vertex on the source, then its match on the target, and so on."""

import bpy
import numpy as np
from bpy_extras import view3d_utils

from ..core.errors import EStopError
from ..core.nricp import pick_vertex
from ..estopmotion_addon import mesh_bridge
from .base import EStopOperator
from .landmarks import add_pair, refresh_landmark_state
from .pairing import source_and_target


def pick_on_object(obj, V, F, origin, direction):
    """The vertex of ``obj`` nearest to where a world-space ray hits it, or None."""
    inverse = np.array(obj.matrix_world.inverted())
    local_origin = inverse[:3, :3] @ np.asarray(origin) + inverse[:3, 3]
    local_direction = inverse[:3, :3] @ np.asarray(direction)
    hit = pick_vertex(local_origin, local_direction, V, F)
    return None if hit is None else hit[0]


class ESTOPMOTION_OT_pick_landmarks(EStopOperator, bpy.types.Operator):
    """Click a vertex on the source, then the matching one on the target, and so on. Ctrl+Z removes the last pair; Esc or right-click ends"""

    bl_idname = "estopmotion.pick_landmarks"
    bl_label = "Pick Landmarks"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if context.area is None or context.area.type != 'VIEW_3D':
            cls.poll_message_set("Run it from the 3D viewport")
            return False
        return context.mode == 'OBJECT'

    def run(self, context):
        raise EStopError("Pick Landmarks is interactive (click in the viewport); scripts use estopmotion.add_landmark.")

    def invoke(self, context, event):
        self.source, self.target = source_and_target(context)
        self.meshes = {obj.name: (mesh_bridge.vertex_array(obj), mesh_bridge.triangle_array(obj))
                       for obj in (self.source, self.target)}
        self.pending = None
        context.scene.estopmotion.landmark_source, context.scene.estopmotion.landmark_target = self.source, self.target
        context.window_manager.modal_handler_add(self)
        self._status(context)
        return {'RUNNING_MODAL'}

    def _status(self, context):
        which = self.source if self.pending is None else self.target
        count = len(context.scene.estopmotion.landmarks)
        context.area.header_text_set(f"Landmark {count + 1}: click a vertex on '{which.name}'   "
                                     "Ctrl+Z: undo last   Esc / right-click: done")

    def modal(self, context, event):
        context.area.tag_redraw()
        if event.type in {'ESC', 'RIGHTMOUSE'} and event.value == 'PRESS':
            context.area.header_text_set(None)
            refresh_landmark_state(context, (self.source, self.target))
            return {'FINISHED'}
        if event.type == 'Z' and event.ctrl and event.value == 'PRESS':
            state = context.scene.estopmotion
            if self.pending is not None:
                self.pending = None
            elif len(state.landmarks):
                state.landmarks.remove(len(state.landmarks) - 1)
            self._status(context)
            return {'RUNNING_MODAL'}
        if event.type == 'LEFTMOUSE' and event.value == 'PRESS':
            region, view = context.region, context.region_data
            xy = (event.mouse_region_x, event.mouse_region_y)
            origin = view3d_utils.region_2d_to_origin_3d(region, view, xy)
            direction = view3d_utils.region_2d_to_vector_3d(region, view, xy)
            obj = self.source if self.pending is None else self.target
            vertex = pick_on_object(obj, *self.meshes[obj.name], origin, direction)
            if vertex is None:
                self.report({'WARNING'}, f"Missed '{obj.name}': click on it")
            elif self.pending is None:
                self.pending = vertex
            else:
                add_pair(context.scene.estopmotion, self.pending, vertex)
                self.pending = None
            self._status(context)
            return {'RUNNING_MODAL'}
        return {'PASS_THROUGH'}  # navigate the view as usual


CLASSES = (ESTOPMOTION_OT_pick_landmarks,)
