"""Run in a fresh Python (see test_bad_input): inputs that crashed or hung Blender, through the
operator. Prints one JSON line: the message, whether the scene is unchanged, the time taken."""

import json
import os
import pathlib
import struct
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parents[1]), str(HERE.parents[1] / "scripts")]

import bpy  # noqa: E402
from dev_extension import load_from_source  # noqa: E402

extension = load_from_source()
from scene_helpers import scene_state  # noqa: E402

case, folder = sys.argv[1], pathlib.Path(sys.argv[2])
TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
PLY = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
       "3 0 1 2\n3 0 1 9\n")
FILES = {
    "face_past_the_end.obj": TETRA + "f 1 2 9\n",
    "face_past_the_end.ply": PLY,
    "nan.obj": TETRA.replace("v 1 0 0", "v nan 0 0"),
    "junk.ply": bytes(range(256)) * 16,
    "truncated.glb": b"glTF" + struct.pack("<II", 2, 4000) + b"\0" * 40,
}

bpy.ops.wm.read_homefile(use_empty=True)
if case.startswith("import_scan:"):
    name = case.split(":", 1)[1]
    content = FILES[name]
    (folder / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    run = lambda: bpy.ops.estopmotion.import_scan(filepath=str(folder / name))
elif case == "clean_huge_target":
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=6)  # 20,480 faces
    run = lambda: bpy.ops.estopmotion.clean_mesh(target_faces=10_000_000)
else:
    sys.exit(f"unknown case {case}")

before = scene_state()
start = time.perf_counter()
try:
    run()
    message = "FINISHED"
except RuntimeError as error:
    message = str(error).strip()
seconds = time.perf_counter() - start
print("RESULT " + json.dumps({"message": message, "unchanged": scene_state() == before, "seconds": seconds}))
sys.stdout.flush()
extension.unregister()
os._exit(0)  # see tests/conftest.py: bpy 4.5 can hang in its exit handlers
