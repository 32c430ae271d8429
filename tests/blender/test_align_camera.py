"""The camera-alignment helper moves the scene camera onto the frame's viewpoint."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from camera_cases import HEIGHT, WIDTH, look_at
from core.camera import project
from core.procedural import tentacle_character
from scene_helpers import mesh_object


@pytest.fixture
def figure_and_frame():
    V, _, F = tentacle_character(120.0, body_radius=1.0, tentacle_radius=0.35, tentacle_length=2.5,
                                 rings=40, segments=16)
    obj = mesh_object("Figure", V, F, location=(0.5, -0.2, 0.1))
    bpy.context.view_layer.objects.active = obj
    world = V + [0.5, -0.2, 0.1]
    K = np.array([[1100.0, 0, WIDTH / 2], [0, 1100.0, HEIGHT / 2], [0, 0, 1]])
    R, t = look_at(np.array([4.0, -6.0, 3.0]), world.mean(axis=0))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    return obj, world, K, R, t


def test_aligned_camera_projects_the_mesh_onto_the_clicks(figure_and_frame):
    obj, world, K, R, t = figure_and_frame
    rng = np.random.default_rng(4)
    chosen = rng.choice(len(world), 12, replace=False)
    clicks = project(K, R, t, world[chosen]) + rng.normal(scale=0.5, size=(12, 2))
    for (u, v), i in zip(clicks, chosen):
        bpy.ops.estopmotion.add_image_point(u=u, v=v, vertex=int(i))
    assert bpy.ops.estopmotion.align_camera() == {'FINISHED'}
    scene, camera = bpy.context.scene, bpy.context.scene.camera
    state = scene.estopmotion
    assert 0.2 < state.last_alignment_rms < 1.0
    # Blender's own projection through the aligned camera lands on the true pixels
    for p in world[::97]:
        ndc = world_to_camera_view(scene, camera, Vector(p))
        assert np.allclose([ndc.x * WIDTH, (1 - ndc.y) * HEIGHT], project(K, R, t, p[None])[0], atol=3.0)
    assert all(point.error_px < 2.0 for point in state.image_points)
    assert not bpy.ops.estopmotion.pick_image_points.poll()  # clicking needs the camera view of a viewport


def test_too_few_points_or_a_frame_of_another_size_leave_the_camera_alone(figure_and_frame, tmp_path):
    obj, world, K, R, t = figure_and_frame
    camera = bpy.context.scene.camera
    before = camera.matrix_world.copy()
    for i in range(4):
        bpy.ops.estopmotion.add_image_point(u=100.0 * i, v=50.0 * i, vertex=i)
    with pytest.raises(RuntimeError, match="at least 6 point pairs; there are 4"):
        bpy.ops.estopmotion.align_camera()
    frame = bpy.data.images.new("frame", 320, 240)
    frame.filepath_raw = str(tmp_path / "frame.png")
    frame.file_format = 'PNG'
    frame.save()
    camera.data.background_images.new().image = frame
    with pytest.raises(RuntimeError, match="The frame is 320x240 but the render is 1280x960"):
        bpy.ops.estopmotion.align_camera()
    assert camera.matrix_world == before
    # loading the frame through the helper sets the render size to match
    bpy.ops.estopmotion.load_frame(filepath=str(tmp_path / "frame.png"))
    scene = bpy.context.scene
    assert (scene.render.resolution_x, scene.render.resolution_y) == (320, 240)
    assert camera.data.background_images[0].image.filepath.endswith("frame.png")
