import bpy

from .base import EStopPanel


class ESTOPMOTION_PT_inbetweens(EStopPanel, bpy.types.Panel):
    bl_label = "In-betweens"
    bl_idname = "ESTOPMOTION_PT_inbetweens"

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        source = context.active_object
        col = layout.column(align=True)
        col.label(text=f"Source: {source.name}" if source else "Source: (make a mesh active)", icon='MESH_DATA')
        col.prop(state, "target", text="Target")
        if state.target is None:
            col.label(text="Empty: the other selected mesh", icon='INFO')
        layout.prop(state, "steps")
        layout.prop(state, "method", text="")
        row = layout.row(align=True)
        row.prop(state, "keyframe")
        sub = row.row(align=True)
        sub.active = state.keyframe
        sub.prop(state, "frame_step", text="Frames")
        sub = layout.column(align=True)
        sub.active = state.keyframe
        sub.prop(state, "key_hold")
        row = sub.row(align=True)
        row.prop(state, "boil")
        row.prop(state, "boil_seed", text="Seed")
        op = layout.operator("estopmotion.interpolate", icon='SHAPEKEY_DATA')
        op.target = state.target.name if state.target else ""
        op.steps = state.steps
        op.method = state.method
        op.keyframe = state.keyframe
        op.frame_step = state.frame_step
        op.key_hold, op.boil, op.boil_seed = state.key_hold, state.boil, state.boil_seed
        if state.last_source:
            box = layout.box()
            box.label(text=f"Last: {state.last_source} ({state.last_method})")
            box.label(text=f"Area distortion: {100 * state.last_area_distortion:.4f} %")
            volume = f"{100 * state.last_volume_distortion:.4f} %" if state.last_has_volume else "n/a (open mesh)"
            box.label(text=f"Volume distortion: {volume}")


CLASSES = (ESTOPMOTION_PT_inbetweens,)
