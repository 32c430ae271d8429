"""A whole shot: key poses in order, registered onto one connectivity, with in-betweens."""

import bpy
import numpy as np

from ..core.arap import ArapInterpolator
from ..core.errors import EStopError
from ..core.landmarks import load_landmarks
from ..core.nricp import register_nricp
from ..estopmotion_addon import mesh_bridge, shape_key_animation
from ..estopmotion_addon.properties import MAX_INBETWEENS
from .base import EStopOperator, remove_active_item
from .interpolate import StepTiming, boil_of, inbetween_key_name, pose_time
from .job_operator import JobOperator


class ESTOPMOTION_OT_add_key_pose(EStopOperator, bpy.types.Operator):
    """Append meshes to the shot's key poses: the named object, or the selected meshes by name"""

    bl_idname = "estopmotion.add_key_pose"
    bl_label = "Add Key Pose"

    object: bpy.props.StringProperty(name="Object")
    landmarks_file: bpy.props.StringProperty(name="Landmarks", subtype='FILE_PATH')

    def run(self, context):
        state = context.scene.estopmotion
        if self.object:
            obj = bpy.data.objects.get(self.object)
            if obj is None or obj.type != 'MESH':
                raise EStopError(f"'{self.object}' is not a mesh object in this file.")
            objects = [obj]
        else:
            objects = sorted((o for o in context.selected_objects if o.type == 'MESH'), key=lambda o: o.name)
            if not objects:
                raise EStopError("Select the key-pose meshes to add (they are added by name).")
        for obj in objects:
            pose = state.key_poses.add()
            pose.name, pose.object, pose.landmarks_file = obj.name, obj, self.landmarks_file
        state.key_pose_index = len(state.key_poses) - 1


class ESTOPMOTION_OT_remove_key_pose(EStopOperator, bpy.types.Operator):
    """Remove the active key pose from the shot"""

    bl_idname = "estopmotion.remove_key_pose"
    bl_label = "Remove Key Pose"

    def run(self, context):
        remove_active_item(context.scene.estopmotion, "key_poses", "key_pose_index", "key pose")


def own_frame_warnings(poses):
    """Key poses reconstructed in Turntable mode with cameras of their own: each solve puts its scan
    in a frame of its own (its fitted cameras, its figure re-centred), so the poses can differ a
    little in place, size and heading, and the in-betweens then slide the figure."""
    def booth_of(pose, seen=()):
        other = next((p for p in poses if p.name == pose.booth_pose), None)
        return pose.name if other is None or other.name in seen else booth_of(other, (*seen, pose.name))

    first = poses[0]
    if not (first.photo_folder and first.capture_mode == 'TURNTABLE'):
        return []
    return [f"{pose.name} was reconstructed with cameras of its own, so its scan may sit a little off "
            f"{first.name}'s and the in-betweens slide the figure: if it was shot in the same booth, set its "
            f"'Same Booth As' to {first.name} and reconstruct it again."
            for pose in poses[1:] if pose.photo_folder and pose.capture_mode == 'TURNTABLE'
            and booth_of(pose) != booth_of(first)]


class ESTOPMOTION_OT_register_chain(StepTiming, JobOperator, bpy.types.Operator):
    """Register the first key pose onto each of the others, then make the in-betweens of the whole shot on the first"""

    bl_idname = "estopmotion.register_chain"
    bl_label = "Make Shot"

    steps: bpy.props.IntProperty(name="In-betweens", default=5, min=0, max=MAX_INBETWEENS, soft_max=48,
                                 description="In-betweens between consecutive key poses")

    def prepare(self, context):
        poses = list(context.scene.estopmotion.key_poses)
        if len(poses) < 2:
            raise EStopError(f"The shot has {len(poses)} key pose(s): add at least two (Add Key Pose).")
        missing = [p.name for p in poses if p.object is None]
        if missing:
            raise EStopError(f"Key pose(s) {', '.join(missing)} lost their mesh: set it or remove them.")
        base = poses[0].object
        Vs, Fs = mesh_bridge.vertex_array(base, "first key pose"), mesh_bridge.triangle_array(base)
        targets = []
        for pose in poses[1:]:
            Vt = mesh_bridge.vertex_array(pose.object, pose.name, space_of=base)
            landmarks, names = (), None
            if pose.landmarks_file:
                pairs, _, _ = load_landmarks(bpy.path.abspath(pose.landmarks_file))
                landmarks = [(p.source_index, p.target_index) for p in pairs]
                names = [p.name for p in pairs]
            same = mesh_bridge.same_connectivity(base, pose.object)  # then it needs no registration
            targets.append((pose.name, Vt, mesh_bridge.triangle_array(pose.object), landmarks, names, same))
        steps, base_name = self.steps, base.name
        frame_start = self.frame_start if self.keyframe else None
        frame_step = self.frame_step

        warnings = own_frame_warnings(poses)  # and the registrations' doubts, reported when the shot is written

        def work(progress):
            keys = [Vs]
            for k, (name, Vt, Ft, landmarks, names, same) in enumerate(targets):
                if same:
                    keys.append(Vt)
                    continue
                part = lambda f, m, k=k, name=name: progress((k + f) / (len(targets) + 1), f"{name}: {m}")
                result = register_nricp(Vs, Fs, Vt, Ft, landmarks, progress=part, landmark_names=names)
                warnings.extend(f"{name}: {w}" for w in result.warnings)
                keys.append(result.vertices)
            if progress(len(targets) / (len(targets) + 1), "In-betweens") is False:
                raise EStopError("Cancelled.")
            named = []
            ts = np.arange(1, steps + 1) / (steps + 1)
            for k in range(len(keys) - 1):
                frames = ArapInterpolator(keys[k], keys[k + 1], Fs).many(ts) if steps else []
                named += [(inbetween_key_name(k + t), X) for t, X in zip(ts, frames)]
                named.append((inbetween_key_name(k + 1), keys[k + 1]))
            return named

        hold = self.key_hold or None
        boil = boil_of(self, Vs, Fs)

        def finish(context, named):
            holds = [hold] + [hold if pose_time(name) % 1 == 0 else None for name, _ in named]  # key poses: whole times
            shape_key_animation.write_stepped_poses(context.scene, bpy.data.objects[base_name], named,
                                                    frame_start, frame_step, holds, boil)
            for warning in warnings:
                self.report({'WARNING'}, warning)
            self.report({'INFO'}, f"Shot on '{base_name}': {len(targets) + 1} key poses, {len(named)} shape keys")
            return {'FINISHED'}

        return work, finish


CLASSES = (ESTOPMOTION_OT_add_key_pose, ESTOPMOTION_OT_remove_key_pose, ESTOPMOTION_OT_register_chain)
