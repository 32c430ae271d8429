"""Viewport overlay of the landmark pairs (numbered markers on both meshes, a line per pair) and,
in the camera view, of the alignment's image points and their vertices' reprojections.

Drawing needs a GPU context, which background mode (``blender -b``, tests) has
not: the handlers are only installed with a user interface.
"""

import bpy
import numpy as np

_handles = []


def _world_points(obj, indices):
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    V = co.reshape(-1, 3)[np.clip(indices, 0, len(obj.data.vertices) - 1)]
    M = np.array(obj.matrix_world)
    return V @ M[:3, :3].T + M[:3, 3]


def landmark_pairs(context):
    """World positions of the landmark pairs' source and target vertices, or None without any."""
    state = context.scene.estopmotion
    source, target = state.landmark_source, state.landmark_target
    if source is None or target is None or not len(state.landmarks):
        return None
    s = np.array([l.source_index for l in state.landmarks])
    t = np.array([l.target_index for l in state.landmarks])
    return _world_points(source, s), _world_points(target, t)


def overlay_labels(context):
    """The overlay's text as (text, region x, region y of what it marks): each landmark's number at its marker on
    both meshes and, in the camera view, each clicked frame point (+n) and where its vertex projects
    now (o), so a bad click stands out."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    region, view = context.region, context.region_data
    labels = []
    pairs = landmark_pairs(context)
    for points in pairs or ():
        for i, p in enumerate(points):
            xy = location_3d_to_region_2d(region, view, p)
            if xy is not None:
                labels.append((str(i + 1), xy.x, xy.y))
    state, scene = context.scene.estopmotion, context.scene
    if (scene.camera is None or state.alignment_mesh is None or not len(state.image_points)
            or view.view_perspective != 'CAMERA'):
        return labels
    camera = scene.camera
    corners = [location_3d_to_region_2d(region, view, camera.matrix_world @ c)
               for c in camera.data.view_frame(scene=scene)]
    if any(c is None for c in corners):
        return labels
    xs, ys = [c.x for c in corners], [c.y for c in corners]
    width, height = scene.render.resolution_x, scene.render.resolution_y
    vertices = _world_points(state.alignment_mesh, np.array([p.vertex for p in state.image_points]))
    for i, (point, vertex) in enumerate(zip(state.image_points, vertices)):
        x = min(xs) + point.u / width * (max(xs) - min(xs))
        y = max(ys) - point.v / height * (max(ys) - min(ys))
        labels.append((f"+{i + 1}", x, y))
        projected = location_3d_to_region_2d(region, view, vertex)
        if projected is not None:
            labels.append(("o", projected.x, projected.y))
    return labels


def _draw_3d():
    import gpu
    from gpu_extras.batch import batch_for_shader

    pairs = landmark_pairs(bpy.context)
    if pairs is None:
        return
    a, b = pairs
    shader = gpu.shader.from_builtin('UNIFORM_COLOR')
    gpu.state.point_size_set(8.0)
    gpu.state.depth_test_set('NONE')
    lines = np.empty((2 * len(a), 3), dtype=np.float32)
    lines[0::2], lines[1::2] = a, b
    for coords, kind, colour in ((lines, 'LINES', (1.0, 0.8, 0.1, 0.6)), (a, 'POINTS', (1.0, 0.3, 0.1, 1.0)),
                                 (b, 'POINTS', (0.1, 0.6, 1.0, 1.0))):
        batch = batch_for_shader(shader, kind, {"pos": coords.tolist()})
        shader.uniform_float("color", colour)
        batch.draw(shader)


def _draw_labels():
    import blf

    if bpy.context.region_data is None:
        return
    blf.size(0, 14)
    for text, x, y in overlay_labels(bpy.context):
        dx, dy = (6, 6) if text.isdigit() else (-4, -6)  # numbers beside their marker, symbols centred
        blf.position(0, x + dx, y + dy, 0)
        blf.draw(0, text)


def install():
    if bpy.app.background or _handles:
        return
    space = bpy.types.SpaceView3D
    _handles.append(space.draw_handler_add(_draw_3d, (), 'WINDOW', 'POST_VIEW'))
    _handles.append(space.draw_handler_add(_draw_labels, (), 'WINDOW', 'POST_PIXEL'))


def uninstall():
    while _handles:
        bpy.types.SpaceView3D.draw_handler_remove(_handles.pop(), 'WINDOW')
