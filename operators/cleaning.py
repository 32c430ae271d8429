"""Scans to clean key-pose meshes: clean the active mesh, or import a scan from another tool."""

import os

import bpy

from ..core.cleanup import clean_mesh, mesh_report, transfer_colours
from ..core.errors import EStopError
from ..core.scan_files import read_scan
from ..estopmotion_addon import mesh_bridge
from .job_operator import JobOperator


def describe(report):
    return (f"{report.faces:,} faces, {report.boundary_edges} boundary edges, "
            f"{report.non_manifold_edges} non-manifold edges, {report.non_manifold_vertices} non-manifold vertices, "
            f"{report.components} component{'s' if report.components != 1 else ''}, genus "
            f"{report.genus if report.genus >= 0 else '-'}, {'watertight' if report.watertight else 'not watertight'}")


def cleaned(V, F, colours, target_faces, progress):
    """The cleaned arrays, the colours carried over, and the report."""
    Vc, Fc, report = clean_mesh(V, F, target_faces, progress)
    return Vc, Fc, None if colours is None else transfer_colours(Vc, V, F, colours), report


def show_report(operator, state, report):
    state.last_clean_before, state.last_clean_after = describe(report.before), describe(report.after)
    note = " (rebuilt from its points: it could not be repaired in place)" if report.resurfaced else ""
    operator.report({'INFO'}, f"Cleaned{note}: {state.last_clean_after}")


class ESTOPMOTION_OT_clean_mesh(JobOperator, bpy.types.Operator):
    """Make the active mesh one watertight 2-manifold at the target face count (duplicates, non-manifold parts, holes, small pieces)"""

    bl_idname = "estopmotion.clean_mesh"
    bl_label = "Clean Mesh"

    target_faces: bpy.props.IntProperty(name="Target Faces", default=0, min=0,
                                        description="0: the scene's setting (E-StopMotion panel)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != 'MESH' or context.mode != 'OBJECT':
            cls.poll_message_set("Make a mesh active, in Object Mode")
            return False
        return True

    def prepare(self, context):
        obj, state = context.active_object, context.scene.estopmotion
        if obj.data.shape_keys is not None:
            raise EStopError(f"'{obj.name}' has shape keys, which cleaning would lose: clean the scan before "
                             "registering it, or remove its shape keys.")
        V, F = mesh_bridge.vertex_array(obj), mesh_bridge.triangle_array(obj)
        colours, target_faces = mesh_bridge.point_colours(obj), self.target_faces or state.clean_faces
        name = obj.name

        def finish(context, result):
            obj = bpy.data.objects.get(name)
            if obj is None or obj.type != 'MESH':
                raise EStopError(f"'{name}' was removed while it was being cleaned: nothing was changed.")
            self.write(context, obj, *result)

        return lambda progress: cleaned(V, F, colours, target_faces, progress), finish

    def write(self, context, obj, Vc, Fc, colours, report):
        state = context.scene.estopmotion
        old = obj.data
        mesh = mesh_bridge.new_mesh(old.name, Vc, Fc, colours)
        for material in old.materials:
            # a photo texture's UV layout does not survive re-meshing: bake it again after cleaning
            if material is not None and material.name not in mesh.materials \
                    and not material.name.startswith(mesh_bridge.PHOTO_TEXTURE):
                mesh.materials.append(material)
        obj.data = mesh
        if old.users == 0:
            bpy.data.meshes.remove(old)
        show_report(self, state, report)


class ESTOPMOTION_OT_import_scan(JobOperator, bpy.types.Operator):
    """Import a scan from Metashape, RealityScan, Meshroom or others (OBJ, PLY, STL, glTF) and clean it"""

    bl_idname = "estopmotion.import_scan"
    bl_label = "Import Scan"

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')
    filter_glob: bpy.props.StringProperty(default="*.obj;*.ply;*.stl;*.gltf;*.glb", options={'HIDDEN'})
    clean: bpy.props.BoolProperty(name="Clean", default=True, description="Clean it to the target face count")
    target_faces: bpy.props.IntProperty(name="Target Faces", default=0, min=0,
                                        description="0: the scene's setting (E-StopMotion panel)")

    def invoke(self, context, event):
        if self.filepath:  # a script or a drop gave the file: no file browser, but a job with progress
            return super().invoke(context, event)
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def prepare(self, context):
        path, state = bpy.path.abspath(self.filepath), context.scene.estopmotion
        if not os.path.isfile(path):
            raise EStopError(f"There is no file '{path}': choose the scan's OBJ, PLY, STL or glTF file.")
        clean, target_faces = self.clean, self.target_faces or state.clean_faces

        def work(progress):
            progress(0.0, "Reading the scan")
            V, F, colours = read_scan(path)
            if not clean:
                return V, F, colours, None, mesh_report(V, F)
            V, F, colours, report = cleaned(V, F, colours, target_faces, progress)
            return V, F, colours, report, None

        return work, lambda context, result: self.write(context, path, *result)

    def write(self, context, path, V, F, colours, report, measured):
        state = context.scene.estopmotion
        name = os.path.splitext(os.path.basename(path))[0]
        obj = bpy.data.objects.new(name, mesh_bridge.new_mesh(name, V, F, colours))
        context.scene.collection.objects.link(obj)
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        if report is not None:
            show_report(self, state, report)
        else:
            state.last_clean_before = state.last_clean_after = describe(measured)


CLASSES = (ESTOPMOTION_OT_clean_mesh, ESTOPMOTION_OT_import_scan)
