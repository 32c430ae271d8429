"""Every panel and UI list drawn in the states an artist meets (see panel_drawing for the checks)."""

import bpy
import numpy as np
import pytest

from core.procedural import tentacle_character
from panel_drawing import DrawError, draw_panels, labels
from scene_helpers import clicks_on_frame, differences, mesh_object, scene_state, select_pair


@pytest.fixture
def panels(extension):
    return extension.panels.CLASSES


def drawn(panels):
    """Draws every panel and returns the labels, failing when a draw changed the scene."""
    before = scene_state()
    recording = draw_panels(panels)
    after = scene_state()
    assert before == after, f"drawing the panels changed {differences(before, after)}"
    return labels(recording)


def write_photos(folder, count=4):
    import pycolmap

    folder.mkdir()
    for i in range(count):
        image = np.full((24, 32, 3), 240, dtype=np.uint8)
        image[8:16, 10 + i:20 + i] = 60
        pycolmap.Bitmap.from_array(image).write(str(folder / f"photo_{i:02d}.png"))
    lines = [str(count)]
    for i in range(count):  # a Middlebury calibration: K, R, t per photo
        values = [30.0, 0, 16, 0, 30.0, 12, 0, 0, 1, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 5.0 + i]
        lines.append(f"photo_{i:02d}.png " + " ".join(map(str, values)))
    (folder / "par.txt").write_text("\n".join(lines) + "\n")
    return folder


def test_a_recording_layout_refuses_what_blender_would():
    from panel_drawing import RecordingLayout

    layout = RecordingLayout([], bpy.context)
    state = bpy.context.scene.estopmotion
    for bad in (lambda: layout.label(txt="x"), lambda: layout.label(text="x", icon='NO_SUCH_ICON'),
                lambda: layout.prop(state, "no_such_property"), lambda: layout.operator("estopmotion.nothing"),
                lambda: layout.rowz(), lambda: setattr(layout, "enable", False),
                lambda: setattr(layout.operator("estopmotion.register_chain"), "steps", 5000)):
        with pytest.raises(DrawError):
            bad()


def test_every_panel_draws_in_the_states_an_artist_meets(panels, tmp_path):
    assert "Source: (make a mesh active)" in drawn(panels)  # an empty scene

    V0, V1, F = tentacle_character(120.0, rings=16, segments=8)
    rest = mesh_object("Rest", V0, F)
    bpy.context.view_layer.objects.active = rest
    assert "Source: Rest" in drawn(panels)
    curled = mesh_object("Curled", V1, F)
    select_pair(rest, curled)
    drawn(panels)

    assert bpy.ops.estopmotion.interpolate(steps=3) == {'FINISHED'}
    assert any(text.startswith("Area distortion") for text in drawn(panels))

    for index in (0, 30, 60, len(V0) - 1):
        bpy.ops.estopmotion.add_landmark(source_index=index, target_index=index)
    drawn(panels)
    assert bpy.ops.estopmotion.register() == {'FINISHED'}
    assert any(text.startswith("RMSE") for text in drawn(panels))

    folder = write_photos(tmp_path / "photos")
    for mode in ('FREE', 'TURNTABLE', 'CALIBRATED'):
        assert bpy.ops.estopmotion.import_photos(directory=str(folder), capture_mode=mode, photos_per_turn=4,
                                                 calibration_file=str(folder / "par.txt")) == {'FINISHED'}
        assert bpy.context.scene.estopmotion.key_poses[0].capture_mode == mode
        assert "4 photos" in drawn(panels)
    bpy.ops.estopmotion.add_key_pose()
    drawn(panels)
    bpy.context.scene.estopmotion.steps = 120  # the Shot panel passes it to Make Shot unclipped
    drawn(panels)

    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location = (0.0, -8.0, 0.5)
    camera.rotation_euler = (1.5, 0.0, 0.0)
    bpy.context.view_layer.update()  # the camera's matrix_world
    assert bpy.ops.estopmotion.setup_compositing(plate=str(folder / "photo_00.png")) == {'FINISHED'}
    drawn(panels)

    bpy.context.view_layer.objects.active = rest
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    for u, v, i in clicks_on_frame(rest, 8):
        bpy.ops.estopmotion.add_image_point(u=u, v=v, vertex=i)
    assert bpy.ops.estopmotion.align_camera() == {'FINISHED'}
    assert any(text.endswith("px RMS") for text in drawn(panels))

    bpy.ops.object.mode_set(mode='EDIT')
    assert bpy.context.mode == 'EDIT_MESH'
    drawn(panels)
    bpy.ops.object.mode_set(mode='OBJECT')
