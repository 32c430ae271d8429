"""Run in a fresh Python: pymeshlab and pycolmap fail to load (as the glibc-2.35 wheel does on an
older Linux), then the extension is loaded from source and every step is tried. Prints one JSON line."""

import importlib.abc
import json
import os
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
REASON = "/lib/x86_64-linux-gnu/libc.so.6: version `GLIBC_2.35' not found (required by {name}.so)"
BROKEN = ("pymeshlab", "pycolmap")


class RefuseToLoad(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        top = fullname.split(".")[0]
        if top in BROKEN:
            raise ImportError(REASON.format(name=top))
        return None


if not os.environ.get("ESTOP_KEEP_LIBRARIES"):  # for comparing with the libraries loaded
    sys.meta_path.insert(0, RefuseToLoad())
sys.path[:0] = [str(HERE), str(HERE.parents[1]), str(HERE.parents[1] / "scripts")]

import bpy  # noqa: E402
from dev_extension import load_from_source  # noqa: E402

extension = load_from_source()

from core.procedural import tentacle_character  # noqa: E402
from panel_drawing import draw_panels, labels  # noqa: E402
from scene_helpers import clicks_on_frame, mesh_object, select_pair  # noqa: E402

folder = pathlib.Path(sys.argv[1])
result = {}


def attempt(name, call):
    try:
        result[name] = sorted(call())
    except RuntimeError as error:  # an operator's error report
        result[name] = str(error).strip()


bpy.ops.wm.read_homefile(use_empty=True)
V0, V1, F = tentacle_character(120.0, rings=16, segments=8)
rest, curled = mesh_object("Rest", V0, F), mesh_object("Curled", V1, F)
select_pair(rest, curled)
attempt("interpolate", lambda: bpy.ops.estopmotion.interpolate(steps=2, frame_start=1, frame_step=1))
for index in (0, 30, 60, len(V0) - 1):
    bpy.ops.estopmotion.add_landmark(source_index=index, target_index=index)
attempt("register", lambda: bpy.ops.estopmotion.register())

scene = bpy.context.scene
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
scene.collection.objects.link(camera)
scene.camera = camera
camera.location, camera.rotation_euler = (0.0, -8.0, 0.5), (1.5, 0.0, 0.0)
bpy.context.view_layer.update()  # the camera's matrix_world
scene.render.resolution_x, scene.render.resolution_y = 320, 240
bpy.context.view_layer.objects.active = rest
for u, v, i in clicks_on_frame(rest, 10):
    bpy.ops.estopmotion.add_image_point(u=u, v=v, vertex=i)
focal = camera.data.lens / camera.data.sensor_width * 320
attempt("align_camera_known_focal", lambda: bpy.ops.estopmotion.align_camera(focal_px=focal))
result["align_rms_px"] = scene.estopmotion.last_alignment_rms
attempt("align_camera", lambda: bpy.ops.estopmotion.align_camera())

plate = bpy.data.images.new("plate", 320, 240)
for number in (1, 2):  # one original frame per key pose
    plate.filepath_raw, plate.file_format = str(folder / f"plate_{number:04d}.png"), 'PNG'
    plate.save()
attempt("setup_compositing", lambda: bpy.ops.estopmotion.setup_compositing(plate=str(folder / "plate_0001.png")))
for obj in scene.objects:
    obj.select_set(obj is rest)
scene.frame_start, scene.frame_end = 1, 3
attempt("export_glb", lambda: bpy.ops.estopmotion.export_game(filepath=str(folder / "shot.glb"), format='GLB'))
result["glb_written"] = (folder / "shot.glb").exists()

(folder / "photos").mkdir()
for i in range(4):
    (folder / "photos" / f"photo_{i}.png").write_bytes((folder / "plate_0001.png").read_bytes())
(folder / "scan.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
scan = mesh_object("Scan", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
bpy.context.view_layer.objects.active = scan
attempt("clean_mesh", lambda: bpy.ops.estopmotion.clean_mesh(target_faces=300))
attempt("import_scan", lambda: bpy.ops.estopmotion.import_scan(filepath=str(folder / "scan.obj")))
attempt("import_photos", lambda: bpy.ops.estopmotion.import_photos(directory=str(folder / "photos")))
pose = scene.estopmotion.key_poses.add()  # as in a file from a machine where the photos were imported
pose.name, pose.photo_folder, pose.photo_count = "Pose", str(folder / "photos"), 4
attempt("reconstruct", lambda: bpy.ops.estopmotion.reconstruct())
result["panel_labels"] = labels(draw_panels(extension.panels.CLASSES))

print("RESULT " + json.dumps(result))
sys.stdout.flush()
extension.unregister()
os._exit(0)  # see tests/conftest.py: bpy 4.5 can hang in its exit handlers
