"""Click image points on the original frame (the camera's background) and the mesh vertex each one shows."""

import bpy
from bpy_extras import view3d_utils

from ..core.camera import frame_pixel
from ..core.errors import EStopError
from ..estopmotion_addon import mesh_bridge
from .clicking import ClickPairs, PairClicks, click_ray, pick_on_object


class ImagePointClicks(PairClicks):
    def start(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'MESH':
            raise EStopError("Make the mesh the frame shows the active object first.")
        self.mesh = obj
        self.arrays = (mesh_bridge.vertex_array(obj), mesh_bridge.triangle_array(obj))
        context.scene.estopmotion.alignment_mesh = obj

    def items(self, context):
        return context.scene.estopmotion.image_points

    def prompt(self, context):
        what = "a point of the frame" if self.pending is None else f"its vertex on '{self.mesh.name}'"
        return f"Image point {len(self.items(context)) + 1}: click {what}"

    def first(self, context, xy):
        scene, camera = context.scene, context.scene.camera
        corners = [view3d_utils.location_3d_to_region_2d(context.region, context.region_data, camera.matrix_world @ c)
                   for c in camera.data.view_frame(scene=scene)]
        pixel = frame_pixel(xy, corners, (scene.render.resolution_x, scene.render.resolution_y))
        if pixel is None:
            self.report({'WARNING'}, "Click inside the camera frame")
        return pixel

    def second(self, context, xy):
        vertex = pick_on_object(self.mesh, *self.arrays, *click_ray(context, xy))
        if vertex is None:
            self.report({'WARNING'}, f"Missed '{self.mesh.name}': click on it")
        return vertex

    def add(self, context, pixel, vertex):
        point = self.items(context).add()
        (point.u, point.v), point.vertex = pixel, vertex


class ESTOPMOTION_OT_pick_image_points(ClickPairs, bpy.types.Operator):
    """In the camera view, click a point of the frame, then the mesh vertex it shows, and so on. Ctrl+Z removes the last pair; Esc or right-click ends"""

    bl_idname = "estopmotion.pick_image_points"
    bl_label = "Pick Image Points"
    session_class = ImagePointClicks

    @classmethod
    def poll(cls, context):
        space = context.space_data
        if context.area is None or context.area.type != 'VIEW_3D' or space.region_3d.view_perspective != 'CAMERA':
            cls.poll_message_set("Look through the scene camera (Numpad 0) in a 3D viewport")
            return False
        return context.scene.camera is not None

    def run(self, context):
        raise EStopError("Pick Image Points is interactive; scripts use estopmotion.add_image_point.")


CLASSES = (ESTOPMOTION_OT_pick_image_points,)
