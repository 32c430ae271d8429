import bpy
import igl
import numpy as np

from ..core.errors import EStopError
from ..core.landmarks import landmark_warnings
from ..core.nricp import register_nricp
from ..estopmotion_addon import mesh_bridge
from ..estopmotion_addon.jobs import Job
from .base import EStopOperator
from .landmarks import scene_pairs
from .pairing import source_and_target

REGISTERED_KEY = "EStop registered"
DISTANCE_COLOURS = "EStop distance"


class ESTOPMOTION_OT_register(EStopOperator, bpy.types.Operator):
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

    def _prepare(self, context):
        """Everything the worker needs, read from Blender now (the worker never touches bpy)."""
        source, target = source_and_target(context, self.target)
        pairs = scene_pairs(context.scene.estopmotion)
        Vs = mesh_bridge.vertex_array(source, "source")
        Vt = mesh_bridge.vertex_array(target, "target", space_of=source)
        Fs, Ft = mesh_bridge.triangle_array(source, "source"), mesh_bridge.triangle_array(target, "target")
        for warning in landmark_warnings(pairs, Vs, len(Vt)):
            if "do not exist" in warning:
                raise EStopError(warning)
            self.report({'WARNING'}, warning)
        landmarks = [(p.source_index, p.target_index) for p in pairs]

        def work(progress):
            result = register_nricp(Vs, Fs, Vt, Ft, landmarks, progress=progress)
            back = np.sqrt(_squared_distance(Vt, result.vertices, Fs))
            return result, back

        return source.name, target.name, work

    def run(self, context):
        source, target, work = self._prepare(context)
        job = Job(work).run_blocking()
        return self._finish(context, source, target, job)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            source, target, work = self._prepare(context)
            self._names, self._job = (source, target), Job(work).start()
        except EStopError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            self._job.cancel()
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        wm = context.window_manager
        wm.progress_update(int(100 * self._job.fraction))
        context.workspace.status_text_set(f"{self._job.message} ({100 * self._job.fraction:.0f} %) - Esc to cancel")
        if not self._job.done:
            return {'RUNNING_MODAL'}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        try:
            return self._finish(context, *self._names, self._job)
        except EStopError as error:
            self.report({'WARNING'} if self._job.cancelled else {'ERROR'}, str(error))
            return {'CANCELLED'}

    def _finish(self, context, source_name, target_name, job):
        """Writes the result, on the main thread, only once the job has succeeded."""
        if job.error is not None:
            raise job.error
        result, back = job.result
        source = bpy.data.objects[source_name]
        if len(source.data.vertices) != len(result.vertices):
            raise EStopError(f"'{source_name}' changed while it was being registered: run Register again.")
        mesh_bridge.write_shape_keys(source, [(REGISTERED_KEY, result.vertices)])
        diagonal = float(np.linalg.norm(np.ptp(result.vertices, axis=0)))
        mesh_bridge.write_point_colours(source, DISTANCE_COLOURS, heat_colours(result.distances, 0.01 * diagonal))
        rmse = float(np.sqrt(np.mean(result.distances ** 2)))
        hausdorff = float(max(result.distances.max(), back.max()))
        state = context.scene.estopmotion
        state.last_registration = f"{source_name} -> {target_name}"
        state.last_registration_rmse, state.last_registration_hausdorff = rmse, hausdorff
        for warning in result.warnings:
            self.report({'WARNING'}, warning)
        self.report({'INFO'}, f"Registered '{source_name}' onto '{target_name}' as shape key '{REGISTERED_KEY}': "
                              f"RMSE {rmse:.4g}, Hausdorff {hausdorff:.4g}")
        return {'FINISHED'}


def _squared_distance(points, vertices, faces):
    return igl.point_mesh_squared_distance(points, vertices, faces)[0]


def heat_colours(values, high):
    """RGBA heat map (libigl's jet): 0 blue, ``high`` and beyond red."""
    x = np.clip(np.asarray(values, dtype=np.float64) / max(high, 1e-300), 0.0, 1.0)
    rgb = igl.colormap(igl.JET, x, False)
    return np.hstack([rgb, np.ones((len(x), 1))])


CLASSES = (ESTOPMOTION_OT_register,)
