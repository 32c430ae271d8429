import bpy

from .base import EStopPanel


class ESTOPMOTION_UL_landmarks(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=f"{index + 1}.")
        row.prop(item, "name", text="", emboss=False)
        row.label(text=f"{item.source_index} \u2192 {item.target_index}")


class ESTOPMOTION_PT_registration(EStopPanel, bpy.types.Panel):
    bl_label = "Registration"
    bl_idname = "ESTOPMOTION_PT_registration"

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        layout.label(text="Landmarks: 10-15 pairs spread over the body", icon='INFO')
        row = layout.row()
        row.template_list("ESTOPMOTION_UL_landmarks", "", state, "landmarks", state, "landmark_index", rows=4)
        col = row.column(align=True)
        col.operator("estopmotion.pick_landmarks", text="", icon='RESTRICT_SELECT_OFF')
        col.operator("estopmotion.landmarks_from_selection", text="", icon='ADD')
        col.operator("estopmotion.remove_landmark", text="", icon='REMOVE')
        col.separator()
        col.operator("estopmotion.move_landmark", text="", icon='TRIA_UP').direction = 'UP'
        col.operator("estopmotion.move_landmark", text="", icon='TRIA_DOWN').direction = 'DOWN'
        col.separator()
        col.operator("estopmotion.clear_landmarks", text="", icon='X')
        row = layout.row(align=True)
        row.operator("estopmotion.load_landmarks", text="Load", icon='FILE_FOLDER')
        row.operator("estopmotion.save_landmarks", text="Save", icon='FILE_TICK')
        for line in state.landmark_warnings.splitlines():
            layout.label(text=line, icon='ERROR')
        op = layout.operator("estopmotion.register", icon='MOD_SHRINKWRAP')
        op.target = state.target.name if state.target else ""
        if state.last_registration:
            box = layout.box()
            box.label(text=f"Last: {state.last_registration}")
            box.label(text=f"RMSE {state.last_registration_rmse:.4g}, "
                           f"Hausdorff {state.last_registration_hausdorff:.4g}")


CLASSES = (ESTOPMOTION_UL_landmarks, ESTOPMOTION_PT_registration)
