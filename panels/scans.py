import bpy

from ..estopmotion_addon.libraries import missing_libraries
from ..estopmotion_addon.preferences import colmap_binary
from .base import EStopPanel


class ESTOPMOTION_PT_scans(EStopPanel, bpy.types.Panel):
    bl_label = "Key Poses from Photos"
    bl_idname = "ESTOPMOTION_PT_scans"

    def draw(self, context):
        layout = self.layout
        state = context.scene.estopmotion
        for library, steps, reason in missing_libraries():
            col = layout.column(align=True)
            col.alert = True
            col.label(text=f"{library} could not be loaded: {steps} are off", icon='ERROR')
            col.label(text=reason)
        layout.operator("estopmotion.import_photos", icon='IMAGE_DATA')
        layout.template_list("ESTOPMOTION_UL_key_poses", "scans", state, "key_poses", state, "key_pose_index", rows=2)
        if 0 <= state.key_pose_index < len(state.key_poses):
            pose = state.key_poses[state.key_pose_index]
            col = layout.column(align=True)
            col.prop(pose, "photo_folder")
            col.label(text=f"{pose.photo_count} photos")
            col.prop(pose, "capture_mode")
            if pose.capture_mode in {'FREE', 'TURNTABLE'}:  # plain clay: the mat gives the cameras features
                col.operator("estopmotion.save_turntable_mat", icon='TEXTURE')
            if pose.capture_mode == 'TURNTABLE':
                col.prop(pose, "photos_per_turn")
                col.prop_search(pose, "booth_pose", state, "key_poses")
            elif pose.capture_mode == 'CALIBRATED':
                col.prop(pose, "calibration_file")
        row = layout.row(align=True)
        row.prop(state, "silhouette_threshold", text="Silhouette")
        row.operator("estopmotion.preview_silhouette", text="", icon='HIDE_OFF')
        layout.prop(state, "remove_ground")
        layout.prop(state, "hull_resolution")
        layout.prop(state, "stereo", text="Stereo (recovers hollows)")
        if state.stereo:
            layout.label(text="Stereo by " + ("COLMAP (CUDA)" if colmap_binary(context) else "CPU plane sweep"
                                              " (a CUDA COLMAP can be set in the preferences)"))
        layout.operator("estopmotion.reconstruct", icon='MESH_MONKEY')
        if state.last_reconstruction:
            layout.label(text=state.last_reconstruction)
        box = layout.box()
        box.label(text="Clean up", icon='BRUSH_DATA')
        box.prop(state, "clean_faces")
        row = box.row(align=True)
        row.operator("estopmotion.clean_mesh", icon='MOD_REMESH')
        row.operator("estopmotion.import_scan", icon='IMPORT')
        box.operator("estopmotion.bake_texture", icon='TEXTURE')
        for label, text in (("Before", state.last_clean_before), ("After", state.last_clean_after)):
            if text:
                col = box.column(align=True)
                col.label(text=f"{label}:")
                for part in text.split(", "):
                    col.label(text=f"   {part}")


CLASSES = (ESTOPMOTION_PT_scans,)
