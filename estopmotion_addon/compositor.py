"""The compositor graph that lays the render over the original frames (plates).

One builder, two branches: Blender 5.x keeps the graph in
``scene.compositing_node_group`` (a CompositorNodeTree with a Group Output;
Alpha Over has Background and Foreground), Blender 4.5 in ``scene.node_tree``
(Composite node; Alpha Over has Fac, Image, Image). Nodes are found by name, so
running it again updates the graph instead of adding to it. A user's own tree keeps its
nodes; the plate goes to its active output.
"""

import bpy

from .shape_key_animation import channelbag

TREE_NAME = "EStop Compositing"


def _node(tree, idname, name):
    node = tree.nodes.get(name)
    if node is None or node.bl_idname != idname:
        node = tree.nodes.new(idname)
        node.name = node.label = name
    return node


def _active_output(tree, idname, name):
    """The tree's active output node (a user's own tree keeps its output), made if there is none.
    A second output node would be inactive, and the render would come out without the plate."""
    outputs = [n for n in tree.nodes if n.bl_idname == idname]
    node = next((n for n in outputs if getattr(n, "is_active_output", False)), outputs[0] if outputs else None)
    if node is None:
        node = tree.nodes.new(idname)
        node.name = node.label = name
    if hasattr(node, "is_active_output"):
        node.is_active_output = True
    return node


def _link(tree, output, target):
    for link in list(target.links):
        tree.links.remove(link)
    tree.links.new(output, target)


def _graph_5x(scene):
    tree = scene.compositing_node_group
    if tree is None:
        tree = bpy.data.node_groups.get(TREE_NAME) or bpy.data.node_groups.new(TREE_NAME, 'CompositorNodeTree')
        scene.compositing_node_group = tree
    if not any(getattr(item, "in_out", None) == 'OUTPUT' for item in tree.interface.items_tree):
        tree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
    over = _node(tree, 'CompositorNodeAlphaOver', "EStop Alpha Over")
    output = _active_output(tree, 'NodeGroupOutput', "EStop Output")
    return tree, over.inputs["Background"], over.inputs["Foreground"], over.outputs[0], output.inputs[0]


def _graph_45(scene):
    scene.use_nodes = True
    tree = scene.node_tree
    over = _node(tree, 'CompositorNodeAlphaOver', "EStop Alpha Over")
    composite = _active_output(tree, 'CompositorNodeComposite', "EStop Composite")
    return tree, over.inputs[1], over.inputs[2], over.outputs[0], composite.inputs["Image"]


def render_over_plate(scene, plate, sequence_length=1, schedule=None, clean_plate=None):
    """Render settings and compositor graph: the render (transparent film) over ``plate``.

    ``plate`` is a bpy image; with ``sequence_length`` > 1 it is an image
    sequence. Without a ``schedule`` it plays frame by frame from the scene's
    first frame; ``schedule`` maps frames to plates, ``{frame: index or None}``,
    None showing ``clean_plate`` (a bpy image) instead.
    """
    render = scene.render
    render.film_transparent = True
    scene.view_settings.view_transform = 'Standard'  # the plate's colours come out as they went in
    render.resolution_x, render.resolution_y = plate.size
    render.resolution_percentage = 100
    tree, background, foreground, result, output = (_graph_5x if hasattr(scene, "compositing_node_group")
                                                     else _graph_45)(scene)
    image = _node(tree, 'CompositorNodeImage', "EStop Plate")
    image.image = plate
    if sequence_length > 1:
        plate.source = 'SEQUENCE'
        image.frame_duration = sequence_length
        image.frame_start = scene.frame_start
    layers = _node(tree, 'CompositorNodeRLayers', "EStop Render Layers")
    layers.scene = scene
    source = image.outputs["Image"]
    _clear_animation(tree)
    if schedule:
        image.frame_duration = max(sequence_length, 1) + scene.frame_end  # never run off the end
        switch = _node(tree, 'CompositorNodeSwitch', "EStop Clean Switch")
        clean = _node(tree, 'CompositorNodeImage', "EStop Clean Plate")
        clean.image = clean_plate or plate
        _link(tree, image.outputs["Image"], switch.inputs["On"])
        _link(tree, clean.outputs["Image"], switch.inputs["Off"])
        source = switch.outputs[0]
        for frame, index in sorted(schedule.items()):
            # The sequence shows file number (frame - frame_start + frame_offset), from 0.
            image.frame_offset = (index or 0) - (frame - image.frame_start)
            image.keyframe_insert("frame_offset", frame=frame)
            _set_switch(switch, index is not None, frame)
        _constant(tree)
    _link(tree, source, background)
    _link(tree, layers.outputs["Image"], foreground)
    _link(tree, result, output)
    return tree


def _set_switch(switch, on, frame):
    # 4.5 reads the node's check box, 5.x its Switch input: key both where they exist.
    if hasattr(switch, "check"):
        switch.check = on
        switch.keyframe_insert("check", frame=frame)
    socket = switch.inputs["Switch"]
    socket.default_value = on
    socket.keyframe_insert("default_value", frame=frame)


def _animation_curves(tree):
    bag = channelbag(tree)
    return bag, [] if bag is None else [c for c in bag.fcurves if c.data_path.startswith('nodes["EStop ')]


def _clear_animation(tree):
    bag, curves = _animation_curves(tree)
    for curve in curves:
        bag.fcurves.remove(curve)


def _constant(tree):
    for curve in _animation_curves(tree)[1]:
        for point in curve.keyframe_points:
            point.interpolation = 'CONSTANT'
