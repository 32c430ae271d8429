"""Compositing the render over the original frame, in Blender 5.x and 4.5 alike."""

import bpy
import numpy as np
import pytest
from mathutils import Vector

PLATE = (0.2, 0.5, 0.8)


def write_plate(path, size=(64, 48), colour=PLATE):
    image = bpy.data.images.new("plate", *size, alpha=False)
    image.pixels.foreach_set(np.tile([*colour, 1.0], size[0] * size[1]).astype(np.float32))
    image.filepath_raw = str(path)
    image.file_format = 'PNG'
    image.save()
    bpy.data.images.remove(image)


def pixels(path):
    image = bpy.data.images.load(str(path))
    values = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(values)
    return values.reshape(image.size[1], image.size[0], 4)


def users_compositor(scene):
    """A compositor graph of the artist's own, output and all, as a scene that was composited before has."""
    if hasattr(scene, "compositing_node_group"):
        tree = bpy.data.node_groups.new("My Compositing", 'CompositorNodeTree')
        tree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
        scene.compositing_node_group = tree
        output = tree.nodes.new('NodeGroupOutput')
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        output = next(n for n in tree.nodes if n.bl_idname == 'CompositorNodeComposite')
    blur = tree.nodes.new('CompositorNodeBlur')
    blur.name = "My Blur"
    tree.links.new(blur.outputs[0], output.inputs[0])
    return tree


@pytest.mark.parametrize("users_tree", [False, True], ids=["new scene", "scene with its own compositor tree"])
def test_render_over_the_plate(tmp_path, users_tree):
    write_plate(tmp_path / "frame_0001.png")
    scene = bpy.context.scene
    if users_tree:
        users_compositor(scene)
    mesh = bpy.data.meshes.new("Box")
    mesh.from_pydata([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], [],
                     [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    scene.collection.objects.link(bpy.data.objects.new("Box", mesh))
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, -8.0, 0.0)
    camera.rotation_euler = (Vector((0, 0, 0)) - camera.location).to_track_quat('-Z', 'Y').to_euler()
    scene.camera = camera
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.image_settings.file_format = 'PNG'

    assert bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "frame_0001.png")) == {'FINISHED'}
    assert (scene.render.resolution_x, scene.render.resolution_y) == (64, 48)
    assert scene.render.film_transparent and scene.view_settings.view_transform == 'Standard'
    tree = scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree
    count = len(tree.nodes)
    outputs = [n for n in tree.nodes if n.bl_idname in ('NodeGroupOutput', 'CompositorNodeComposite')]
    assert len(outputs) == 1 and ("My Blur" in tree.nodes) == users_tree  # the user's nodes are kept
    bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "frame_0001.png"))
    assert len(tree.nodes) == count  # updated, not duplicated

    scene.render.filepath = str(tmp_path / "out.png")
    bpy.ops.render.render(write_still=True)
    out = pixels(tmp_path / "out.png")
    corner, centre = out[2, 2, :3], out[24, 32, :3]
    assert np.abs(corner - PLATE).max() < 2.5 / 255  # the plate shows where there is no object
    assert np.abs(centre - PLATE).max() > 0.1  # the object covers it


def test_missing_frame_is_reported_and_nothing_changes(tmp_path):
    scene = bpy.context.scene
    before = (scene.render.film_transparent, scene.render.resolution_x)
    with pytest.raises(RuntimeError, match="There is no frame at"):
        bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "nope.png"))
    assert (scene.render.film_transparent, scene.render.resolution_x) == before


def test_a_numbered_sequence_plays_from_the_first_frame(tmp_path):
    from core.frames import sequence_files

    for i in (7, 8, 9):
        write_plate(tmp_path / f"shot_{i:03d}.png")
    write_plate(tmp_path / "shot_011.png")  # after a gap: not part of the run
    assert [p[-12:] for p in sequence_files(str(tmp_path / "shot_007.png"))] == \
        ["shot_007.png", "shot_008.png", "shot_009.png"]
    bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "shot_007.png"))
    scene = bpy.context.scene
    tree = scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree
    node = tree.nodes["EStop Plate"]
    assert node.image.source == 'SEQUENCE' and node.frame_duration == 3 and node.frame_start == scene.frame_start


@pytest.mark.parametrize("mode, expected", [("NEAREST", [0, 0, 1, 1]), ("CLEAN", [0, None, None, 1])])
def test_key_pose_frames_show_their_own_photo(tmp_path, mode, expected):
    from core.procedural import tentacle_character
    from scene_helpers import mesh_object, select_pair

    colours = {0: (0.9, 0.1, 0.1), 1: (0.1, 0.9, 0.1), None: (0.9, 0.9, 0.1)}
    for i in (0, 1):
        write_plate(tmp_path / f"key_{i + 1:02d}.png", colour=colours[i])
    write_plate(tmp_path / "clean.png", colour=colours[None])
    V0, V1, F = tentacle_character(90.0, rings=16, segments=8)
    source, target = mesh_object("Blob", V0 + [50, 0, 0], F), mesh_object("Curled", V1 + [50, 0, 0], F)
    select_pair(source, target)
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    bpy.ops.estopmotion.interpolate(steps=2, frame_start=1)  # frames 1-4: key, in-between, in-between, key
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))  # looks away from the blob
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.image_settings.file_format = 'PNG'
    bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "key_01.png"), inbetweens=mode,
                                          clean_plate=str(tmp_path / "clean.png"))
    shown = []
    for frame in range(1, 5):
        scene.frame_set(frame)
        scene.render.filepath = str(tmp_path / f"out_{frame}.png")
        bpy.ops.render.render(write_still=True)
        pixel = pixels(tmp_path / f"out_{frame}.png")[10, 10, :3]
        shown.append(next(k for k, c in colours.items() if np.abs(pixel - c).max() < 0.02))
    assert shown == expected


def test_more_key_poses_than_photos_is_refused(tmp_path):
    from core.procedural import tentacle_character
    from scene_helpers import mesh_object, select_pair

    write_plate(tmp_path / "only_01.png")
    V0, V1, F = tentacle_character(90.0, rings=16, segments=8)
    source, target = mesh_object("Blob", V0, F), mesh_object("Curled", V1, F)
    select_pair(source, target)
    bpy.ops.estopmotion.interpolate(steps=1)
    with pytest.raises(RuntimeError, match="shows 2 key poses but 1 original frame"):
        bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "only_01.png"))


def test_shadow_catcher_goes_under_the_figure_once(tmp_path):
    from scene_helpers import mesh_object

    write_plate(tmp_path / "frame.png")
    figure = mesh_object("Figure", [(0, 0, 1.0), (2, 0, 1.0), (0, 1, 3.0)], [(0, 1, 2)], location=(5.0, 0.0, 0.5))
    bpy.context.view_layer.objects.active = figure
    for _ in range(2):
        bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "frame.png"), shadow_catcher=True)
    planes = [o for o in bpy.context.scene.objects if o.name.startswith("EStop Shadow Catcher")]
    assert len(planes) == 1 and planes[0].is_shadow_catcher
    assert planes[0].location.z == pytest.approx(1.5) and planes[0].location.x == pytest.approx(6.0)
    assert planes[0].scale.x == pytest.approx(6.0)
    bpy.context.view_layer.objects.active = None
    transparent = bpy.context.scene.render.film_transparent = False
    with pytest.raises(RuntimeError, match="shadow catcher goes under it"):
        bpy.ops.estopmotion.setup_compositing(plate=str(tmp_path / "frame.png"), shadow_catcher=True)
    assert bpy.context.scene.render.film_transparent == transparent  # nothing half-applied
