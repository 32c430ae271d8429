import os

import bpy
from mathutils import Vector

from ..core.errors import EStopError
from ..core.frames import image_size, odd_sized, plates_for_frames, sequence_files
from ..estopmotion_addon import mesh_bridge, shape_key_animation
from ..estopmotion_addon.compositor import render_over_plate
from .base import EStopOperator
from .interpolate import pose_time


class ESTOPMOTION_OT_setup_compositing(EStopOperator, bpy.types.Operator):
    """Lay the render over the original frames: transparent film, Standard colours, Alpha Over in the compositor"""

    bl_idname = "estopmotion.setup_compositing"
    bl_label = "Composite over Frames"

    plate: bpy.props.StringProperty(name="Frame", subtype='FILE_PATH',
                                    description="The original frame, or the first file of a numbered sequence")
    inbetweens: bpy.props.EnumProperty(
        name="In-between Frames", default='NEAREST',
        items=[('NEAREST', "Nearest Key Frame", "In-betweens show the photo of the nearest key pose"),
               ('CLEAN', "Clean Plate", "In-betweens show the clean plate (the set without the figure)")],
        description="With the active object keyed by E-StopMotion, key-pose frames show their own photo",
    )
    clean_plate: bpy.props.StringProperty(name="Clean Plate", subtype='FILE_PATH')
    shadow_catcher: bpy.props.BoolProperty(
        name="Shadow Catcher", default=False,
        description="A ground plane under the active object that only receives its shadows (Cycles)",
    )

    def invoke(self, context, event):
        if not self.plate:
            context.window_manager.fileselect_add(self)
            return {'RUNNING_MODAL'}
        return self.execute(context)

    def run(self, context):
        files = sequence_files(bpy.path.abspath(self.plate))
        odd = odd_sized(files) if os.path.isfile(files[0]) else []
        if odd:
            (name, (w, h)), more = odd[0], f" and {len(odd) - 1} more" if len(odd) > 1 else ""
            first = "x".join(map(str, image_size(files[0])))
            raise EStopError(f"Frame {name} is {w}x{h}{more}, the sequence's first frame {first}: every frame "
                             "of a sequence must have one size.")
        scene = context.scene
        figure = context.active_object
        if self.shadow_catcher and (figure is None or figure.type != 'MESH'):
            raise EStopError("Make the figure the active object: the shadow catcher goes under it.")
        with mesh_bridge.images_removed_on_error():
            image = mesh_bridge.load_image(self.plate, "frame")
            schedule, clean = self._schedule(context, len(files), image)
        render_over_plate(scene, image, len(files), schedule, clean)
        if self.shadow_catcher:
            shadow_catcher_under(figure, scene)
        mapped = " mapped to the key poses" if schedule else ""
        self.report({'INFO'}, f"Compositing the render over {len(files)} frame(s) of {image.size[0]}x{image.size[1]}"
                              f"{mapped}")

    def _schedule(self, context, plate_count, image):
        """{frame: plate index or None} for an object keyed by E-StopMotion, else None (frame by frame)."""
        obj = context.active_object
        key = obj.data.shape_keys if obj is not None and obj.type == 'MESH' else None
        if not shape_key_animation.own_key_names(key):
            return None, None
        scene = context.scene
        frames = range(scene.frame_start, scene.frame_end + 1)
        times = shape_key_animation.shown_pose_times(key, frames, pose_time)
        plates = plates_for_frames(times, self.inbetweens)
        needed = max(p for p in plates if p is not None) + 1
        if needed > plate_count:
            raise EStopError(f"'{obj.name}' shows {needed} key poses but {plate_count} original frame(s) were "
                             "found: name them as a numbered sequence, one per key pose.")
        clean = None
        if self.inbetweens == 'CLEAN':
            if not self.clean_plate:
                raise EStopError("Pick the clean plate (the set without the figure) for the in-between frames.")
            clean = mesh_bridge.load_image(self.clean_plate, "clean plate")
            if tuple(clean.size) != tuple(image.size):
                raise EStopError(f"The clean plate is {clean.size[0]}x{clean.size[1]}, the frames "
                                 f"{image.size[0]}x{image.size[1]}: they must match.")
        return dict(zip(frames, plates)), clean


SHADOW_CATCHER = "EStop Shadow Catcher"


def shadow_catcher_under(obj, scene):
    """A ground plane (made once, then moved) under ``obj``'s lowest point, three times its size."""
    corners = [obj.matrix_world @ Vector(c) for c in obj.bound_box]
    low = min(c.z for c in corners)
    centre = sum(corners, Vector()) / 8.0
    size = 3.0 * max(max(c.x for c in corners) - min(c.x for c in corners),
                     max(c.y for c in corners) - min(c.y for c in corners))
    plane = bpy.data.objects.get(SHADOW_CATCHER)
    if plane is None:
        mesh = bpy.data.meshes.new(SHADOW_CATCHER)
        mesh.from_pydata([(-0.5, -0.5, 0), (0.5, -0.5, 0), (0.5, 0.5, 0), (-0.5, 0.5, 0)], [], [(0, 1, 2, 3)])
        plane = bpy.data.objects.new(SHADOW_CATCHER, mesh)
        scene.collection.objects.link(plane)
    plane.location = (centre.x, centre.y, low)
    plane.scale = (size, size, 1.0)
    plane.is_shadow_catcher = True
    return plane


CLASSES = (ESTOPMOTION_OT_setup_compositing,)
