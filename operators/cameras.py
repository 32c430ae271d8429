import os

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.camera import read_middlebury_cameras, ring_up_axis, rotation_onto_z
from ..core.errors import EStopError
from ..estopmotion_addon.photo_cameras import COLLECTION, add_photo_cameras
from .base import EStopOperator


class ESTOPMOTION_OT_add_cameras(EStopOperator, bpy.types.Operator):
    """Add a Blender camera per calibrated photo (Middlebury _par.txt), the photo as its background"""

    bl_idname = "estopmotion.add_cameras"
    bl_label = "Cameras from Calibration"

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    filter_glob: bpy.props.StringProperty(default="*.txt", options={'HIDDEN'})
    photos: bpy.props.StringProperty(name="Photos", description="Only these photos (names, comma-separated); empty: all")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        cameras = read_middlebury_cameras(bpy.path.abspath(self.filepath))
        if self.photos.strip():
            wanted = {name.strip() for name in self.photos.split(",") if name.strip()}
            stem = lambda c: os.path.splitext(os.path.basename(c["path"]))[0]
            unknown = wanted - {stem(c) for c in cameras} - {os.path.basename(c["path"]) for c in cameras}
            if unknown:
                raise EStopError(f"No photo named {', '.join(sorted(unknown))} in the calibration.")
            cameras = [c for c in cameras if stem(c) in wanted or os.path.basename(c["path"]) in wanted]
        made = add_photo_cameras(context.scene, cameras)
        self.report({'INFO'}, f"{len(made)} cameras in '{COLLECTION}'")


class ESTOPMOTION_OT_upright(EStopOperator, bpy.types.Operator):
    """Turn the scene so the axis of the camera ring (or turntable) points up (+Z)"""

    bl_idname = "estopmotion.upright"
    bl_label = "Upright from Cameras"

    def run(self, context):
        collection = bpy.data.collections.get(COLLECTION)
        cameras = [o for o in collection.objects if o.type == 'CAMERA'] if collection else []
        if len(cameras) < 3:
            raise EStopError("Add the photo cameras first (Cameras from Calibration): the ring gives the up axis.")
        centres = [np.array(c.matrix_world.translation) for c in cameras]
        ups = [np.array(c.matrix_world.to_3x3().col[1]) for c in cameras]  # a Blender camera's +Y is up
        R = rotation_onto_z(ring_up_axis(centres, ups))
        centre = np.mean(centres, axis=0)
        turn = Matrix.Translation(Vector(centre)) @ Matrix(R.tolist()).to_4x4() @ Matrix.Translation(Vector(-centre))
        for obj in context.scene.objects:
            if obj.parent is None:
                obj.matrix_world = turn @ obj.matrix_world
        self.report({'INFO'}, f"Turned the scene by {np.degrees(np.arccos(np.clip(R[2, 2], -1, 1))):.1f} degrees")


CLASSES = (ESTOPMOTION_OT_add_cameras, ESTOPMOTION_OT_upright)
