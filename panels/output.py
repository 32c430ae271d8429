import bpy

from .base import EStopPanel


class ESTOPMOTION_PT_output(EStopPanel, bpy.types.Panel):
    bl_label = "Cameras and Output"
    bl_idname = "ESTOPMOTION_PT_output"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        row = layout.row(align=True)
        row.operator("estopmotion.add_cameras", icon='CAMERA_DATA')
        row.operator("estopmotion.upright", text="", icon='EMPTY_SINGLE_ARROW')
        box = layout.box()
        box.label(text=f"Align camera to a frame: {len(state.image_points)} image points (6+)")
        for i, point in enumerate(state.image_points):
            box.label(text=f"{i + 1}. ({point.u:.0f}, {point.v:.0f}) -> vertex {point.vertex}: {point.error_px:.2f} px")
        row = box.row()
        row.operator("estopmotion.load_frame", text="Frame", icon='IMAGE_BACKGROUND')
        row.operator("estopmotion.pick_image_points", text="Pick", icon='RESTRICT_SELECT_OFF')
        row.operator("estopmotion.align_camera", icon='VIEW_CAMERA')
        if state.last_alignment_rms:
            row.label(text=f"{state.last_alignment_rms:.2f} px RMS")
        if state.last_alignment_warning:
            box.label(text=state.last_alignment_warning, icon='ERROR')
        col = layout.column(align=True)
        col.prop(state, "plate_inbetweens", text="")
        if state.plate_inbetweens == 'CLEAN':
            col.prop(state, "clean_plate", text="")
        col.prop(state, "shadow_catcher")
        op = col.operator("estopmotion.setup_compositing", icon='NODE_COMPOSITING')
        op.inbetweens, op.clean_plate = state.plate_inbetweens, state.clean_plate
        op.shadow_catcher = state.shadow_catcher
        col = layout.column(align=True)
        col.prop(state, "export_format", text="")
        col.prop(state, "export_fps")
        op = col.operator("estopmotion.export_game", icon='EXPORT')
        op.format, op.fps = state.export_format, state.export_fps


CLASSES = (ESTOPMOTION_PT_output,)
