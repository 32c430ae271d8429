"""Landmark pairs in the scene's E-StopMotion state: add, remove, reorder, from edit-mode selections, JSON."""

import bmesh
import bpy

from ..core.errors import EStopError
from ..core.landmarks import LandmarkPair, landmark_warnings, load_landmarks, save_landmarks
from ..estopmotion_addon import mesh_bridge
from .base import EStopOperator, remove_active_item
from .pairing import source_and_target


def scene_pairs(state):
    return [LandmarkPair(l.source_index, l.target_index, l.name) for l in state.landmarks]


def refresh_landmark_state(context, pair=None):
    """Remembers which meshes the landmarks belong to and what is wrong with them (for the panel)."""
    state = context.scene.estopmotion
    pair = pair or source_and_target(context, required=False)
    if pair is not None:
        state.landmark_source, state.landmark_target = pair
    source, target = state.landmark_source, state.landmark_target
    if source is None or target is None:
        state.landmark_warnings = ""
        return
    V = mesh_bridge.vertex_array(source, "source")
    state.landmark_warnings = "\n".join(landmark_warnings(scene_pairs(state), V, len(target.data.vertices)))


def add_pair(state, source_index, target_index, name=""):
    item = state.landmarks.add()
    item.source_index, item.target_index = source_index, target_index
    item.name = name or f"Landmark {len(state.landmarks)}"
    state.landmark_index = len(state.landmarks) - 1


class ESTOPMOTION_OT_add_landmark(EStopOperator, bpy.types.Operator):
    """Add a landmark pair by vertex indices (for scripts; artists pick them in the viewport)"""

    bl_idname = "estopmotion.add_landmark"
    bl_label = "Add Landmark"

    source_index: bpy.props.IntProperty(name="Source Vertex", min=0)
    target_index: bpy.props.IntProperty(name="Target Vertex", min=0)
    name: bpy.props.StringProperty(name="Name")

    def run(self, context):
        pair = source_and_target(context, required=False)
        if pair is not None:
            for obj, index, role in ((pair[0], self.source_index, "source"), (pair[1], self.target_index, "target")):
                if index >= len(obj.data.vertices):
                    raise EStopError(f"The {role} '{obj.name}' has {len(obj.data.vertices):,} vertices: "
                                     f"there is no vertex {index}.")
        add_pair(context.scene.estopmotion, self.source_index, self.target_index, self.name)
        refresh_landmark_state(context, pair)


class ESTOPMOTION_OT_remove_landmark(EStopOperator, bpy.types.Operator):
    """Remove the active landmark pair"""

    bl_idname = "estopmotion.remove_landmark"
    bl_label = "Remove Landmark"

    def run(self, context):
        remove_active_item(context.scene.estopmotion, "landmarks", "landmark_index", "landmark")
        refresh_landmark_state(context)


class ESTOPMOTION_OT_move_landmark(EStopOperator, bpy.types.Operator):
    """Move the active landmark pair up or down the list"""

    bl_idname = "estopmotion.move_landmark"
    bl_label = "Move Landmark"

    direction: bpy.props.EnumProperty(items=[('UP', "Up", ""), ('DOWN', "Down", "")])

    def run(self, context):
        state = context.scene.estopmotion
        i = state.landmark_index
        j = i - 1 if self.direction == 'UP' else i + 1
        if not (0 <= i < len(state.landmarks) and 0 <= j < len(state.landmarks)):
            return {'CANCELLED'}
        state.landmarks.move(i, j)
        state.landmark_index = j


class ESTOPMOTION_OT_clear_landmarks(EStopOperator, bpy.types.Operator):
    """Remove every landmark pair"""

    bl_idname = "estopmotion.clear_landmarks"
    bl_label = "Clear Landmarks"

    def run(self, context):
        context.scene.estopmotion.landmarks.clear()
        refresh_landmark_state(context)


class ESTOPMOTION_OT_landmarks_from_selection(EStopOperator, bpy.types.Operator):
    """Pair the vertices selected in Edit Mode on the source and on the target, in the order they were clicked"""

    bl_idname = "estopmotion.landmarks_from_selection"
    bl_label = "Landmarks from Selection"

    def run(self, context):
        source, target = source_and_target(context)
        orders = []
        for obj in (source, target):
            if obj.mode != 'EDIT':
                raise EStopError("Edit both meshes together (select both, Tab), select matching vertices in the "
                                 "same order on each, then run this.")
            bm = bmesh.from_edit_mesh(obj.data)
            orders.append([elem.index for elem in bm.select_history if isinstance(elem, bmesh.types.BMVert)])
        if not orders[0] or len(orders[0]) != len(orders[1]):
            raise EStopError(f"Clicked vertices: {len(orders[0])} on '{source.name}', {len(orders[1])} on "
                             f"'{target.name}': click the same number on each, in matching order.")
        state = context.scene.estopmotion
        for s, t in zip(*orders):
            add_pair(state, s, t)
        refresh_landmark_state(context, (source, target))
        self.report({'INFO'}, f"{len(orders[0])} landmark pairs added")


class _JsonFileOperator(EStopOperator):
    """Asks for a .json file when run from the UI; scripts pass ``filepath``."""

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    filter_glob: bpy.props.StringProperty(default="*.json", options={'HIDDEN'})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}


class ESTOPMOTION_OT_save_landmarks(_JsonFileOperator, bpy.types.Operator):
    """Save the landmark pairs to a JSON file"""

    bl_idname = "estopmotion.save_landmarks"
    bl_label = "Save Landmarks"
    bl_options = {'REGISTER'}

    def run(self, context):
        if not self.filepath:
            raise EStopError("Choose a file to save the landmarks to.")
        pair = source_and_target(context, required=False)
        names = (pair[0].name, pair[1].name) if pair else ("", "")
        try:
            save_landmarks(bpy.path.abspath(self.filepath), scene_pairs(context.scene.estopmotion), *names)
        except OSError as error:
            raise EStopError(f"Cannot write '{self.filepath}': {error.strerror}.") from error


class ESTOPMOTION_OT_load_landmarks(_JsonFileOperator, bpy.types.Operator):
    """Replace the landmark pairs with those of a JSON file"""

    bl_idname = "estopmotion.load_landmarks"
    bl_label = "Load Landmarks"

    def run(self, context):
        pairs, _, _ = load_landmarks(bpy.path.abspath(self.filepath))
        state = context.scene.estopmotion
        state.landmarks.clear()
        for p in pairs:
            add_pair(state, p.source_index, p.target_index, p.name)
        refresh_landmark_state(context)
        self.report({'INFO'}, f"{len(pairs)} landmark pairs loaded")


CLASSES = (
    ESTOPMOTION_OT_add_landmark, ESTOPMOTION_OT_remove_landmark, ESTOPMOTION_OT_move_landmark,
    ESTOPMOTION_OT_clear_landmarks, ESTOPMOTION_OT_landmarks_from_selection,
    ESTOPMOTION_OT_save_landmarks, ESTOPMOTION_OT_load_landmarks,
)
