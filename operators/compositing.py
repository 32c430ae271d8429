import os

import bpy

from ..core.errors import EStopError
from ..core.frames import sequence_files
from ..estopmotion_addon.compositor import render_over_plate
from .base import EStopOperator


class ESTOPMOTION_OT_setup_compositing(EStopOperator, bpy.types.Operator):
    """Lay the render over the original frames: transparent film, Standard colours, Alpha Over in the compositor"""

    bl_idname = "estopmotion.setup_compositing"
    bl_label = "Composite over Frames"

    plate: bpy.props.StringProperty(name="Frame", subtype='FILE_PATH',
                                    description="The original frame, or the first file of a numbered sequence")

    def invoke(self, context, event):
        if not self.plate:
            context.window_manager.fileselect_add(self)
            return {'RUNNING_MODAL'}
        return self.execute(context)

    def run(self, context):
        path = bpy.path.abspath(self.plate)
        if not os.path.isfile(path):
            raise EStopError(f"There is no frame at '{self.plate}': pick the original frame's image file.")
        try:
            image = bpy.data.images.load(path, check_existing=True)
        except RuntimeError as error:
            raise EStopError(f"Blender cannot read '{self.plate}' as an image: {error}.") from error
        if image.size[0] == 0 or image.size[1] == 0:
            raise EStopError(f"'{self.plate}' has no pixels: pick another frame.")
        files = sequence_files(path)
        render_over_plate(context.scene, image, len(files))
        self.report({'INFO'}, f"Compositing the render over {len(files)} frame(s) of {image.size[0]}x{image.size[1]}")


CLASSES = (ESTOPMOTION_OT_setup_compositing,)
