import bpy

from .base import EStopPanel


class ESTOPMOTION_PT_output(EStopPanel, bpy.types.Panel):
    bl_label = "Cameras and Output"
    bl_idname = "ESTOPMOTION_PT_output"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        layout.operator("estopmotion.add_cameras", icon='CAMERA_DATA')
        layout.operator("estopmotion.setup_compositing", icon='NODE_COMPOSITING')
        col = layout.column(align=True)
        col.prop(state, "export_format", text="")
        col.prop(state, "export_fps")
        op = col.operator("estopmotion.export_game", icon='EXPORT')
        op.format, op.fps = state.export_format, state.export_fps


CLASSES = (ESTOPMOTION_PT_output,)
