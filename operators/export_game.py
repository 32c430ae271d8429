import os

import bpy

from ..core.errors import EStopError
from ..estopmotion_addon.properties import EXPORT_FORMATS
from .base import EStopOperator

EXTENSIONS = {'GLB': ".glb", 'FBX': ".fbx", 'OBJ': ".obj"}


class ESTOPMOTION_OT_export_game(EStopOperator, bpy.types.Operator):
    """Export the active object's stop-motion poses for a game engine"""

    bl_idname = "estopmotion.export_game"
    bl_label = "Export for Game Engines"
    bl_options = {'REGISTER'}

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    format: bpy.props.EnumProperty(name="Format", items=EXPORT_FORMATS, default='GLB')
    fps: bpy.props.IntProperty(name="Frame Rate", default=0, min=0, max=240,
                               description="Frames per second of the export; 0 keeps the scene's")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'MESH' or obj.data.shape_keys is None:
            raise EStopError("Make the object with the in-betweens active (run Make In-betweens or Make Shot first).")
        if not self.filepath:
            raise EStopError("Choose a file to export to.")
        path = bpy.path.abspath(self.filepath)
        if not path.lower().endswith(EXTENSIONS[self.format]):
            path += EXTENSIONS[self.format]
        folder = os.path.dirname(path) or "."
        if not os.path.isdir(folder):
            raise EStopError(f"The folder '{folder}' does not exist: pick another place to export to.")
        scene = context.scene
        if self.fps:
            scene.render.fps, scene.render.fps_base = self.fps, 1.0
        selected = [o for o in context.selected_objects]
        for other in selected:
            other.select_set(False)
        obj.select_set(True)
        try:
            if self.format == 'GLB':
                bpy.ops.export_scene.gltf(
                    filepath=path, export_format='GLB', use_selection=True, export_animations=True,
                    export_morph=True, export_morph_animation=True, export_force_sampling=False,
                    # morph weights are sampled per frame; each sample holds until the next
                    export_sampling_interpolation_fallback='STEP')
            elif self.format == 'FBX':
                # The scene's own animation stack: the per-action and NLA stacks only carry objects'
                # actions, never a shape-key (Key) action. Weights sampled every frame, unsimplified.
                bpy.ops.export_scene.fbx(filepath=path, use_selection=True, object_types={'MESH'},
                                         bake_anim=True, bake_anim_use_all_actions=False,
                                         bake_anim_use_nla_strips=False, bake_anim_step=1.0,
                                         bake_anim_simplify_factor=0.0, add_leaf_bones=False)
            else:
                bpy.ops.wm.obj_export(filepath=path, export_selected_objects=True, export_animation=True,
                                      start_frame=scene.frame_start, end_frame=scene.frame_end,
                                      forward_axis='Y', up_axis='Z', export_materials=False)
        finally:
            obj.select_set(False)
            for other in selected:
                other.select_set(True)
        self.report({'INFO'}, f"Exported '{obj.name}' as {self.format} to {path}")


CLASSES = (ESTOPMOTION_OT_export_game,)
