import re

import bpy
import numpy as np

from ..core.arap import ArapInterpolator, linear_interpolate
from ..core.errors import EStopError
from ..core.meshcheck import bounding_box_diagonal
from ..core.metrics import distortion_report
from ..core.timing import boil_displacement
from ..estopmotion_addon import mesh_bridge, shape_key_animation
from ..estopmotion_addon.properties import MAX_INBETWEENS
from .base import EStopOperator
from .pairing import source_and_target

TARGET_KEY = "EStop target"
_POSE_KEY = re.compile(r"EStop \d+\.\d{3}")
BOIL_KEY = "EStop boil"


def inbetween_key_name(t):
    """Named by the time along the shot: 0.250 between the first two key poses, 1.500 after the second."""
    return f"EStop {t:.3f}"


def pose_time(name):
    """The time along the shot of a pose key's name ("EStop 0.250" 0.25, "EStop target" 1), or None."""
    if name == TARGET_KEY:
        return 1.0
    if _POSE_KEY.fullmatch(name):
        return float(name.split()[1])
    return None


def boil_of(operator, V, F):
    """(key name, displacement, seed) for ``write_stepped_poses``, or None without boil."""
    if not (operator.boil > 0 and operator.keyframe):
        return None
    size = bounding_box_diagonal(V)
    return BOIL_KEY, boil_displacement(V, F, operator.boil * size, operator.boil_seed), operator.boil_seed


class StepTiming:
    """Timing properties shared by the operators that key poses for stepped playback."""

    keyframe: bpy.props.BoolProperty(name="Keyframe", default=True, description="Key the poses for stepped playback")
    frame_start: bpy.props.IntProperty(name="Start Frame", default=1, description="Frame that shows the first pose")
    frame_step: bpy.props.IntProperty(name="Frames per Pose", default=1, min=1, max=100,
                                      description="1: on ones, 2: on twos, and so on")
    key_hold: bpy.props.IntProperty(name="Key Pose Hold", default=0, min=0, max=1000,
                                    description="Frames each key pose is held; 0: like the in-betweens")
    boil: bpy.props.FloatProperty(name="Boil", default=0.0, min=0.0, max=0.05, precision=4,
                                  description="Hand-made jitter per frame, as a fraction of the object's size")
    boil_seed: bpy.props.IntProperty(name="Boil Seed", default=0, min=0)


class ESTOPMOTION_OT_interpolate(StepTiming, EStopOperator, bpy.types.Operator):
    """Generate in-between poses from the active mesh to the target as shape keys"""

    bl_idname = "estopmotion.interpolate"
    bl_label = "Make In-betweens"

    target: bpy.props.StringProperty(
        name="Target", description="Name of the object to interpolate to; empty: the other selected mesh",
    )
    target_key: bpy.props.StringProperty(
        name="Target Shape Key",
        description="Interpolate to this shape key of the source instead (e.g. 'EStop registered')",
    )
    steps: bpy.props.IntProperty(name="In-betweens", default=9, min=1, max=MAX_INBETWEENS, soft_max=48)
    method: bpy.props.EnumProperty(
        name="Method", default='ARAP',
        items=[('ARAP', "As-rigid-as-possible", "Interpolate rotations and stretches per triangle"),
               ('LINEAR', "Linear", "Interpolate each vertex along a straight line")],
    )

    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        obj = context.active_object
        if obj is None or obj.type != 'MESH':
            cls.poll_message_set("Make the source key pose (a mesh) the active object")
            return False
        return True

    def run(self, context):
        if self.target_key:
            source = context.active_object
            if source is None or source.type != 'MESH':
                raise EStopError("Make the mesh with the target shape key the active object.")
            V1 = mesh_bridge.shape_key_array(source, self.target_key)
        else:
            source, target = source_and_target(context, self.target)
            mesh_bridge.require_same_connectivity(source, target)
            V1 = mesh_bridge.vertex_array(target, "target", space_of=source, evaluated=True)  # as posed
        V0 = mesh_bridge.vertex_array(source, "source")
        F = mesh_bridge.triangle_array(source, "source")
        ts = np.arange(1, self.steps + 1) / (self.steps + 1)
        if self.method == 'ARAP':
            frames = ArapInterpolator(V0, V1, F).many(ts)
        else:
            frames = np.stack([linear_interpolate(V0, V1, t) for t in ts])
        report = distortion_report(frames, ts, V0, V1, F, edge_lengths=False)
        names = [inbetween_key_name(t) for t in ts] + [TARGET_KEY]
        scene = context.scene
        hold = self.key_hold or None
        shape_key_animation.write_stepped_poses(
            scene, source, list(zip(names, [*frames, V1])),
            self.frame_start if self.keyframe else None, self.frame_step,
            holds=[hold] + [None] * self.steps + [hold], boil=boil_of(self, V0, F))

        state = scene.estopmotion
        state.last_source = source.name
        state.last_method = self.method
        state.last_area_distortion = report.area_stats["mean_abs"]
        state.last_has_volume = report.volume is not None
        state.last_volume_distortion = report.volume_stats["mean_abs"] if report.volume is not None else 0.0
        volume = f", volume {100 * state.last_volume_distortion:.4f} %" if state.last_has_volume else ""
        self.report({'INFO'}, f"{len(names)} shape keys on '{source.name}'; mean distortion: "
                              f"area {100 * state.last_area_distortion:.4f} %{volume}")
        return {'FINISHED'}

    def invoke(self, context, event):
        # From the UI, a frame start left alone means the scene's.
        if not self.properties.is_property_set("frame_start"):
            self.frame_start = context.scene.frame_start
        return self.execute(context)


CLASSES = (ESTOPMOTION_OT_interpolate,)
