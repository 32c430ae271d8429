"""Headless shot for pipelines: key-pose meshes in, one .blend with the whole shot out.

    blender -b -P scripts/shot.py -- shot.json
    python scripts/shot.py shot.json            # with the bpy module

The shot file (paths relative to it):

    {
      "key_poses": [
        {"mesh": "pose_a.obj"},
        {"mesh": "pose_b.ply", "landmarks": "a_to_b.json"},
        {"mesh": "pose_c.obj", "landmarks": "a_to_c.json"}
      ],
      "in_betweens": 5,
      "frame_step": 2,
      "output": "shot.blend"
    }

Meshes: OBJ, PLY, OFF or STL. Landmarks: files saved by the Registration panel
(pairs from the first key pose to this one); without them the pose is aligned
without landmarks, which only works for similar poses. The first key pose
carries the shot: it is registered onto every other one, and the poses and
in-betweens are keyed on it in order (stepped, ``frame_step`` frames each).
Uses the installed E-StopMotion extension, or this source tree when run from it.
"""

import json
import os
import pathlib
import sys

import bpy


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    if len(argv) != 1:
        sys.exit(__doc__)
    return pathlib.Path(argv[0]).resolve()


def ensure_extension():
    if hasattr(bpy.types, "ESTOPMOTION_OT_register_chain"):
        return
    import addon_utils

    for module in addon_utils.modules():
        if module.__name__.endswith(".estopmotion"):
            addon_utils.enable(module.__name__, default_set=True)
            return
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from dev_extension import load_from_source

    load_from_source()


def load_mesh(path):
    import igl

    V, F = igl.read_triangle_mesh(str(path))
    if len(V) == 0:
        sys.exit(f"{path}: no vertices read (is it an OBJ, PLY, OFF or STL mesh?)")
    mesh = bpy.data.meshes.new(path.stem)
    mesh.from_pydata(V.tolist(), [], F.tolist())
    obj = bpy.data.objects.new(path.stem, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def main():
    shot_file = arguments()
    shot = json.loads(shot_file.read_text())
    folder = shot_file.parent
    ensure_extension()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    for pose in shot["key_poses"]:
        obj = load_mesh(folder / pose["mesh"])
        landmarks = str(folder / pose["landmarks"]) if pose.get("landmarks") else ""
        bpy.ops.estopmotion.add_key_pose(object=obj.name, landmarks_file=landmarks)
    result = bpy.ops.estopmotion.register_chain(steps=int(shot.get("in_betweens", 5)),
                                                frame_step=int(shot.get("frame_step", 1)))
    if result != {'FINISHED'}:
        sys.exit(f"the shot failed: {result}")
    for pose in scene.estopmotion.key_poses[1:]:
        pose.object.hide_set(True)
        pose.object.hide_render = True
    output = folder / shot.get("output", "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=str(output))
    print(f"wrote {output}: frames {scene.frame_start}-{scene.frame_end}")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers (see tests/conftest.py)
