"""Run in a fresh Python with BLENDER_USER_RESOURCES set: installs the built zip
the way Blender does, enables it and runs its operator. Prints one JSON line."""

import json
import os
import sys

import bpy

import time  # noqa: E402

zip_path, other_line_zip = sys.argv[1], sys.argv[2]
try:  # the other Blender line's zip: Blender must refuse it (its Blender versions exclude this one)
    bpy.ops.extensions.package_install_files(filepath=other_line_zip, repo="user_default")
except RuntimeError:
    pass
extensions = bpy.utils.user_resource('EXTENSIONS', path="user_default")
other_line_installed = os.path.isdir(os.path.join(extensions, "estopmotion"))
start = time.perf_counter()
result = bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True
)
install_seconds = time.perf_counter() - start
import addon_utils  # noqa: E402  (Blender's own module, available once bpy is)

module_name = "bl_ext.user_default.estopmotion"
package = sys.modules.get(module_name)
enabled = [m.__name__ for m in addon_utils.modules() if addon_utils.check(m.__name__)[1]]

from bl_ext.user_default.estopmotion.core.procedural import tentacle_character  # noqa: E402

V0, V1, F = tentacle_character(200.0, rings=24, segments=10)
for obj in bpy.context.scene.objects:  # the default file has a selected cube
    obj.select_set(False)
objects = []
for name, V in (("Rest", V0), ("Curled", V1)):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(V.tolist(), [], F.tolist())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.select_set(True)
    objects.append(obj)
bpy.context.view_layer.objects.active = objects[0]
status = bpy.ops.estopmotion.interpolate(steps=3)
for index in (0, 40, 120, len(V0) - 1):
    bpy.ops.estopmotion.add_landmark(source_index=index, target_index=index)
registered = bpy.ops.estopmotion.register()
keys = [b.name for b in objects[0].data.shape_keys.key_blocks]
operator_module = bpy.types.ESTOPMOTION_OT_interpolate.__module__
# the known-focal-length camera solve runs on the bundled pycolmap
from bl_ext.user_default.estopmotion.core.camera import project, solve_camera  # noqa: E402
import numpy as np  # noqa: E402

K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
X = np.random.default_rng(0).normal(size=(10, 3)) + [0, 0, 6]
camera = solve_camera(project(K, np.eye(3), np.zeros(3), X), X, (640, 480), 800.0)
# and cleaning runs on the bundled pymeshlab
bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3)
cleaned = bpy.ops.estopmotion.clean_mesh(target_faces=300)
cleaned_faces = len(bpy.context.active_object.data.polygons)
prefs = bpy.context.preferences.addons[module_name].preferences
import pycolmap  # noqa: E402
import pymeshlab  # noqa: E402
import scipy  # noqa: E402
import igl  # noqa: E402

print("RESULT " + json.dumps({
    "install": sorted(result), "status": sorted(status), "registered": sorted(registered), "keys": keys,
    "package_file": package.__file__, "enabled": module_name in enabled,
    "operator_module": operator_module, "scipy": scipy.__file__, "igl": igl.__file__,
    "pycolmap": pycolmap.__file__, "camera_rms": camera.rms_px, "pymeshlab": pymeshlab.__file__,
    "cleaned": sorted(cleaned), "cleaned_faces": cleaned_faces, "colmap_binary": prefs.colmap_binary,
    "install_seconds": install_seconds, "other_line_installed": other_line_installed,
}))
sys.stdout.flush()
os._exit(0)  # see tests/conftest.py: bpy 4.5 can hang in its exit handlers
