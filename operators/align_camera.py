"""The camera-alignment helper: image points on an original frame, paired with mesh vertices, solve the camera."""

import bpy
import numpy as np
from mathutils import Matrix

from ..core.camera import blender_camera, solve_camera
from ..core.errors import EStopError, listed
from ..estopmotion_addon import mesh_bridge
from .base import EStopOperator


class ESTOPMOTION_OT_load_frame(EStopOperator, bpy.types.Operator):
    """Show an original frame behind the scene camera, and render at its size"""

    bl_idname = "estopmotion.load_frame"
    bl_label = "Load Frame"

    filepath: bpy.props.StringProperty(subtype='FILE_PATH')

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        scene = context.scene
        if scene.camera is None or scene.camera.type != 'CAMERA':
            raise EStopError("The scene has no camera: add one first.")
        image = mesh_bridge.load_image(self.filepath, "frame")
        data = scene.camera.data
        background = data.background_images[0] if len(data.background_images) else data.background_images.new()
        background.image = image
        data.show_background_images = True
        scene.render.resolution_x, scene.render.resolution_y = image.size
        scene.render.resolution_percentage = 100


class ESTOPMOTION_OT_add_image_point(EStopOperator, bpy.types.Operator):
    """Pair a point of the original frame (pixels from its top-left corner) with a vertex of the mesh"""

    bl_idname = "estopmotion.add_image_point"
    bl_label = "Add Image Point"

    u: bpy.props.FloatProperty(name="x (px)")
    v: bpy.props.FloatProperty(name="y (px)")
    vertex: bpy.props.IntProperty(name="Vertex", min=0)

    def run(self, context):
        state = context.scene.estopmotion
        obj = context.active_object
        if obj is not None and obj.type == 'MESH':
            state.alignment_mesh = obj
        if state.alignment_mesh is None:
            raise EStopError("Make the mesh the frame shows the active object first.")
        if self.vertex >= len(state.alignment_mesh.data.vertices):
            raise EStopError(f"'{state.alignment_mesh.name}' has no vertex {self.vertex}.")
        point = state.image_points.add()
        point.u, point.v, point.vertex = self.u, self.v, self.vertex
        state.image_point_index = len(state.image_points) - 1


class ESTOPMOTION_OT_align_camera(EStopOperator, bpy.types.Operator):
    """Solve the scene camera's pose (and focal length) from the image points, so the mesh lines up with the frame"""

    bl_idname = "estopmotion.align_camera"
    bl_label = "Align Camera"

    focal_px: bpy.props.FloatProperty(name="Focal Length (px)", default=0.0, min=0.0,
                                      description="Known focal length in pixels; 0 solves it too")

    def run(self, context):
        scene, state = context.scene, context.scene.estopmotion
        camera = scene.camera
        if camera is None or camera.type != 'CAMERA':
            raise EStopError("The scene has no camera: add one (it will be moved onto the frame's viewpoint).")
        points = list(state.image_points)
        if not points:
            raise EStopError("No image points yet: pair at least 6 points of the frame with mesh vertices.")
        if state.alignment_mesh is None:
            raise EStopError(f"The mesh of the {len(points)} image points was deleted: make the mesh the frame shows "
                             "active and pick the points again.")
        width, height = _frame_size(scene, camera)
        if self.focal_px and not MIN_FOCAL * width <= self.focal_px <= MAX_FOCAL * width:
            raise EStopError(f"A focal length of {self.focal_px:.4g} px on a {width} px wide frame is no real lens "
                             f"({MIN_FOCAL * width:.0f}-{MAX_FOCAL * width:.0f} px): give it in pixels, or 0 to solve it.")
        V = mesh_bridge.vertex_array(state.alignment_mesh, "mesh")
        lost = [i + 1 for i, p in enumerate(points) if p.vertex >= len(V)]
        if lost:
            raise EStopError(f"Image point(s) {listed(lost)} pair with vertices '{state.alignment_mesh.name}' no "
                             f"longer has (it has {len(V):,}): pick them again.")
        x = np.array([(p.u, p.v) for p in points])
        outside = [i + 1 for i, (u, v) in enumerate(x) if not (-0.01 * width <= u <= 1.01 * width
                                                               and -0.01 * height <= v <= 1.01 * height)]
        if outside:
            raise EStopError(f"Image point(s) {listed(outside)} lie outside the {width}x{height} frame: points are "
                             "pixels from the frame's top-left corner.")
        M = np.array(state.alignment_mesh.matrix_world)
        X = (V @ M[:3, :3].T + M[:3, 3])[[p.vertex for p in points]]
        solution = solve_camera(x, X, (width, height), self.focal_px or None)
        warning = _alignment_warning(solution, width)

        spec = blender_camera(solution.K, solution.R, solution.t, width, height)
        data = camera.data
        data.type, data.sensor_fit = 'PERSP', 'HORIZONTAL'
        data.lens, data.sensor_width = spec.lens, spec.sensor_width
        data.shift_x, data.shift_y = spec.shift_x, spec.shift_y
        camera.matrix_world = Matrix(spec.matrix_world.tolist())
        for point, error in zip(points, solution.errors_px):
            point.error_px = float(error)
        state.last_alignment_rms = solution.rms_px
        state.last_alignment_warning = warning
        self.report({'WARNING'} if warning else {'INFO'},
                    warning or f"Camera aligned: {solution.rms_px:.2f} px RMS over {len(points)} points, "
                               f"focal length {solution.focal_px:.0f} px")


MIN_FOCAL, MAX_FOCAL = 0.1, 50.0  # focal lengths in frame widths: a 170-degree fisheye to a 1.1-degree telephoto


def _alignment_warning(solution, width):
    """What the solve's figures say is off (pairs that disagree, an unlikely lens), or ""."""
    allowed = max(3.0, 0.002 * width)  # a few pixels: what careful clicks on a frame of this size reach
    if solution.rms_px > allowed:
        worst = np.argsort(solution.errors_px)[::-1][:3]
        named = ", ".join(f"{i + 1} ({solution.errors_px[i]:.0f} px)" for i in worst)
        return (f"Camera aligned, but {solution.rms_px:.1f} px RMS: some pairs do not match. Worst: {named}; "
                "check those clicks and their vertices.")
    if not MIN_FOCAL * width <= solution.focal_px <= MAX_FOCAL * width:
        return (f"Camera aligned, but with a focal length of {solution.focal_px:.0f} px on a {width} px wide frame, "
                "which no lens has: spread the points in depth too, or give the focal length.")
    return ""


def _frame_size(scene, camera):
    """The original frame's size: the camera's background image, which must match the render size."""
    render = (scene.render.resolution_x, scene.render.resolution_y)
    backgrounds = [b.image for b in camera.data.background_images if b.image is not None]
    if backgrounds:
        size = tuple(backgrounds[0].size)
        if size != render:
            raise EStopError(f"The frame is {size[0]}x{size[1]} but the render is {render[0]}x{render[1]}: "
                             "set the render resolution to the frame's size.")
    return render


CLASSES = (ESTOPMOTION_OT_load_frame, ESTOPMOTION_OT_add_image_point, ESTOPMOTION_OT_align_camera)
