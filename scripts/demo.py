"""The product's main job end to end, headless, through its operators (``make demo``).

A procedural clay figure (a little dark paint round the eyes and on the boots) in three key poses
(it raises its right arm, then waves it lower while turning its head):

1. each pose is photographed on a turntable in a virtual booth (Cycles), and one original frame
   of each pose is shot by a fixed film camera on a little set, with a clean plate;
2. each pose is reconstructed from its photos (Turntable mode) and cleaned;
3. landmarks are picked as an artist would (vertex pairs at the head, hands, feet and so on), the
   first pose is registered onto the others and the shot's in-betweens are made, on twos;
4. the scene camera is aligned to the first original frame from clicked point pairs, and the
   renders are composited over the original frames (the clean plate under the in-betweens);
5. the shot is rendered.

Writes ``demo.blend``, ``shot/####.png`` and ``demo.png`` (the original key frames above the
composited shot) and prints each step's figure and time.

    python scripts/demo.py --output out [--quick]     # with the bpy module
    blender -b -P scripts/demo.py -- --output out
"""

import argparse
import json
import os
import pathlib
import shutil
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from dev_extension import ROOT, load_from_source  # noqa: E402

POSES = ({}, {"arm": 100.0}, {"arm": 55.0, "head": 35.0})  # rest; the arm up; waving lower, the head turned
FULL = dict(width=640, height=480, per_ring=12, samples=4, stereo=True, voxels=160, steps=3, faces=8000)
QUICK = dict(width=320, height=240, per_ring=6, samples=4, stereo=False, voxels=96, steps=2, faces=3000)


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "out"), help="folder for demo.blend, shot/ and demo.png")
    parser.add_argument("--quick", action="store_true",
                        help="fewer, smaller photos, a coarser hull and no stereo (for the tests)")
    return parser.parse_args(argv)


class Steps:
    """Prints each step as it starts and its figures and time as it ends; keeps them for the summary."""

    def __init__(self):
        self.rows, self.start = [], time.perf_counter()

    def run(self, name, fn):
        print(f"[{time.perf_counter() - self.start:6.1f} s] {name} ...", flush=True)
        began = time.perf_counter()
        figures = fn()
        seconds = time.perf_counter() - began
        self.rows.append((name, figures, seconds))
        print(f"[{time.perf_counter() - self.start:6.1f} s] {name}: {figures} ({seconds:.1f} s)", flush=True)
        return figures


def operator(call, **kwargs):
    result = call(**kwargs)
    if result != {'FINISHED'}:
        sys.exit(f"{call.idname()} did not finish: {result}")


# --- the set and its photographs -----------------------------------------------------------------

def film_camera(width, height):
    """The animator's fixed camera on the set: front left, a little above the figure."""
    from core.turntable import look_at_camera

    return look_at_camera((-2.2, -4.6, 1.55), (0.0, 0.0, 0.85), 1.6 * width, width, height)


def film_frames(folder, poses, F, colours, width, height, samples):
    """One original frame per key pose and a clean plate (the set without the figure), Cycles."""
    from booth_scene import _look_at, _material, _mesh_object, _place_camera

    folder.mkdir(parents=True, exist_ok=True)
    scene = bpy.data.scenes.new("EStop film set")
    scene.render.engine, scene.cycles.device = 'CYCLES', 'CPU'
    scene.cycles.samples, scene.cycles.use_denoising, scene.cycles.max_bounces = samples, True, 3
    scene.cycles.denoising_prefilter = 'FAST'  # as the booth photos
    scene.cycles.denoising_quality, scene.cycles.denoising_input_passes = 'FAST', 'RGB'
    scene.view_settings.view_transform = 'Standard'
    scene.render.image_settings.file_format = 'PNG'
    scene.world = bpy.data.worlds.new("Set")
    if bpy.app.version < (5, 0, 0):
        scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.35, 0.38, 0.42, 1.0)
    table = _mesh_object(scene, "Table", [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)], [(0, 1, 2, 3)],
                         _material("Table", rgb=(0.45, 0.32, 0.2)))
    wall = _mesh_object(scene, "Wall", [(-6, 3, 0), (6, 3, 0), (6, 3, 6), (-6, 3, 6)], [(0, 1, 2, 3)],
                        _material("Wall", rgb=(0.55, 0.6, 0.65)))
    key = bpy.data.objects.new("Key", bpy.data.lights.new("Key", 'AREA'))
    key.data.energy, key.data.size = 400.0, 2.0
    key.matrix_world = Matrix.Translation((-3.0, -3.0, 4.0)) @ _look_at(np.array([3.0, 3.0, -3.2]))
    scene.collection.objects.link(key)
    camera = bpy.data.objects.new("Film camera", bpy.data.cameras.new("Film camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    _place_camera(scene, camera, film_camera(width, height))
    figure = None
    paths = []
    for index, V in enumerate([*poses, None]):
        if figure is not None:
            bpy.data.objects.remove(figure)
            figure = None
        if V is not None:
            figure = _mesh_object(scene, "Figure", V, F, _material("Clay", attribute="Col"))
            figure.data.shade_smooth()
            colour = figure.data.color_attributes.new("Col", 'FLOAT_COLOR', 'POINT')
            colour.data.foreach_set("color", np.c_[colours, np.ones(len(colours))].astype(np.float32).ravel())
        name = f"frame_{index + 1:04d}.png" if V is not None else "clean_plate.png"
        scene.render.filepath = str(folder / name)
        bpy.ops.render.render(write_still=True, scene=scene.name)
        paths.append(folder / name)
    for obj in (table, wall, key, camera):
        bpy.data.objects.remove(obj)
    bpy.data.scenes.remove(scene)
    return paths[:-1], paths[-1]


# --- figures of the result -----------------------------------------------------------------------

def into_truth(obj, pose_name, true_cameras, V_true, F_true):
    """The reconstructed mesh in the true figure's frame, its faces and the similarity that took it
    there (bench_recon.similarity_to_truth, from its cameras in Blender onto the true cameras)."""
    from estopmotion.estopmotion_addon import mesh_bridge

    from bench_recon import similarity_to_truth

    collection = bpy.data.collections[f"EStop Cameras {pose_name}"]
    truth = {os.path.splitext(os.path.basename(c["path"]))[0]: c for c in true_cameras}
    solved, known = [], []
    for camera in collection.objects:
        stem = camera.name[len(pose_name) + 1:]
        if stem in truth:
            solved.append(np.array(camera.matrix_world.translation))
            known.append(-truth[stem]["R"].T @ truth[stem]["t"])
    F = mesh_bridge.triangle_array(obj)
    X, similarity = similarity_to_truth(np.array(solved), np.array(known), mesh_bridge.vertex_array(obj), F,
                                        V_true, F_true)
    return X, F, similarity


def to_scan_frame(points, similarity):
    """Points of the true frame in the reconstruction's frame (the inverse of ``into_truth``)."""
    s, R, t = similarity
    return (points - t) @ R.T / s


def contact_sheet(top, bottom, columns, out_path):
    """The original key frames in the top row, the composited shot below, ``columns`` per row."""
    tiles = []
    for path in [*top, *([None] * (columns - len(top))), *bottom]:
        if path is None:
            tiles.append(None)
            continue
        image = bpy.data.images.load(str(path))
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        tiles.append(pixels.reshape(image.size[1], image.size[0], 4))
        bpy.data.images.remove(image)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.ones((rows * h, columns * w, 4), dtype=np.float32)
    for i, tile in enumerate(tiles):
        if tile is not None:
            r, c = divmod(i, columns)
            y = (rows - 1 - r) * h  # Blender's pixel rows run bottom-up: the first row goes on top
            sheet[y:y + h, c * w:(c + 1) * w] = tile
    image = bpy.data.images.new("contact sheet", columns * w, rows * h, alpha=True)
    image.pixels.foreach_set(sheet.ravel())
    image.filepath_raw, image.file_format = str(out_path), 'PNG'
    image.save()
    bpy.data.images.remove(image)


# --- the job ---------------------------------------------------------------------------------------

def main():


    args = arguments()
    settings = QUICK if args.quick else FULL
    out = pathlib.Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    load_from_source()
    from booth_scene import booth_photos

    from estopmotion.estopmotion_addon.mesh_bridge import shape_key_array, triangle_array, vertex_array

    from bench_recon import score_figure
    from core.landmarks import LandmarkPair, farthest_points, save_landmarks
    from core.meshcheck import bounding_box_diagonal
    from core.metrics import distortion_report, still_part_drift
    from core.procedural import figure_poses

    steps = Steps()
    width, height, per_ring = settings["width"], settings["height"], settings["per_ring"]
    rings = ((15.0, per_ring), (40.0, per_ring))
    poses, F_true, colours = figure_poses("biped", "dark_paint", 0, POSES)
    names = [f"Pose {chr(ord('A') + k)}" for k in range(len(poses))]
    diagonal = bounding_box_diagonal(poses[0])

    def photograph():
        cameras = []
        for name, V in zip(names, poses):
            # the denoiser's fast prefilter and quality: most of a photo's time was denoising, and the scans'
            # Chamfer moved by 1 % of itself (0.182/0.176/0.169 %, against 0.180/0.175/0.168 % at its best)
            shot = booth_photos(V, F_true, colours, width, height, rings, samples=settings["samples"], prefilter='FAST',
                                masks=False, denoise='FAST')
            folder = out / "photos" / name.replace(" ", "_")
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            for camera in shot:
                shutil.copy2(camera["path"], folder / os.path.basename(camera["path"]))
            cameras.append([dict(c, path=str(folder / os.path.basename(c["path"]))) for c in shot])
        frames, clean = film_frames(out / "frames", poses, F_true, colours, width, height, settings["samples"])
        return cameras, frames, clean

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    state = scene.estopmotion
    true_cameras, frames, clean_plate = photograph_step(steps, photograph, len(poses), per_ring, width, height)

    state.stereo, state.hull_resolution = settings["stereo"], settings["voxels"]
    scans, similarities = [], []
    for name, cameras, V_true in zip(names, true_cameras, poses):
        def reconstruct_pose(name=name, cameras=cameras, V_true=V_true):
            # the later poses were shot in the first one's booth: its cameras serve them, in its frame
            operator(bpy.ops.estopmotion.import_photos, directory=os.path.dirname(cameras[0]["path"]), name=name,
                     capture_mode='TURNTABLE', photos_per_turn=per_ring, booth_pose="" if name == names[0] else names[0])
            operator(bpy.ops.estopmotion.reconstruct, key_pose=name)
            obj = state.key_poses[name].object
            for other in scene.objects:
                other.select_set(False)
            bpy.context.view_layer.objects.active = obj
            operator(bpy.ops.estopmotion.clean_mesh, target_faces=settings["faces"])
            X, F, similarity = into_truth(obj, name, cameras, V_true, F_true)
            chamfer, f_score, _ = score_figure(X, F, V_true, F_true)
            scans.append(obj)
            similarities.append(similarity)
            return {"chamfer_pct": round(float(chamfer), 3), "f_score": round(float(f_score), 3), "faces": len(F)}
        booth = "" if name == names[0] else f", {names[0]}'s booth cameras"
        steps.run(f"2. reconstruct {name} (Turntable{booth}{', stereo' if settings['stereo'] else ''}) and clean",
                  reconstruct_pose)

    landmarks = farthest_points(poses[0], 16, start=np.argmax(poses[0][:, 2]))  # from the top of the head
    base = scans[0]

    def nearest(obj, points):
        V = vertex_array(obj)
        return [int(np.argmin(np.linalg.norm(V - p, axis=1))) for p in points]

    def pick_landmarks():
        source = nearest(base, to_scan_frame(poses[0][landmarks], similarities[0]))
        for k in range(1, len(poses)):
            target = nearest(scans[k], to_scan_frame(poses[k][landmarks], similarities[k]))
            path = out / f"landmarks_{names[k].replace(' ', '_')}.json"
            save_landmarks(str(path), [LandmarkPair(s, t) for s, t in zip(source, target)], names[0], names[k])
            state.key_poses[names[k]].landmarks_file = str(path)
        return {"pairs_per_pose": len(landmarks)}

    steps.run("3a. landmarks: 16 vertex pairs per key pose (head, hands, feet, ears, ...)", pick_landmarks)

    def make_shot():
        import igl

        for obj in scans[1:]:
            obj.hide_render = True  # only the first key pose carries the shot
        scene.frame_start = scene.frame_end = 1  # Make Shot extends the range to its frames
        operator(bpy.ops.estopmotion.register_chain, steps=settings["steps"], frame_start=1, frame_step=2)
        errors, distortions, drift = [], [], None
        keys = [b.name for b in base.data.shape_keys.key_blocks]
        for k in range(1, len(poses)):  # the registered pose against the true pose, in the truth's frame
            s, R, t = similarities[0]
            X = s * shape_key_array(base, f"EStop {k:.3f}") @ R + t
            d = np.sqrt(igl.point_mesh_squared_distance(X, poses[k], F_true)[0])
            errors.append(float(100 * np.sqrt(np.mean(d ** 2)) / diagonal))
        F = triangle_array(base)
        V0 = shape_key_array(base, "Basis")
        for k in range(len(poses) - 1):
            start = V0 if k == 0 else shape_key_array(base, f"EStop {k:.3f}")
            end = shape_key_array(base, f"EStop {k + 1:.3f}")
            ts = np.arange(1, settings["steps"] + 1) / (settings["steps"] + 1)
            frames = [shape_key_array(base, f"EStop {k + t:.3f}") for t in ts]
            report = distortion_report(frames, ts, start, end, F)
            distortions.append((report.area_stats["mean_abs"],
                                report.volume_stats["mean_abs"] if report.volume is not None else 0.0,
                                report.edge_stats["mean_abs"]))
            if k == 0:  # the arm goes up: the rest of the figure stays (as still as the scans agree)
                drift = [still_part_drift(frames, ts, start, end, still) for still in (0.001, 0.005)]
        return {"registration_rms_pct": [round(e, 3) for e in errors],
                # the total area is held to the key poses' blend by the interpolator: the edges show local stretch
                "area_pct": round(100 * max(d[0] for d in distortions), 4),
                "volume_pct": round(100 * max(d[1] for d in distortions), 4),
                "edge_length_pct": round(100 * max(d[2] for d in distortions), 3),
                "drift_pct_of_vertices_moving_under_0.1_and_0.5_pct": [None if d is None else round(100 * d, 4)
                                                                         for d in drift],
                "shape_keys": len(keys), "frames": [scene.frame_start, scene.frame_end]}

    steps.run(f"3b. register {names[0]} onto the others, {settings['steps']} in-betweens on twos", make_shot)

    def align_and_composite():
        camera = bpy.data.objects.new("Shot camera", bpy.data.cameras.new("Shot camera"))
        scene.collection.objects.link(camera)
        scene.camera = camera
        operator(bpy.ops.estopmotion.load_frame, filepath=str(frames[0]))
        film = film_camera(width, height)
        clicked = landmarks[:10]
        from core.camera import project
        pixels = project(film["K"], film["R"], film["t"], poses[0][clicked])
        pixels += np.random.default_rng(1).normal(scale=0.5, size=pixels.shape)  # clicks are a little off
        bpy.context.view_layer.objects.active = base
        for (u, v), vertex in zip(pixels, nearest(base, to_scan_frame(poses[0][clicked], similarities[0]))):
            operator(bpy.ops.estopmotion.add_image_point, u=float(u), v=float(v), vertex=vertex)
        operator(bpy.ops.estopmotion.align_camera)
        sun = bpy.data.objects.new("Key light", bpy.data.lights.new("Key light", 'SUN'))
        sun.data.energy = 3.0
        sun.data.angle = np.radians(20.0)  # soft, as the set's key (a 2 m area light 5.8 m away) casts them
        sun.rotation_euler = (0.8, 0.0, -0.7)
        scene.collection.objects.link(sun)
        for other in scene.objects:
            other.select_set(other is base)
        operator(bpy.ops.estopmotion.setup_compositing, plate=str(frames[0]), inbetweens='CLEAN',
                 clean_plate=str(clean_plate), shadow_catcher=True)
        return {"reprojection_px": round(state.last_alignment_rms, 2), "points": len(clicked),
                "warning": state.last_alignment_warning or None}

    steps.run("4. align the camera to the first original frame (10 clicks) and composite", align_and_composite)

    def render_shot():
        scene.render.engine, scene.cycles.device = 'CYCLES', 'CPU'
        scene.cycles.samples, scene.cycles.use_denoising = settings["samples"], True
        scene.cycles.denoising_prefilter = 'FAST'
        scene.render.use_persistent_data = True  # the set's BVH and the plate kept from drawing to drawing
        scene.render.image_settings.file_format = 'PNG'
        shot = out / "shot"
        shutil.rmtree(shot, ignore_errors=True)
        shot.mkdir()
        drawings = 0
        for frame in range(scene.frame_start, scene.frame_end + 1):
            path = shot / f"{frame:04d}.png"
            if (frame - scene.frame_start) % 2:  # on twos: the second frame holds the same drawing
                shutil.copy2(shot / f"{frame - 1:04d}.png", path)
                continue
            scene.frame_set(frame)
            scene.render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            drawings += 1
        return {"frames": len(list(shot.glob("*.png"))), "drawings": drawings}

    steps.run("5. render the shot", render_shot)
    shot_frames = sorted((out / "shot").glob("*.png"))
    contact_sheet(frames, shot_frames[::2], 5, out / "demo.png")  # on twos: one tile per drawing
    bpy.ops.wm.save_as_mainfile(filepath=str(out / "demo.blend"))
    summary = {name: figures for name, figures, _ in steps.rows}
    summary["seconds"] = {name: round(seconds, 1) for name, _, seconds in steps.rows}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(f"\nwrote {out / 'demo.blend'}, {len(shot_frames)} frames in {out / 'shot'}, {out / 'demo.png'}; "
          f"{time.perf_counter() - steps.start:.0f} s in all")


def photograph_step(steps, photograph, count, per_ring, width, height):
    result = {}

    def run():
        result["value"] = photograph()
        return {"photos": count * 2 * per_ring, "size": f"{width}x{height}"}

    steps.run(f"1. photographs: {count} key poses x {2 * per_ring} on the turntable, the film frames", run)
    return result["value"]


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers (see tests/conftest.py)
