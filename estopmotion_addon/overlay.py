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


def _pairs(context):
    state = context.scene.estopmotion
    source, target = state.landmark_source, state.landmark_target
    if source is None or target is None or not len(state.landmarks):
        return None
    s = np.array([l.source_index for l in state.landmarks])
    t = np.array([l.target_index for l in state.landmarks])
    return _world_points(source, s), _world_points(target, t)


def _draw_3d():
    import gpu
    from gpu_extras.batch import batch_for_shader

    pairs = _pairs(bpy.context)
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


def _draw_image_points(context):
    """In the camera view: each clicked frame point (+) and where its vertex projects now (o)."""
    import blf
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    state, scene = context.scene.estopmotion, context.scene
    if (scene.camera is None or state.alignment_mesh is None or not len(state.image_points)
            or context.region_data.view_perspective != 'CAMERA'):
        return
    camera = scene.camera
    corners = [location_3d_to_region_2d(context.region, context.region_data, camera.matrix_world @ c)
               for c in camera.data.view_frame(scene=scene)]
    if any(c is None for c in corners):
        return
    xs, ys = [c.x for c in corners], [c.y for c in corners]
    width, height = scene.render.resolution_x, scene.render.resolution_y
    vertices = _world_points(state.alignment_mesh, np.array([p.vertex for p in state.image_points]))
    for i, (point, vertex) in enumerate(zip(state.image_points, vertices)):
        x = min(xs) + point.u / width * (max(xs) - min(xs))
        y = max(ys) - point.v / height * (max(ys) - min(ys))
        blf.position(0, x - 4, y - 6, 0)
        blf.draw(0, f"+{i + 1}")
        projected = location_3d_to_region_2d(context.region, context.region_data, vertex)
        if projected is not None:
            blf.position(0, projected.x - 4, projected.y - 6, 0)
            blf.draw(0, "o")


def _draw_numbers():
    import blf
    from bpy_extras.view3d_utils import location_3d_to_region_2d

    context = bpy.context
    if context.region_data is None:
        return
    blf.size(0, 14)
    _draw_image_points(context)
    pairs = _pairs(context)
    if pairs is None:
        return
    for points in pairs:
        for i, p in enumerate(points):
            xy = location_3d_to_region_2d(context.region, context.region_data, p)
            if xy is not None:
                blf.position(0, xy[0] + 6, xy[1] + 6, 0)
                blf.draw(0, str(i + 1))


def install():
    if bpy.app.background or _handles:
        return
    space = bpy.types.SpaceView3D
    _handles.append(space.draw_handler_add(_draw_3d, (), 'WINDOW', 'POST_VIEW'))
    _handles.append(space.draw_handler_add(_draw_numbers, (), 'WINDOW', 'POST_PIXEL'))


def uninstall():
    while _handles:
        bpy.types.SpaceView3D.draw_handler_remove(_handles.pop(), 'WINDOW')
