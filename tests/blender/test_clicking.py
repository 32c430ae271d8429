"""The viewport pickers' click sessions, driven through the bpy module's own 3D viewport.

The bpy module cannot deliver window events to a modal operator, so these tests hand the
session the events the operator's ``modal`` would pass on, at pixels found by projecting
vertices with the viewport's own view matrices (the ones the click rays are cast with).
"""

from collections import namedtuple

import bmesh
import bpy
import numpy as np
import pytest
from bpy_extras import view3d_utils

from scene_helpers import mesh_object, select_pair

Event = namedtuple("Event", "type value ctrl mouse_region_x mouse_region_y", defaults=(False, 0, 0))


def click(xy):
    return Event('LEFTMOUSE', 'PRESS', False, round(xy[0]), round(xy[1]))


@pytest.fixture
def viewport():
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == 'VIEW_3D')
    region = next(r for r in area.regions if r.type == 'WINDOW')
    with bpy.context.temp_override(window=window, area=area, region=region):
        yield bpy.context.region, area.spaces[0].region_3d


def icosphere(name, location):
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=3, radius=1.0)
    V = np.array([v.co for v in bm.verts])
    F = np.array([[v.index for v in f.verts] for f in bm.faces])
    bm.free()
    return mesh_object(name, V, F, location=location), V + location


def visible_vertices(region, view, world, centre, count):
    """Vertices facing the viewer squarely (so a click on them hits their own neighbourhood), as pixels."""
    eye = np.array(view.view_matrix.inverted().translation)
    facing = np.einsum("ij,ij->i", world - centre, eye - world) / np.linalg.norm(eye - world, axis=1)
    chosen = np.argsort(-facing)[: count * 7: 7]
    return [(int(i), view3d_utils.location_3d_to_region_2d(region, view, world[i])) for i in chosen]


def test_landmark_clicks_pair_vertices_undo_and_end(viewport, extension):
    from estopmotion.estopmotion_addon import overlay
    from estopmotion.operators.pick_landmarks import LandmarkClicks

    region, view = viewport
    source, source_world = icosphere("Source", (-1.2, 0.0, 0.0))
    target, target_world = icosphere("Target", (1.2, 0.0, 0.5))
    select_pair(source, target)
    bpy.context.view_layer.update()
    context = bpy.context
    assert bpy.ops.estopmotion.pick_landmarks.poll()
    reports = []
    session = LandmarkClicks(context, lambda kind, message: reports.append(message))
    on_source = visible_vertices(region, view, source_world, source_world.mean(axis=0), 3)
    on_target = visible_vertices(region, view, target_world, target_world.mean(axis=0), 3)

    steps = [click(on_source[0][1]), click(on_target[0][1]),
             Event('MOUSEMOVE', 'NOTHING'),
             click(on_source[1][1]), Event('LEFTMOUSE', 'RELEASE'), click(on_target[1][1]),
             click(on_source[2][1]), Event('Z', 'PRESS', True),              # drops the half-made pair
             click((2, 2)),                                                   # misses: a warning, nothing pending
             click(on_source[2][1]), click(on_target[2][1]), Event('Z', 'PRESS', True)]  # adds and removes pair 3
    returned = [session.handle(context, event) for event in steps]
    assert returned[2] == returned[4] == {'PASS_THROUGH'}
    assert session.handle(context, Event('ESC', 'PRESS')) == {'FINISHED'}

    pairs = [(l.source_index, l.target_index) for l in context.scene.estopmotion.landmarks]
    assert pairs == [(on_source[0][0], on_target[0][0]), (on_source[1][0], on_target[1][0])]
    assert reports == ["Missed 'Source': click on it"]
    state = context.scene.estopmotion
    assert (state.landmark_source, state.landmark_target) == (source, target)

    # The overlay marks both ends of each pair where they are and numbers them where they were clicked.
    a, b = overlay.landmark_pairs(context)
    assert np.allclose(a, source_world[[on_source[0][0], on_source[1][0]]], atol=1e-6)
    assert np.allclose(b, target_world[[on_target[0][0], on_target[1][0]]], atol=1e-6)
    expected = [("1", *on_source[0][1]), ("2", *on_source[1][1]), ("1", *on_target[0][1]), ("2", *on_target[1][1])]
    assert [text for text, *_ in overlay.overlay_labels(context)] == [text for text, *_ in expected]
    assert np.allclose([xy for _, *xy in overlay.overlay_labels(context)], [xy for _, *xy in expected], atol=1e-3)


def test_image_point_clicks_record_frame_pixels_and_vertices(viewport, extension):
    from estopmotion.estopmotion_addon import overlay
    from estopmotion.operators.pick_image_points import ImagePointClicks

    region, view = viewport
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location, camera.rotation_euler = (0.0, -8.0, 0.0), (np.pi / 2, 0.0, 0.0)
    figure, world = icosphere("Figure", (0.0, 0.0, 0.0))
    bpy.context.view_layer.objects.active = figure
    bpy.context.view_layer.update()
    view.view_perspective = 'CAMERA'
    assert bpy.ops.estopmotion.pick_image_points.poll()

    # The frame as the viewport draws it: pixel (u, v) of the 640x480 frame <-> a region pixel.
    corners = np.array([view3d_utils.location_3d_to_region_2d(region, view, camera.matrix_world @ c)
                        for c in camera.data.view_frame(scene=scene)])
    (left, bottom), (right, top) = corners.min(axis=0), corners.max(axis=0)

    def frame_position(x, y):  # of a whole region pixel, as a click gives
        return (x - left) / (right - left) * 640, (top - y) / (top - bottom) * 480

    clicks = [(round(left + 0.2 * (right - left)), round(top - 0.25 * (top - bottom))),
              (round(left + 0.8 * (right - left)), round(top - 0.75 * (top - bottom)))]
    reports = []
    session = ImagePointClicks(bpy.context, lambda kind, message: reports.append(message))
    vertices = visible_vertices(region, view, world, world.mean(axis=0), 2)
    for pixel, (vertex, xy) in zip(clicks, vertices):
        session.handle(bpy.context, click(pixel))
        session.handle(bpy.context, click(xy))
    session.handle(bpy.context, click((left - 20, bottom - 20)))  # outside the frame
    session.handle(bpy.context, Event('RIGHTMOUSE', 'PRESS'))

    points = scene.estopmotion.image_points
    assert [p.vertex for p in points] == [v for v, _ in vertices]
    assert np.allclose([(p.u, p.v) for p in points], [frame_position(*c) for c in clicks])
    assert reports == ["Click inside the camera frame"]
    assert scene.estopmotion.alignment_mesh == figure

    # The overlay puts +n on each clicked frame point and o where its vertex projects.
    labels = overlay.overlay_labels(bpy.context)
    assert [text for text, *_ in labels] == ["+1", "o", "+2", "o"]
    assert np.allclose([xy for _, *xy in labels], [clicks[0], vertices[0][1], clicks[1], vertices[1][1]], atol=1e-3)
