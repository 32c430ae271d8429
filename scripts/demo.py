"""The main job, headless, on the built-in character (``make demo``).

Builds the procedural plasticine blob in two key poses (its tentacle curls by
200 degrees), runs ``bpy.ops.estopmotion.interpolate`` exactly as a pipeline
script would, and writes ``demo.blend`` (the in-betweens as stepped shape keys)
and ``demo.png`` (a contact sheet of every pose, rendered with Workbench).

    python scripts/demo.py --output out          # with the bpy module
    blender -b -P scripts/demo.py -- --output out
"""

import argparse
import os
import pathlib
import sys

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from dev_extension import ROOT, load_from_source  # noqa: E402

TILE = (320, 240)
COLUMNS = 4
CLAY = (0.80, 0.42, 0.28, 1.0)


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "out"), help="folder for demo.blend and demo.png")
    parser.add_argument("--steps", type=int, default=9, help="number of in-betweens")
    parser.add_argument("--curl", type=float, default=200.0, help="tentacle curl of the second pose, degrees")
    return parser.parse_args(argv)


def add_mesh(name, V, F, material):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(V.tolist(), [], F.tolist())
    mesh.shade_smooth()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def look_at(camera, target, direction, distance):
    camera.location = Vector(target) + Vector(direction).normalized() * distance
    camera.rotation_euler = (Vector(target) - camera.location).to_track_quat('-Z', 'Y').to_euler()


def pose_bounds(obj):
    """Bounding box (world space) over every shape key of ``obj``: the frame holds all poses."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    M = np.array(obj.matrix_world)
    for block in obj.data.shape_keys.key_blocks:
        co = np.empty(len(block.points) * 3, dtype=np.float32)
        block.points.foreach_get("co", co)
        V = co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]
        lo, hi = np.minimum(lo, V.min(axis=0)), np.maximum(hi, V.max(axis=0))
    return lo, hi


def contact_sheet(paths, columns, out_path):
    tiles = []
    for path in paths:
        image = bpy.data.images.load(str(path))
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        tiles.append(pixels.reshape(image.size[1], image.size[0], 4))
        bpy.data.images.remove(image)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.empty((rows * h, columns * w, 4), dtype=np.float32)
    sheet[:] = tiles[0][0, 0]  # empty cells in the background colour
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        # Blender's pixel rows run bottom-up: the first pose goes top-left.
        y = (rows - 1 - r) * h
        sheet[y:y + h, c * w:(c + 1) * w] = tile
    image = bpy.data.images.new("contact sheet", columns * w, rows * h, alpha=True)
    image.pixels.foreach_set(sheet.ravel())
    image.filepath_raw = str(out_path)
    image.file_format = 'PNG'
    image.save()


def main():
    args = arguments()
    out = pathlib.Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    load_from_source()
    from estopmotion.core.procedural import tentacle_character

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    clay = bpy.data.materials.new("Plasticine")
    clay.diffuse_color = CLAY
    rest, curled, faces = tentacle_character(args.curl)
    source = add_mesh("Blob", rest, faces, clay)
    target = add_mesh("Blob curled", curled, faces, clay)
    target.location = (0.0, -3.5, 0.0)  # beside the source; the operator works in the source's space

    scene.frame_start = scene.frame_end = 1  # the operator extends the range to fit its poses
    # Exactly what a pipeline script does: select, make the source active, run.
    target.select_set(True)
    source.select_set(True)
    bpy.context.view_layer.objects.active = source
    result = bpy.ops.estopmotion.interpolate(steps=args.steps, frame_start=1, frame_step=1)
    if result != {'FINISHED'}:
        sys.exit(f"interpolation failed: {result}")
    state = scene.estopmotion
    print(f"in-betweens: {args.steps}, mean area distortion {100 * state.last_area_distortion:.4f} %, "
          f"volume {100 * state.last_volume_distortion:.4f} %")

    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.data.type = 'ORTHO'
    lo, hi = pose_bounds(source)
    aspect = TILE[0] / TILE[1]
    camera.data.ortho_scale = 1.15 * max(hi[0] - lo[0], (hi[1] - lo[1]) * aspect)
    look_at(camera, (lo + hi) / 2, (0.0, -0.35, 1.0), 12.0)
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.display.shading.light = 'STUDIO'
    scene.display.shading.color_type = 'MATERIAL'
    scene.display.shading.show_cavity = True
    scene.render.resolution_x, scene.render.resolution_y = TILE
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'PNG'
    scene.render.film_transparent = False
    scene.world = scene.world or bpy.data.worlds.new("World")

    target.hide_render = True
    frames_dir = out / "frames"
    frames_dir.mkdir(exist_ok=True)
    paths = []
    for frame in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(frame)
        scene.render.filepath = str(frames_dir / f"pose_{frame:03d}.png")
        bpy.ops.render.render(write_still=True)
        paths.append(frames_dir / f"pose_{frame:03d}.png")
    target.hide_render = False
    scene.frame_set(scene.frame_start)
    contact_sheet(paths, COLUMNS, out / "demo.png")
    bpy.ops.wm.save_as_mainfile(filepath=str(out / "demo.blend"))
    print(f"wrote {out / 'demo.blend'} and {out / 'demo.png'} ({len(paths)} poses)")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers (see tests/conftest.py)
