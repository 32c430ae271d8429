import os

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.camera import blender_camera, read_middlebury_cameras, ring_up_axis, rotation_onto_z
from ..core.errors import EStopError
from .base import EStopOperator

COLLECTION = "EStop Cameras"


class ESTOPMOTION_OT_add_cameras(EStopOperator, bpy.types.Operator):
    """Add a Blender camera per calibrated photo (Middlebury _par.txt), the photo as its background"""

    bl_idname = "estopmotion.add_cameras"
    bl_label = "Cameras from Calibration"

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    filter_glob: bpy.props.StringProperty(default="*.txt", options={'HIDDEN'})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        cameras = read_middlebury_cameras(bpy.path.abspath(self.filepath))
        missing = [os.path.basename(c["path"]) for c in cameras if not os.path.isfile(c["path"])]
        if missing:
            raise EStopError(f"Photos missing beside the calibration: {', '.join(missing[:5])}"
                             f"{' ...' if len(missing) > 5 else ''}. Keep the photos in the same folder.")
        images = [bpy.data.images.load(c["path"], check_existing=True) for c in cameras]
        sizes = {tuple(image.size) for image in images}
        if len(sizes) != 1:
            raise EStopError(f"The photos have {len(sizes)} different sizes: one camera set needs one size.")
        width, height = sizes.pop()
        scene = context.scene
        collection = bpy.data.collections.get(COLLECTION) or bpy.data.collections.new(COLLECTION)
        if collection.name not in scene.collection.children:
            scene.collection.children.link(collection)
        for camera, image in zip(cameras, images):
            spec = blender_camera(camera["K"], camera["R"], camera["t"], width, height)
            name = os.path.splitext(os.path.basename(camera["path"]))[0]
            data = bpy.data.cameras.new(name)
            data.lens, data.sensor_width, data.sensor_fit = spec.lens, spec.sensor_width, 'HORIZONTAL'
            data.shift_x, data.shift_y = spec.shift_x, spec.shift_y
            data.clip_start = 1e-3
            background = data.background_images.new()
            background.image = image
            data.show_background_images = True
            obj = bpy.data.objects.new(name, data)
            obj.matrix_world = Matrix(spec.matrix_world.tolist())
            collection.objects.link(obj)
        scene.render.resolution_x, scene.render.resolution_y = width, height
        scene.render.resolution_percentage = 100
        scene.camera = collection.objects[-1] if scene.camera is None else scene.camera
        self.report({'INFO'}, f"{len(cameras)} cameras added to '{COLLECTION}'")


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
