"""Click image points on the original frame (the camera's background) and the mesh vertex each one shows."""

import bpy
from bpy_extras import view3d_utils

from ..core.camera import frame_pixel
from ..core.errors import EStopError
from ..estopmotion_addon import mesh_bridge
from .base import EStopOperator
from .pick_landmarks import pick_on_object


class ESTOPMOTION_OT_pick_image_points(EStopOperator, bpy.types.Operator):
    """In the camera view, click a point of the frame, then the mesh vertex it shows, and so on. Ctrl+Z removes the last pair; Esc or right-click ends"""

    bl_idname = "estopmotion.pick_image_points"
    bl_label = "Pick Image Points"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        space = context.space_data
        if context.area is None or context.area.type != 'VIEW_3D' or space.region_3d.view_perspective != 'CAMERA':
            cls.poll_message_set("Look through the scene camera (Numpad 0) in a 3D viewport")
            return False
        return context.scene.camera is not None

    def run(self, context):
        raise EStopError("Pick Image Points is interactive; scripts use estopmotion.add_image_point.")

    def invoke(self, context, event):
        obj = context.active_object
        if obj is None or obj.type != 'MESH':
            self.report({'ERROR'}, "Make the mesh the frame shows the active object first.")
            return {'CANCELLED'}
        self.mesh = obj
        self.arrays = (mesh_bridge.vertex_array(obj), mesh_bridge.triangle_array(obj))
        self.pending = None
        context.scene.estopmotion.alignment_mesh = obj
        context.window_manager.modal_handler_add(self)
        self._status(context)
        return {'RUNNING_MODAL'}

    def _status(self, context):
        what = "a point of the frame" if self.pending is None else f"its vertex on '{self.mesh.name}'"
        count = len(context.scene.estopmotion.image_points)
        context.area.header_text_set(f"Image point {count + 1}: click {what}   Ctrl+Z: undo last   "
                                     "Esc / right-click: done")

    def _frame_corners(self, context):
        scene, camera = context.scene, context.scene.camera
        corners = [camera.matrix_world @ c for c in camera.data.view_frame(scene=scene)]
        return [view3d_utils.location_3d_to_region_2d(context.region, context.region_data, c) for c in corners]

    def modal(self, context, event):
        context.area.tag_redraw()
        if event.type in {'ESC', 'RIGHTMOUSE'} and event.value == 'PRESS':
            context.area.header_text_set(None)
            return {'FINISHED'}
        state = context.scene.estopmotion
        if event.type == 'Z' and event.ctrl and event.value == 'PRESS':
            if self.pending is not None:
                self.pending = None
            elif len(state.image_points):
                state.image_points.remove(len(state.image_points) - 1)
            self._status(context)
            return {'RUNNING_MODAL'}
        if event.type == 'LEFTMOUSE' and event.value == 'PRESS':
            xy = (event.mouse_region_x, event.mouse_region_y)
            if self.pending is None:
                render = context.scene.render
                pixel = frame_pixel(xy, self._frame_corners(context), (render.resolution_x, render.resolution_y))
                if pixel is None:
                    self.report({'WARNING'}, "Click inside the camera frame")
                else:
                    self.pending = pixel
            else:
                origin = view3d_utils.region_2d_to_origin_3d(context.region, context.region_data, xy)
                direction = view3d_utils.region_2d_to_vector_3d(context.region, context.region_data, xy)
                vertex = pick_on_object(self.mesh, *self.arrays, origin, direction)
                if vertex is None:
                    self.report({'WARNING'}, f"Missed '{self.mesh.name}': click on it")
                else:
                    point = state.image_points.add()
                    (point.u, point.v), point.vertex = self.pending, vertex
                    self.pending = None
            self._status(context)
            return {'RUNNING_MODAL'}
        return {'PASS_THROUGH'}


CLASSES = (ESTOPMOTION_OT_pick_image_points,)
