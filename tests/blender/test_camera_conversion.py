"""The camera conversion against Blender's own projection."""

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Matrix, Vector

from camera_cases import look_at
from core.camera import blender_camera, project


def test_blender_camera_sees_what_the_cv_camera_sees():
    K = np.array([[1100.0, 0, 610.0], [0, 1100.0, 455.0], [0, 0, 1]])  # off-centre principal point
    R, t = look_at(np.array([3.0, -4.0, 2.0]), np.array([0.2, 0.1, 0.3]))
    spec = blender_camera(K, R, t, 1280, 960)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    camera.matrix_world = Matrix(spec.matrix_world.tolist())
    camera.data.lens, camera.data.sensor_width, camera.data.sensor_fit = spec.lens, spec.sensor_width, 'HORIZONTAL'
    camera.data.shift_x, camera.data.shift_y = spec.shift_x, spec.shift_y
    scene.render.resolution_x, scene.render.resolution_y = spec.width, spec.height
    scene.render.resolution_percentage = 100
    bpy.context.view_layer.update()
    points = np.random.default_rng(0).normal(scale=0.7, size=(20, 3))
    expected = project(K, R, t, points)
    for p, uv in zip(points, expected):
        ndc = world_to_camera_view(scene, camera, Vector(p))
        # Blender: (0, 0) bottom-left, (1, 1) top-right; pixels: from the top-left corner
        assert np.allclose([ndc.x * spec.width, (1 - ndc.y) * spec.height], uv, atol=1e-3)
