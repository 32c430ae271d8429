import os

import bpy

from ..core.errors import EStopError
from ..core.mat import turntable_mat
from ..estopmotion_addon import mesh_bridge
from .base import EStopOperator


class ESTOPMOTION_OT_save_turntable_mat(EStopOperator, bpy.types.Operator):
    """Save a printable turntable mat: a pattern that lets the cameras be solved under a plain clay figure"""

    bl_idname = "estopmotion.save_turntable_mat"
    bl_label = "Save Turntable Mat"
    bl_options = {'REGISTER'}  # writes a file, nothing in the scene

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    filter_glob: bpy.props.StringProperty(default="*.png", options={'HIDDEN'})
    size: bpy.props.IntProperty(name="Pixels", default=2400, min=256, max=12000,
                                description="Width of the image: print it at 300 dpi, 2400 pixels make 20 cm")

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = "turntable_mat.png"
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        if not self.filepath:
            raise EStopError("Choose a file to save the turntable mat to.")
        path = bpy.path.abspath(self.filepath)
        if not path.lower().endswith(".png"):
            path += ".png"
        folder = os.path.dirname(path) or "."
        if not os.path.isdir(folder):
            raise EStopError(f"The folder '{folder}' does not exist: pick another place to save the mat.")
        pattern = turntable_mat(self.size)
        image = bpy.data.images.new("EStop turntable mat", self.size, self.size)
        try:
            mesh_bridge.write_image_pixels(image, pattern / 255.0)
            image.filepath_raw, image.file_format = path, 'PNG'
            image.save()
        finally:
            bpy.data.images.remove(image)
        self.report({'INFO'}, f"Turntable mat saved to {path}: print it {self.size / 300 * 2.54:.0f} cm wide "
                              "(300 dpi) and stand the figure on it")


CLASSES = (ESTOPMOTION_OT_save_turntable_mat,)
