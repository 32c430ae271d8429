"""bpy data <-> numpy arrays: meshes, shape keys, images. Bulk access only, never a loop over vertices."""

import contextlib
import os

import bpy
import numpy as np

from ..core.errors import EStopError
from ..core.meshcheck import same_triangles
from ..core.photos import linear_to_srgb, srgb_to_linear


def _mesh_of(obj, role):
    if obj is None:
        raise EStopError(f"No {role} object: select it (the source must be the active object).")
    if obj.type != 'MESH':
        raise EStopError(f"The {role} '{obj.name}' is a {obj.type.lower()}, not a mesh: pick a mesh object.")
    return obj.data


def vertex_array(obj, role="mesh", space_of=None, evaluated=False):
    """Vertex positions (N, 3) float64 in ``obj``'s local space, or in ``space_of``'s local space.

    ``evaluated``: as the viewport shows it (modifiers, shape keys), which must keep the mesh's
    vertices and faces; else the mesh's own vertices.
    """
    mesh = _mesh_of(obj, role)
    if evaluated and (len(obj.modifiers) or mesh.shape_keys is not None):
        V = _evaluated_vertices(obj, role)
    else:
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        V = co.reshape(-1, 3).astype(np.float64)
    if space_of is not None and space_of is not obj:
        for each, each_role in ((obj, role), (space_of, "source")):
            if abs(np.linalg.det(np.array(each.matrix_world)[:3, :3])) < 1e-12:
                raise EStopError(f"The {each_role} '{each.name}' has zero scale, so it has no shape to work with: "
                                 "set its Scale (N panel) to non-zero values.")
        M = np.array(space_of.matrix_world.inverted() @ obj.matrix_world, dtype=np.float64)
        V = V @ M[:3, :3].T + M[:3, 3]
    return V


def _evaluated_vertices(obj, role):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    shown = obj.evaluated_get(depsgraph)
    mesh = shown.to_mesh()
    try:
        if len(mesh.vertices) != len(obj.data.vertices) or len(mesh.polygons) != len(obj.data.polygons):
            raise EStopError(f"The modifiers of the {role} '{obj.name}' change its vertices or faces "
                             f"({len(obj.data.vertices):,} -> {len(mesh.vertices):,} vertices): apply them, or turn "
                             "off the ones that add or remove geometry.")
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
    finally:
        shown.to_mesh_clear()
    return co.reshape(-1, 3).astype(np.float64)


def shape_key_array(obj, name):
    """Positions (N, 3) float64 of the shape key ``name`` of ``obj``."""
    key = obj.data.shape_keys
    block = key.key_blocks.get(name) if key else None
    if block is None:
        raise EStopError(f"'{obj.name}' has no shape key '{name}': register it first, or pick another key.")
    co = np.empty(len(block.points) * 3, dtype=np.float32)
    block.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def _corner_vertices(mesh):
    """The vertex of every face corner, in face order. The corners' attribute is copied as one
    block; ``loops.foreach_get("vertex_index")`` visits each corner (600x slower at 100k)."""
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    attribute = mesh.attributes.get(".corner_vert")
    if attribute is not None:
        attribute.data.foreach_get("value", corners)
    else:
        mesh.loops.foreach_get("vertex_index", corners)
    return corners


def _all_triangles(mesh):
    return len(mesh.loops) == 3 * len(mesh.polygons)  # every face has at least 3 corners


def triangle_array(obj, role="mesh"):
    """Triangles (M, 3) int64 of the mesh's faces (from loop_triangles)."""
    mesh = _mesh_of(obj, role)
    if _all_triangles(mesh):  # (scans and cleaned key poses): the faces are their own triangles
        return _corner_vertices(mesh).reshape(-1, 3).astype(np.int64)
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return tri.reshape(-1, 3).astype(np.int64)


def polygon_signature(obj, role="mesh"):
    """(corner counts, corner vertex indices): equal exactly when two meshes share connectivity."""
    mesh = _mesh_of(obj, role)
    if _all_triangles(mesh):
        totals = np.full(len(mesh.polygons), 3, dtype=np.int32)
    else:
        totals = np.empty(len(mesh.polygons), dtype=np.int32)
        mesh.polygons.foreach_get("loop_total", totals)
    return totals, _corner_vertices(mesh)


def same_connectivity(a, b):
    """The same vertex count and the same triangles (in any face order: an export can reorder them)."""
    if len(a.data.vertices) != len(b.data.vertices):
        return False
    (t0, c0), (t1, c1) = polygon_signature(a), polygon_signature(b)
    if np.array_equal(t0, t1) and np.array_equal(c0, c1):
        return True
    return same_triangles(triangle_array(a), triangle_array(b))


def require_same_connectivity(source, target):
    n0, n1 = len(source.data.vertices), len(target.data.vertices)
    if n0 != n1:
        raise EStopError(
            f"Source and target must share connectivity ({n0:,} vs {n1:,} vertices): register them first."
        )
    if not same_connectivity(source, target):
        raise EStopError(
            f"Source and target both have {n0:,} vertices but different faces, so they do not share "
            "connectivity: register them first."
        )


def write_shape_keys(obj, named_positions):
    """Adds (or overwrites) shape keys ``name -> (N, 3) positions`` on ``obj``, relative to its Basis."""
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    blocks = obj.data.shape_keys.key_blocks
    written = []
    for name, V in named_positions:
        block = blocks.get(name) or obj.shape_key_add(name=name, from_mix=False)
        block.points.foreach_set("co", np.ascontiguousarray(V, dtype=np.float32).ravel())
        block.value = 0.0
        written.append(block)
    obj.data.update()
    return written


def remove_shape_keys(obj, should_remove):
    """Removes the shape keys whose name satisfies ``should_remove``; returns their names."""
    key = obj.data.shape_keys
    if key is None:
        return []
    names = [block.name for block in key.key_blocks if block != key.reference_key and should_remove(block.name)]
    for name in names:
        obj.shape_key_remove(key.key_blocks[name])
    return names


def write_point_colours(obj, name, rgba):
    """A per-vertex colour attribute (float RGBA), replaced if it exists; made the active colour."""
    mesh = obj.data
    existing = mesh.color_attributes.get(name)
    if existing is not None:
        mesh.color_attributes.remove(existing)
    attribute = mesh.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
    attribute.data.foreach_set("color", np.ascontiguousarray(rgba, dtype=np.float32).ravel())
    mesh.color_attributes.active_color = attribute
    return attribute


@contextlib.contextmanager
def images_removed_on_error():
    """Images loaded inside the block are removed again when it fails: a refused step leaves none."""
    before = set(bpy.data.images)
    try:
        yield
    except Exception:
        for image in [i for i in bpy.data.images if i not in before]:
            bpy.data.images.remove(image)
        raise


def load_image(filepath, what="frame"):
    """A bpy image from a file (reused when already loaded); a clear error when it is not one."""
    path = bpy.path.abspath(filepath)
    if not os.path.isfile(path):
        raise EStopError(f"There is no {what} at '{filepath}': pick an image file.")
    with images_removed_on_error():  # no orphan image left behind
        try:
            image = bpy.data.images.load(path, check_existing=True)
        except RuntimeError as error:
            raise EStopError(f"Blender cannot read '{filepath}' as an image: {error}.") from error
        if image.size[0] == 0 or image.size[1] == 0:
            raise EStopError(f"'{filepath}' has no pixels (not an image, or damaged): pick another {what}.")
    return image


def new_mesh(name, V, F, colours=None):
    """A mesh datablock from triangle arrays (bulk writes), with optional per-vertex colours
    (N, 3), sRGB-encoded like the photos they come from."""
    V, F = np.asarray(V), np.asarray(F)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(V))
    mesh.vertices.foreach_set("co", V.astype(np.float32).ravel())
    mesh.loops.add(F.size)
    mesh.loops.foreach_set("vertex_index", F.astype(np.int32).ravel())
    mesh.polygons.add(len(F))
    mesh.polygons.foreach_set("loop_start", np.arange(0, F.size, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(F), 3, dtype=np.int32))
    mesh.update()
    if colours is not None:
        # float colour attributes hold linear values
        rgba = np.concatenate([srgb_to_linear(colours), np.ones((len(V), 1))], axis=1)
        attribute = mesh.color_attributes.new(PHOTO_COLOURS, 'FLOAT_COLOR', 'POINT')
        attribute.data.foreach_set("color", rgba.astype(np.float32).ravel())
        mesh.color_attributes.active_color = attribute
        mesh.color_attributes.render_color_index = mesh.color_attributes.active_color_index
        mesh.materials.append(photo_colour_material())
    return mesh


PHOTO_COLOURS = "EStop photo colours"


def _matte_material(name, colour_node):
    """A matte clay material (made once, by ``name``) whose Base Color comes from a node of type
    ``colour_node``; returns it and that node."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if not material.node_tree:  # 4.5 makes the node tree on request; 5.x always has one
        material.use_nodes = True
    nodes = material.node_tree.nodes
    bsdf = next(n for n in nodes if n.bl_idname == 'ShaderNodeBsdfPrincipled')
    node = next((n for n in nodes if n.bl_idname == colour_node), None) or nodes.new(colour_node)
    material.node_tree.links.new(node.outputs['Color'], bsdf.inputs['Base Color'])
    bsdf.inputs['Roughness'].default_value = 0.8  # clay is matte
    return material, node


def photo_colour_material():
    """A material that shows the colour attribute from the photos (EEVEE, Cycles; Workbench
    shows it with its Attribute colour)."""
    material, attribute = _matte_material(PHOTO_COLOURS, 'ShaderNodeVertexColor')
    attribute.layer_name = PHOTO_COLOURS
    return material


def point_colours(obj, name=PHOTO_COLOURS):
    """The (N, 3) per-vertex colours of a colour attribute, sRGB-encoded (as ``new_mesh`` takes
    them), or None when the mesh has none."""
    attribute = obj.data.color_attributes.get(name)
    if attribute is None or attribute.domain != 'POINT':
        return None
    rgba = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
    attribute.data.foreach_get("color", rgba)
    return linear_to_srgb(rgba.reshape(-1, 4)[:, :3])


PHOTO_TEXTURE = "EStop photo texture"  # the UV layer's name, and the start of the image's and material's


def world_triangles(obj):
    """World-space vertices and triangles of a mesh made only of triangles (so that face i's
    corners are its loops, in order, and a per-corner UV can be written back)."""
    mesh = _mesh_of(obj, "mesh")
    totals, corners = polygon_signature(obj)
    if len(totals) == 0 or (totals != 3).any():
        raise EStopError(f"'{obj.name}' has {'no faces' if len(totals) == 0 else 'faces other than triangles'}: "
                         "clean it first (Clean Mesh), which leaves triangles.")
    F = corners[_triangle_loops(mesh)].astype(np.int64)
    M = np.array(obj.matrix_world, dtype=np.float64)
    return vertex_array(obj) @ M[:3, :3].T + M[:3, 3], F


def _triangle_loops(mesh):
    """(faces, 3) loop indices of a mesh of triangles: face i's corners, in order."""
    starts = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    return starts[:, None] + np.arange(3)


def write_image_pixels(image, rgb):
    """An (H, W, 3) image in 0..1, rows from the top, into a Blender image of that size, opaque."""
    h, w = rgb.shape[:2]
    rgba = np.concatenate([rgb, np.ones((h, w, 1))], axis=2)[::-1]  # Blender's rows go up
    image.pixels.foreach_set(np.ascontiguousarray(rgba, dtype=np.float32).ravel())


def write_photo_texture(obj, image_rgb, uv):
    """The baked texture as the mesh's UV layer, a packed image and the material that shows it
    (replacing the first material)."""
    mesh = obj.data
    per_loop = np.zeros((len(mesh.loops), 2), dtype=np.float32)
    per_loop[_triangle_loops(mesh)] = uv
    layer = mesh.uv_layers.get(PHOTO_TEXTURE) or mesh.uv_layers.new(name=PHOTO_TEXTURE)
    layer.data.foreach_set("uv", per_loop.ravel())
    mesh.uv_layers.active = layer
    h, w = image_rgb.shape[:2]
    name = f"{PHOTO_TEXTURE} {obj.name}"
    image = bpy.data.images.get(name)
    if image is not None:
        bpy.data.images.remove(image)
    image = bpy.data.images.new(name, w, h)
    write_image_pixels(image, image_rgb)
    image.pack()
    material, texture = _matte_material(name, 'ShaderNodeTexImage')
    texture.image = image
    if mesh.materials:
        mesh.materials[0] = material
    else:
        mesh.materials.append(material)
    return image, material
