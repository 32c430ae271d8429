import bpy

from .base import EStopPanel


class ESTOPMOTION_UL_key_poses(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=f"{index + 1}.")
        row.prop(item, "object", text="")
        if index:
            row.prop(item, "landmarks_file", text="")


class ESTOPMOTION_PT_shot(EStopPanel, bpy.types.Panel):
    bl_label = "Shot"
    bl_idname = "ESTOPMOTION_PT_shot"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        layout.label(text="Key poses in playing order; the first carries the shot")
        row = layout.row()
        row.template_list("ESTOPMOTION_UL_key_poses", "", state, "key_poses", state, "key_pose_index", rows=3)
        col = row.column(align=True)
        col.operator("estopmotion.add_key_pose", text="", icon='ADD')
        col.operator("estopmotion.remove_key_pose", text="", icon='REMOVE')
        op = layout.operator("estopmotion.register_chain", icon='SEQUENCE')
        op.steps = state.steps
        op.frame_step = state.frame_step
        op.keyframe = state.keyframe
        op.key_hold, op.boil, op.boil_seed = state.key_hold, state.boil, state.boil_seed


CLASSES = (ESTOPMOTION_UL_key_poses, ESTOPMOTION_PT_shot)
