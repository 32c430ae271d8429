"""Cameras from the Middlebury calibration put the object where the photos show it."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from shared_data import require_shared

# The dataset's README: the tight bounding box of the dinosaur.
BOX = np.array([[-0.061897, -0.018874, -0.057845], [0.010897, 0.068227, 0.015495]])


def test_the_dino_falls_inside_its_bounding_box_in_every_photo():
    folder = require_shared("middlebury", "dinoSparseRing")
    assert bpy.ops.estopmotion.add_cameras(filepath=str(folder / "dinoSR_par.txt")) == {'FINISHED'}
    scene = bpy.context.scene
    cameras = list(bpy.data.collections["EStop Cameras"].objects)
    assert len(cameras) == 16 and (scene.render.resolution_x, scene.render.resolution_y) == (640, 480)
    corners = [Vector((x, y, z)) for x in BOX[:, 0] for y in BOX[:, 1] for z in BOX[:, 2]]
    inside, overlap = [], []
    for camera in cameras:
        scene.camera = camera
        image = camera.data.background_images[0].image
        pixels = np.empty(640 * 480 * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        bright = pixels.reshape(480, 640, 4)[::-1, :, :3].mean(axis=2) > 0.19  # rows from the top
        ndc = np.array([world_to_camera_view(scene, camera, c)[:2] for c in corners])
        u0, u1 = ndc[:, 0].min() * 640, ndc[:, 0].max() * 640
        v0, v1 = (1 - ndc[:, 1].max()) * 480, (1 - ndc[:, 1].min()) * 480
        rows, cols = np.nonzero(bright)
        hit = (cols >= u0 - 2) & (cols <= u1 + 2) & (rows >= v0 - 2) & (rows <= v1 + 2)
        inside.append(hit.mean())
        # and the box is tight around them: overlap of the two rectangles, within the picture
        a = (max(u0, 0), max(v0, 0), min(u1, 639), min(v1, 479))
        b = (cols.min(), rows.min(), cols.max(), rows.max())
        w, h = min(a[2], b[2]) - max(a[0], b[0]), min(a[3], b[3]) - max(a[1], b[1])
        union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - max(w, 0) * max(h, 0)
        overlap.append(max(w, 0) * max(h, 0) / union)
    # the object's pixels lie in the projected box (a few shadows and specks aside), which fits them
    assert np.median(inside) > 0.97 and min(inside) > 0.9
    assert np.median(overlap) > 0.6


def test_a_bad_calibration_file_is_refused(tmp_path):
    (tmp_path / "x_par.txt").write_text("1\nimage.png 1 2 3\n")
    with pytest.raises(RuntimeError, match="not 22"):
        bpy.ops.estopmotion.add_cameras(filepath=str(tmp_path / "x_par.txt"))
    assert "EStop Cameras" not in bpy.data.collections


def test_upright_turns_the_camera_ring_level_and_keeps_the_views():
    folder = require_shared("middlebury", "dinoSparseRing")
    bpy.ops.estopmotion.add_cameras(filepath=str(folder / "dinoSR_par.txt"))
    scene = bpy.context.scene
    cameras = list(bpy.data.collections["EStop Cameras"].objects)
    probe = Vector(BOX.mean(axis=0).tolist())
    box = bpy.data.objects.new("probe", None)
    scene.collection.objects.link(box)
    box.location = probe
    bpy.context.view_layer.update()
    before = [tuple(world_to_camera_view(scene, c, box.matrix_world.translation)) for c in cameras]
    assert bpy.ops.estopmotion.upright() == {'FINISHED'}
    bpy.context.view_layer.update()
    centres = np.array([c.matrix_world.translation for c in cameras])
    _, s, Vt = np.linalg.svd(centres - centres.mean(axis=0))
    assert abs(Vt[2][2]) > 0.999  # the ring is level: its normal is the Z axis
    assert np.mean([c.matrix_world.to_3x3().col[1].z for c in cameras]) > 0  # cameras stand upright
    after = [tuple(world_to_camera_view(scene, c, box.matrix_world.translation)) for c in cameras]
    assert np.allclose(before, after, atol=1e-6)  # every object turned with the cameras


def test_chosen_photos_only_and_reruns_update():
    folder = require_shared("middlebury", "dinoSparseRing")
    path = str(folder / "dinoSR_par.txt")
    bpy.ops.estopmotion.add_cameras(filepath=path, photos="dinoSR0003, dinoSR0007.png")
    assert sorted(o.name for o in bpy.data.collections["EStop Cameras"].objects) == ["dinoSR0003", "dinoSR0007"]
    bpy.ops.estopmotion.add_cameras(filepath=path)
    assert len(bpy.data.collections["EStop Cameras"].objects) == 16 and len(bpy.data.cameras) == 16
    with pytest.raises(RuntimeError, match="No photo named nope"):
        bpy.ops.estopmotion.add_cameras(filepath=path, photos="nope")
