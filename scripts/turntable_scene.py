"""Photographs of the built-in clay figure from known cameras, rendered by Blender (Workbench).

The ground truth of the reconstruction tests and ``make bench-recon``: two rings of cameras
around the figure (a turntable booth with two camera heights), flat-lit painted clay on a plain
backdrop, and the exact cameras in the reconstruction's own form (x_cam = R X + t).
"""

import hashlib
import json
import os
import pathlib
import shutil
import sys

import bpy
import numpy as np
from mathutils import Matrix

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from core.turntable import ring_of_cameras  # noqa: E402

BACKDROP = (0.62, 0.66, 0.70)
SCENE_VERSION = 1  # bump when render_turntable changes what the photos look like
# Renders of the tests, keyed by everything that goes into them: a test run renders each scene once
# for both Blender lines, and a fresh clone renders it anew.
CACHE = pathlib.Path(os.environ.get("ESTOP_RENDER_CACHE")
                     or pathlib.Path(__file__).resolve().parents[1] / ".cache" / "renders")


def ring_cameras(width, height, rings=((12.0, 18), (38.0, 18)), distance=3.4, focal_px=None, aim_height=0.2):
    """K, R, t of cameras on rings (elevation in degrees, count) about the z axis (up), looking at
    the point ``aim_height`` up it."""
    f = focal_px or 1.25 * width
    return [camera for elevation, count in rings
            for camera in ring_of_cameras(count, elevation, distance, aim_height, 0.0, 1, f, width, height)]


def render_turntable(folder, V, F, colours, cameras):
    """Renders ``(V, F)`` painted with per-vertex ``colours`` from each camera into ``folder``;
    returns the cameras with their photo ``path`` filled in."""
    from core.camera import blender_camera

    os.makedirs(folder, exist_ok=True)
    scene = bpy.data.scenes.new("EStop turntable")
    mesh = bpy.data.meshes.new("Clay figure")
    mesh.from_pydata(np.asarray(V).tolist(), [], np.asarray(F).tolist())
    mesh.shade_smooth()
    colour = mesh.color_attributes.new("Col", 'FLOAT_COLOR', 'POINT')
    rgba = np.concatenate([colours, np.ones((len(colours), 1))], axis=1).astype(np.float32)
    colour.data.foreach_set("color", rgba.ravel())
    figure = bpy.data.objects.new("Clay figure", mesh)
    scene.collection.objects.link(figure)
    scene.world = bpy.data.worlds.new("Backdrop")
    scene.world.color = BACKDROP
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.display.shading.light = 'FLAT'
    scene.display.shading.color_type = 'VERTEX'
    scene.display.render_aa = '8'
    scene.view_settings.view_transform = 'Standard'
    scene.render.image_settings.file_format = 'PNG'
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    shot = []
    for i, cam in enumerate(cameras):
        spec = blender_camera(cam["K"], cam["R"], cam["t"], cam["width"], cam["height"])
        camera.matrix_world = Matrix(spec.matrix_world.tolist())
        camera.data.lens, camera.data.sensor_width, camera.data.sensor_fit = spec.lens, spec.sensor_width, 'HORIZONTAL'
        camera.data.shift_x, camera.data.shift_y = spec.shift_x, spec.shift_y
        scene.render.resolution_x, scene.render.resolution_y = spec.width, spec.height
        scene.render.resolution_percentage = 100
        path = os.path.join(folder, f"view{i:03d}.png")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scene.name)
        shot.append(dict(cam, path=path))
    bpy.data.scenes.remove(scene)
    return shot


def cache_folder(prefix, settings, V, F, colours, cameras):
    """The render cache's folder for a scene, keyed by its ``settings`` (JSON), the figure and the cameras."""
    key = hashlib.sha1(json.dumps(settings).encode())
    for array in (V, F, colours, *(np.hstack([c["K"].ravel(), c["R"].ravel(), c["t"]]) for c in cameras)):
        key.update(np.ascontiguousarray(array).tobytes())
    return CACHE / f"{prefix}{key.hexdigest()[:16]}"


def fill_cache(cache, render, done="done"):
    """Calls ``render()`` (it writes the photos into the folder ``cache`` and returns their paths)
    unless an earlier run filled it: a folder counts only once its ``done`` file lists them."""
    if not (cache / done).exists():
        paths = render()
        (cache / done).write_text("\n".join(os.path.basename(p) for p in paths))


def cached_turntable(folder, V, F, colours, cameras):
    """``render_turntable`` through the render cache: the photos are copied into ``folder``."""
    cache = cache_folder("turntable-", [SCENE_VERSION], V, F, colours, cameras)
    fill_cache(cache, lambda: [c["path"] for c in render_turntable(str(cache), V, F, colours, cameras)])
    os.makedirs(folder, exist_ok=True)
    shot = []
    for i, cam in enumerate(cameras):
        path = os.path.join(folder, f"view{i:03d}.png")
        shutil.copyfile(cache / f"view{i:03d}.png", path)
        shot.append(dict(cam, path=path))
    return shot
