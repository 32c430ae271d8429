"""The key-pose photo operators: importing photos, previewing silhouettes, reconstructing, cleaning."""

import pathlib

import bpy
import igl
import numpy as np
import pytest

from core.cleanup import mesh_report
from core.procedural import clay_character
from scene_helpers import mesh_object
from shared_data import require_shared


def write_png(path, array):
    import pycolmap
    pycolmap.Bitmap.from_array(np.ascontiguousarray(array, dtype=np.uint8)).write(str(path))


def key_pose_names():
    return [p.name for p in bpy.context.scene.estopmotion.key_poses]


def test_bad_photo_folders_say_what_is_wrong_and_add_nothing(tmp_path):
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path / "nowhere"))
    with pytest.raises(RuntimeError, match="holds no photos"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path))
    write_png(tmp_path / "a.png", np.zeros((30, 40, 3)))
    with pytest.raises(RuntimeError, match="1 photo of this key pose: a reconstruction needs at least 3"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path))
    write_png(tmp_path / "b.png", np.zeros((30, 40, 3)))
    write_png(tmp_path / "c.png", np.zeros((31, 40, 3)))
    with pytest.raises(RuntimeError, match=r"another size than 40x30: c.png"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path))
    write_png(tmp_path / "c.png", np.zeros((30, 40, 3)))
    (tmp_path / "d.jpg").write_text("not a photo")
    with pytest.raises(RuntimeError, match="Not readable as images: d.jpg"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path))
    (tmp_path / "d.jpg").unlink()
    with pytest.raises(RuntimeError, match="needs a calibration file"):
        bpy.ops.estopmotion.import_photos(directory=str(tmp_path), capture_mode='CALIBRATED')
    assert key_pose_names() == []
    assert bpy.ops.estopmotion.import_photos(directory=str(tmp_path), name="Pose A") == {'FINISHED'}
    assert bpy.ops.estopmotion.import_photos(directory=str(tmp_path)) == {'FINISHED'}  # the same folder again
    assert key_pose_names() == ["Pose A"] and bpy.context.scene.estopmotion.key_poses[0].photo_count == 3


def test_a_pose_from_the_same_booth_needs_that_pose_reconstructed_first(tmp_path):
    for pose in ("a", "b"):
        (tmp_path / pose).mkdir()
        for i in range(3):
            write_png(tmp_path / pose / f"{i}.png", np.zeros((30, 40, 3)))
    bpy.ops.estopmotion.import_photos(directory=str(tmp_path / "a"), name="Pose A", capture_mode='TURNTABLE')
    bpy.ops.estopmotion.import_photos(directory=str(tmp_path / "b"), name="Pose B", capture_mode='TURNTABLE',
                                      booth_pose="Pose A")
    objects = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="Key pose 'Pose A' has no cameras yet: reconstruct it first"):
        bpy.ops.estopmotion.reconstruct(key_pose="Pose B")
    bpy.context.scene.estopmotion.key_poses["Pose B"].booth_pose = "Pose B"
    with pytest.raises(RuntimeError, match="names itself"):
        bpy.ops.estopmotion.reconstruct(key_pose="Pose B")
    assert len(bpy.data.objects) == objects and "EStop Cameras Pose B" not in bpy.data.collections


def test_photos_to_a_clean_coloured_key_pose(clay_photos, tmp_path):
    V, F, cameras, folder, calibration = clay_photos
    # every other photo (9, 80 degrees apart on alternate rings): the operators' path is what this
    # checks, and half the photos reconstruct in half the time (the calibration's others are not used)
    cameras = cameras[::2]
    for camera in cameras:
        (tmp_path / pathlib.Path(camera["path"]).name).symlink_to(camera["path"])
    state = bpy.context.scene.estopmotion
    bpy.ops.estopmotion.import_photos(directory=str(tmp_path), name="Jump", capture_mode='CALIBRATED',
                                      calibration_file=str(calibration))
    bpy.ops.estopmotion.preview_silhouette(photo=3)
    preview = bpy.data.images["EStop silhouette"]
    assert tuple(preview.size) == (1024, 768)
    state.stereo = False  # the hull alone: the stereo step is measured by test_reconstruction
    assert bpy.ops.estopmotion.reconstruct() == {'FINISHED'}
    obj = state.key_poses["Jump"].object
    assert obj is not None and obj.name in bpy.context.scene.objects
    scan_faces = len(obj.data.polygons)
    assert obj.data.color_attributes.get("EStop photo colours") is not None
    assert obj.data.materials[0].name == "EStop photo colours"
    assert len(bpy.data.collections["EStop Cameras Jump"].objects) == len(cameras)
    assert f"{len(cameras)}/{len(cameras)} photos with cameras" in state.last_reconstruction
    colours = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
    obj.data.color_attributes["EStop photo colours"].data.foreach_get("color", colours)
    # the attribute holds linear colours, as the rendered figure's did: compare with the nearest true vertex
    truth = clay_character()[2]
    _, nearest, _ = igl.point_mesh_squared_distance(np.array([v.co for v in obj.data.vertices]), V, F)
    error = np.abs(colours.reshape(-1, 4)[:, :3] - truth[F[nearest, 0]]).mean()
    assert error < 0.05, error

    bpy.context.view_layer.objects.active = obj
    bpy.ops.estopmotion.clean_mesh(target_faces=4000)
    assert len(obj.data.polygons) == 4000
    report = mesh_report(np.array([v.co for v in obj.data.vertices]), np.array([p.vertices for p in obj.data.polygons]))
    assert report.watertight and report.components == 1
    assert "watertight" in state.last_clean_after and obj.data.color_attributes.get("EStop photo colours")

    assert bpy.ops.estopmotion.bake_texture(texels_per_cell=16) == {'FINISHED'}
    layer = obj.data.uv_layers["EStop photo texture"]
    image = bpy.data.images["EStop photo texture " + obj.name]
    assert image.packed_file is not None and tuple(image.size) == (16 * 45, 16 * 45)  # 2 triangles per cell
    assert obj.data.materials[0].name == "EStop photo texture " + obj.name
    # the texture at each corner agrees with the vertex colours baked from the same photos
    uv = np.empty(len(obj.data.loops) * 2, dtype=np.float32)
    layer.data.foreach_get("uv", uv)
    pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(image.size[1], image.size[0], 4)  # rows from the bottom, as the UV's v
    uv = uv.reshape(-1, 2)
    corner_colours = pixels[(uv[:, 1] * image.size[1]).astype(int), (uv[:, 0] * image.size[0]).astype(int), :3]
    attribute = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
    obj.data.color_attributes["EStop photo colours"].data.foreach_get("color", attribute)
    corners = np.empty(len(obj.data.loops), dtype=np.int32)
    obj.data.loops.foreach_get("vertex_index", corners)
    srgb = np.where(attribute <= 0.0031308, 12.92 * attribute, 1.055 * np.maximum(attribute, 0) ** (1 / 2.4) - 0.055)
    assert np.abs(corner_colours - srgb.reshape(-1, 4)[corners, :3]).mean() < 0.05

    # a rerun replaces the mesh of the key pose, it does not add another object (here from a third of
    # the photos at a coarser Detail: the rerun's path in a fraction of the time)
    for camera in cameras[4:]:
        (tmp_path / pathlib.Path(camera["path"]).name).unlink()
    objects = len(bpy.data.objects)
    state.hull_resolution = 80
    assert bpy.ops.estopmotion.reconstruct(key_pose="Jump") == {'FINISHED'}
    assert len(bpy.data.objects) == objects and state.key_poses["Jump"].object == obj
    assert "4/4 photos with cameras" in state.last_reconstruction
    # half the voxels across: about a quarter of the faces (the scan's were 260k at the default 160)
    assert len(obj.data.polygons) < 0.4 * scan_faces


def test_import_a_scan_from_another_tool_and_clean_it(tmp_path):
    import pymeshlab

    V, F, colours = clay_character(resolution=64)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F[40:].astype(np.int32),  # with a hole
                               v_color_matrix=np.concatenate([colours, np.ones((len(V), 1))], axis=1)))
    ms.save_current_mesh(str(tmp_path / "metashape.ply"))
    assert bpy.ops.estopmotion.import_scan(filepath=str(tmp_path / "metashape.ply"), target_faces=3000) == {'FINISHED'}
    obj = bpy.context.active_object
    assert obj.name == "metashape" and len(obj.data.polygons) == 3000
    assert obj.data.color_attributes.get("EStop photo colours") is not None
    state = bpy.context.scene.estopmotion
    assert "boundary edges" in state.last_clean_before and "0 boundary edges" in state.last_clean_after
    with pytest.raises(RuntimeError, match="There is no file"):
        bpy.ops.estopmotion.import_scan(filepath=str(tmp_path / "missing.obj"))


def test_cleaning_refuses_a_mesh_with_shape_keys():
    V, F, _ = clay_character(resolution=32)
    obj = mesh_object("Posed", V, F)
    obj.shape_key_add(name="Basis")
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(RuntimeError, match="has shape keys"):
        bpy.ops.estopmotion.clean_mesh()
    assert len(obj.data.polygons) == len(F)


def test_the_colmap_program_of_the_preferences_is_used_for_stereo(tmp_path):
    from estopmotion.estopmotion_addon.preferences import ADDON_ID

    ring = require_shared("middlebury", "dinoSparseRing")
    prefs = bpy.context.preferences.addons[ADDON_ID].preferences
    bpy.ops.estopmotion.import_photos(directory=str(ring), capture_mode='CALIBRATED',
                                      calibration_file=str(ring / "dinoSR_par.txt"))
    objects = len(bpy.data.objects)
    prefs.colmap_binary = str(tmp_path / "colmap")
    try:
        with pytest.raises(RuntimeError, match="no COLMAP program at .*colmap'.*preferences"):
            bpy.ops.estopmotion.reconstruct()
    finally:
        prefs.colmap_binary = ""
    assert len(bpy.data.objects) == objects and bpy.context.scene.estopmotion.key_poses[0].object is None


def test_the_turntable_mat_is_saved_as_the_printable_png_and_leaves_no_image_behind(tmp_path):
    from core.mat import turntable_mat
    from core.photos import read_photo

    images = len(bpy.data.images)
    assert bpy.ops.estopmotion.save_turntable_mat(filepath=str(tmp_path / "mat"), size=400) == {'FINISHED'}
    saved = read_photo(str(tmp_path / "mat.png"))
    assert saved is not None and np.array_equal(saved, turntable_mat(400))
    assert len(bpy.data.images) == images
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.estopmotion.save_turntable_mat(filepath=str(tmp_path / "nowhere" / "mat.png"), size=400)
