"""Click landmark pairs in the viewport: a vertex on the source, then its match on the target, and so on."""

import bpy

from ..core.errors import EStopError
from ..estopmotion_addon import mesh_bridge
from .clicking import ClickPairs, PairClicks, click_ray, pick_on_object
from .landmarks import add_pair, refresh_landmark_state
from .pairing import source_and_target


class LandmarkClicks(PairClicks):
    def start(self, context):
        self.source, self.target = source_and_target(context)
        self.meshes = {obj.name: (mesh_bridge.vertex_array(obj), mesh_bridge.triangle_array(obj))
                       for obj in (self.source, self.target)}
        context.scene.estopmotion.landmark_source, context.scene.estopmotion.landmark_target = self.source, self.target

    def items(self, context):
        return context.scene.estopmotion.landmarks

    def prompt(self, context):
        which = self.source if self.pending is None else self.target
        return f"Landmark {len(self.items(context)) + 1}: click a vertex on '{which.name}'"

    def _vertex(self, context, xy, obj):
        vertex = pick_on_object(obj, *self.meshes[obj.name], *click_ray(context, xy))
        if vertex is None:
            self.report({'WARNING'}, f"Missed '{obj.name}': click on it")
        return vertex

    def first(self, context, xy):
        return self._vertex(context, xy, self.source)

    def second(self, context, xy):
        return self._vertex(context, xy, self.target)

    def add(self, context, source_vertex, target_vertex):
        add_pair(context.scene.estopmotion, source_vertex, target_vertex)

    def done(self, context):
        refresh_landmark_state(context, (self.source, self.target))


class ESTOPMOTION_OT_pick_landmarks(ClickPairs, bpy.types.Operator):
    """Click a vertex on the source, then the matching one on the target, and so on. Ctrl+Z removes the last pair; Esc or right-click ends"""

    bl_idname = "estopmotion.pick_landmarks"
    bl_label = "Pick Landmarks"
    session_class = LandmarkClicks

    @classmethod
    def poll(cls, context):
        if context.area is None or context.area.type != 'VIEW_3D':
            cls.poll_message_set("Run it from the 3D viewport")
            return False
        return context.mode == 'OBJECT'

    def run(self, context):
        raise EStopError("Pick Landmarks is interactive (click in the viewport); scripts use estopmotion.add_landmark.")


CLASSES = (ESTOPMOTION_OT_pick_landmarks,)
