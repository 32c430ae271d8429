import bpy

from ..core.errors import EStopError
from ..core.landmarks import landmark_warnings
from ..core.metrics import heat_colours
from ..core.nricp import register_nricp
from ..estopmotion_addon import mesh_bridge
from .job_operator import JobOperator
from .landmarks import scene_pairs
from .pairing import source_and_target

REGISTERED_KEY = "EStop registered"
DOUBT_COLOURS = "EStop doubt"


class ESTOPMOTION_OT_register(JobOperator, bpy.types.Operator):
    """Deform the active mesh onto the target (non-rigid ICP with the landmark pairs), as a shape key"""

    bl_idname = "estopmotion.register"
    bl_label = "Register"

    target: bpy.props.StringProperty(name="Target", description="Object to register onto; empty: the other selected mesh")

    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        return True

    def prepare(self, context):
        source, target = source_and_target(context, self.target)
        pairs = scene_pairs(context.scene.estopmotion)
        Vs, Fs, Vt, Ft = read_pair(source, target)
        for warning in landmark_warnings(pairs, Vs, len(Vt)):
            if "do not exist" in warning:
                raise EStopError(warning)
            self.report({'WARNING'}, warning)
        landmarks = [(p.source_index, p.target_index) for p in pairs]
        names = [p.name for p in pairs]

        def work(progress):
            return register_nricp(Vs, Fs, Vt, Ft, landmarks, progress=progress, landmark_names=names)

        def finish(context, result):
            write_registration(self, context, source.name, target.name, result)
            return {'FINISHED'}

        return work, finish


def read_pair(source, target):
    """Source and target triangles, the target brought into the source's local space."""
    Vs = mesh_bridge.vertex_array(source, "source")
    Vt = mesh_bridge.vertex_array(target, "target", space_of=source)
    return Vs, mesh_bridge.triangle_array(source, "source"), Vt, mesh_bridge.triangle_array(target, "target")


def write_registration(operator, context, source_name, target_name, result):
    """The registered pose as shape key, the heat map of where it is doubtful (red), and the report."""
    source = bpy.data.objects[source_name]
    if len(source.data.vertices) != len(result.vertices):
        raise EStopError(f"'{source_name}' changed while it was being registered: run Register again.")
    mesh_bridge.write_shape_keys(source, [(REGISTERED_KEY, result.vertices)])
    mesh_bridge.write_point_colours(source, DOUBT_COLOURS, heat_colours(result.doubt, 1.0))
    rmse, hausdorff = result.rmse, result.hausdorff
    state = context.scene.estopmotion
    state.last_registration = f"{source_name} -> {target_name}"
    state.last_registration_rmse, state.last_registration_hausdorff = rmse, hausdorff
    for warning in result.warnings:
        operator.report({'WARNING'}, warning)
    operator.report({'INFO'}, f"Registered '{source_name}' onto '{target_name}' as shape key '{REGISTERED_KEY}': "
                              f"RMSE {rmse:.4g}, Hausdorff {hausdorff:.4g}")


CLASSES = (ESTOPMOTION_OT_register,)
