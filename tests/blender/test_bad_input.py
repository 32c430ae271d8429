"""The bad-input sweep: each bad input, through the operator, gets a clear message and leaves the
scene as it was (objects, meshes, shape keys, node trees, images, the landmark list, ...)."""

import json
import pathlib
import sys

import bpy
import numpy as np
import pytest

from core.procedural import tentacle_character
from scene_helpers import (child_result, clicks_on_frame, differences, mesh_object, scene_state, select_pair,
                           shape_key_positions)

HERE = pathlib.Path(__file__).resolve().parent


def refused(call, gist):
    """Runs ``call``, which must fail with a message matching ``gist`` and change nothing."""
    bpy.context.view_layer.update()  # derived values (dimensions) as they are, before the step
    before = scene_state()
    with pytest.raises(RuntimeError, match=gist) as caught:
        call()
    after = scene_state()
    assert before == after, f"a refused step changed {differences(before, after)}"
    assert "Traceback" not in str(caught.value)
    return str(caught.value)


@pytest.fixture
def pair():
    V0, V1, F = tentacle_character(120.0, rings=16, segments=8)
    source, target = mesh_object("Rest", V0, F), mesh_object("Curled", V1, F)
    select_pair(source, target)
    return source, target, V0, V1, F


# --- crashes and hangs, each in a child process so a segfault fails the test, not the run ---------

def crash_case(case, folder):
    return child_result([sys.executable, str(HERE / "crash_cases.py"), case, str(folder)], timeout=240)


@pytest.mark.parametrize("name", ["face_past_the_end.obj", "face_past_the_end.ply", "nan.obj", "junk.ply",
                                  "truncated.glb"])
def test_a_broken_scan_file_is_refused_not_a_crash(tmp_path, name):
    result = crash_case(f"import_scan:{name}", tmp_path)
    assert result["unchanged"], result
    assert result["message"].startswith("Error: ") and name in result["message"], result["message"]


def test_a_target_face_count_the_scan_cannot_support_is_refused_at_once(tmp_path):
    result = crash_case("clean_huge_target", tmp_path)
    assert result["unchanged"] and "more than this scan of 20,480 faces supports" in result["message"], result
    assert result["seconds"] < 10.0  # refused before any remeshing (it ran for minutes and gigabytes)


# --- silently wrong ---------------------------------------------------------------------------------

def test_a_target_posed_by_a_modifier_is_read_as_posed(pair):
    source, target, V0, V1, F = pair
    bend = target.modifiers.new("Bend", 'SIMPLE_DEFORM')
    bend.deform_method, bend.angle = 'BEND', 0.6
    bpy.context.view_layer.update()
    shown = target.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    posed = np.array([v.co[:] for v in shown.vertices])
    target.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh_clear()
    assert np.abs(posed - V1).max() > 0.05  # the modifier really moves it
    assert bpy.ops.estopmotion.interpolate(steps=1) == {'FINISHED'}
    assert np.abs(shape_key_positions(source, "EStop target") - posed).max() < 1e-5


def test_a_target_whose_modifiers_change_its_faces_is_refused(pair):
    source, target, *_ = pair
    target.modifiers.new("Subdivision", 'SUBSURF')
    refused(lambda: bpy.ops.estopmotion.interpolate(steps=1), "modifiers of the target 'Curled' change its vertices")


def test_shape_keys_of_the_users_are_left_alone_whatever_their_names(pair):
    source, target, *_ = pair
    source.shape_key_add(name="Basis")
    boil = source.shape_key_add(name="EStop boil")  # the user's own, by chance named like ours
    refused(lambda: bpy.ops.estopmotion.interpolate(steps=2, boil=0.01), "your own shape key 'EStop boil'")
    assert bpy.ops.estopmotion.interpolate(steps=2) == {'FINISHED'}
    assert "EStop boil" in source.data.shape_keys.key_blocks and boil.name == "EStop boil"
    mine = source.shape_key_add(name="EStop 0.500")
    refused(lambda: bpy.ops.estopmotion.interpolate(steps=1), "your own shape key 'EStop 0.500'")
    source.shape_key_remove(mine)

    assert bpy.ops.estopmotion.interpolate(steps=3) == {'FINISHED'}
    smile = source.shape_key_add(name="Smile")
    smile.relative_key = source.data.shape_keys.key_blocks["EStop 0.500"]
    assert bpy.ops.estopmotion.interpolate(steps=3) == {'FINISHED'}  # a rerun keeps what it is relative to
    assert smile.relative_key.name == "EStop 0.500"
    refused(lambda: bpy.ops.estopmotion.interpolate(steps=2), "'Smile' is relative to 'EStop 0.500'")


@pytest.mark.parametrize("which", ["target", "source"])
def test_a_zero_scale_object_is_refused(pair, which):
    source, target, *_ = pair
    (target if which == "target" else source).scale = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    name = "Curled" if which == "target" else "Rest"
    refused(lambda: bpy.ops.estopmotion.interpolate(steps=1), f"'{name}' has zero scale")


@pytest.mark.parametrize("pairs, gist", [([(0, 0), (0, 0), (30, 30), (60, 60)], "Landmarks 1, 2 both use source vertex 0"),
                                         ([(0, 0), (10, 0), (20, 0), (60, 60)], "Landmarks 1, 2, 3 all use target vertex 0")])
def test_degenerate_landmarks_are_refused(pair, pairs, gist):
    for s, t in pairs:
        bpy.ops.estopmotion.add_landmark(source_index=s, target_index=t)
    refused(lambda: bpy.ops.estopmotion.register(), gist)


def test_the_same_triangles_in_another_order_are_the_same_mesh(pair):
    source, target, V0, V1, F = pair
    shuffled = np.random.default_rng(0).permutation(len(F))
    other = mesh_object("Exported", V1, np.roll(F[shuffled], 1, axis=1))  # faces and corners reordered
    select_pair(source, other)
    assert bpy.ops.estopmotion.interpolate(steps=1) == {'FINISHED'}


# --- raw tracebacks become messages -----------------------------------------------------------------

GOOD_ROW = "photo.png 800 0 320 0 800 240 0 0 1 1 0 0 0 1 0 0 0 1 0 0 5"


@pytest.mark.parametrize("content, gist", [
    (f"1\n{GOOD_ROW.replace('800 0 320', '800 zero 320')}\n", "line 2 holds something other than numbers"),
    (f"1.5\n{GOOD_ROW}\n", "does not start with the number of cameras"),
    (bytes(range(256)) * 4, "not a text file|does not start with the number"),
    (f"1\n{GOOD_ROW.replace('0 0 5', '0 0 nan')}\n", "NaN or infinite"),
    (f"1\n{GOOD_ROW.replace('0 0 5', 'inf 0 5')}\n", "NaN or infinite"),
    (f"1\n{GOOD_ROW.replace('1 0 0 0 1 0 0 0 1', '0 0 0 0 0 0 0 0 0')}\n", "its R is not a rotation"),
])
def test_a_bad_calibration_is_refused_where_it_enters(tmp_path, content, gist):
    path = tmp_path / "bad_par.txt"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    refused(lambda: bpy.ops.estopmotion.add_cameras(filepath=str(path)), gist)


def test_clean_mesh_on_a_triangle_soup_says_what_it_is():
    rng = np.random.default_rng(1)
    soup = rng.normal(size=(300, 1, 3)) + 0.01 * rng.normal(size=(300, 3, 3))
    obj = mesh_object("Soup", soup.reshape(-1, 3), np.arange(900).reshape(-1, 3))
    bpy.context.view_layer.objects.active = obj
    refused(lambda: bpy.ops.estopmotion.clean_mesh(target_faces=1000), "falls apart into 300 pieces")


def test_align_camera_after_the_mesh_lost_vertices_or_was_deleted(pair):
    source, target, V0, *_ = pair
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.context.view_layer.objects.active = source
    for i in range(len(V0) - 10, len(V0)):
        bpy.ops.estopmotion.add_image_point(u=100.0 + i % 7, v=50.0 + i % 5, vertex=i)
    mesh = bpy.data.meshes.new("Smaller")
    mesh.from_pydata(V0[:100].tolist(), [], [])
    source.data = mesh
    refused(lambda: bpy.ops.estopmotion.align_camera(), r"Image point\(s\) 1, 2, 3, 4, 5, 6 and 4 more pair with vertices")
    bpy.data.objects.remove(source)
    refused(lambda: bpy.ops.estopmotion.align_camera(), "The mesh of the 10 image points was deleted")


@pytest.mark.parametrize("index, gist", [(2e12, "landmark 2"), (1.7, "landmark 2"), (-7, "landmark 2"),
                                         ("seven", "landmark 2")])
def test_load_landmarks_checks_the_whole_file_before_it_replaces_the_list(pair, tmp_path, index, gist):
    for i in range(7):
        bpy.ops.estopmotion.add_landmark(source_index=i * 10, target_index=i * 10)
    data = {"format": "estopmotion-landmarks", "version": 1,
            "pairs": [{"source_index": 1, "target_index": 1}, {"source_index": index, "target_index": 3}]}
    (tmp_path / "marks.json").write_text(json.dumps(data))
    refused(lambda: bpy.ops.estopmotion.load_landmarks(filepath=str(tmp_path / "marks.json")), gist)
    assert len(bpy.context.scene.estopmotion.landmarks) == 7


# --- half-applied, or data lost ---------------------------------------------------------------------

def test_a_frame_that_fails_to_load_leaves_no_image_behind(tmp_path):
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    (tmp_path / "frame.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    refused(lambda: bpy.ops.estopmotion.load_frame(filepath=str(tmp_path / "frame.png")), "frame.png")


# --- messages that mislead --------------------------------------------------------------------------

def write_png(path, array):
    image = bpy.data.images.new("temporary", array.shape[1], array.shape[0])
    rgba = np.concatenate([array[::-1] / 255.0, np.ones(array.shape[:2] + (1,))], axis=2)
    image.pixels.foreach_set(rgba.astype(np.float32).ravel())
    image.filepath_raw, image.file_format = str(path), 'PNG'
    image.save()
    bpy.data.images.remove(image)


def test_a_truncated_photo_is_named_at_import(tmp_path):
    rng = np.random.default_rng(0)
    for i in range(4):
        write_png(tmp_path / f"photo_{i}.png", rng.integers(0, 255, (48, 64, 3)))
    data = (tmp_path / "photo_2.png").read_bytes()
    (tmp_path / "photo_2.png").write_bytes(data[:len(data) // 2])
    refused(lambda: bpy.ops.estopmotion.import_photos(directory=str(tmp_path)), r"Damaged or cut-off image files: photo_2.png")


def test_three_landmarks_get_their_own_message_and_the_plane_waits_for_four(pair):
    state = bpy.context.scene.estopmotion
    for i in (0, 40, 80):
        bpy.ops.estopmotion.add_landmark(source_index=i, target_index=i)
    assert "3 landmark pairs, the fewest that work" in state.landmark_warnings
    assert "plane" not in state.landmark_warnings


def test_align_camera_warns_about_pairs_that_disagree_and_refuses_impossible_input(pair):
    source, target, V0, *_ = pair
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location, camera.rotation_euler = (0.0, -8.0, 0.5), (1.5, 0.0, 0.0)
    bpy.context.view_layer.objects.active = source
    clicks = clicks_on_frame(source, 12, seed=3)
    clicks[0], clicks[1] = clicks[1][:2] + clicks[0][2:], clicks[0][:2] + clicks[1][2:]  # two vertices swapped
    for u, v, i in clicks:
        bpy.ops.estopmotion.add_image_point(u=u, v=v, vertex=i)
    focal = camera.data.lens / camera.data.sensor_width * 640
    assert bpy.ops.estopmotion.align_camera(focal_px=focal) == {'FINISHED'}
    warning = scene.estopmotion.last_alignment_warning
    assert "px RMS: some pairs do not match. Worst:" in warning
    worst = [int(part.split()[0]) for part in warning.split("Worst: ")[1].split(";")[0].split(", ")]
    assert set(worst[:2]) == {1, 2}
    refused(lambda: bpy.ops.estopmotion.align_camera(focal_px=1e9), "is no real lens")
    for point in scene.estopmotion.image_points:
        point.u, point.v = point.u * 1e6, point.v * 1e6
    refused(lambda: bpy.ops.estopmotion.align_camera(), "lie outside the 640x480 frame")


def test_a_sequence_frame_of_another_size_is_refused(tmp_path):
    for i, size in ((1, (48, 64)), (2, (48, 64)), (3, (30, 40))):
        write_png(tmp_path / f"frame_{i:04d}.png", np.zeros(size + (3,)))
    refused(lambda: bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "frame_0001.png")),
            "Frame frame_0003.png is 40x30, the sequence's first frame 64x48")
