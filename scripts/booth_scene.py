"""Photographs of a clay figure in a turntable booth, rendered by Blender's Cycles on the CPU.

The capture the product is for (the paper's Alphashot-style booth): the figure stands on a
turntable disc before a plain backdrop (white, grey or black), soft key and fill lights fixed
beside the camera, so the contact shadows turn with the light while the figure turns; the
exposure and white balance drift a little from photo to photo. Rings of photos at a few camera
heights, ``photos_per_ring`` equal turntable steps each.

Returns the cameras in the figure's frame (x_cam = R X + t, as ``core.reconstruct`` takes them),
each with its photo's ``path``. Renders are cached under ``.cache/renders`` of the repository
(or ``$ESTOP_RENDER_CACHE``), keyed by everything that goes into them, so a test run renders
each scene once for both Blender lines and a fresh clone renders it anew.
"""


import bpy
import numpy as np
from mathutils import Matrix

from turntable_scene import cache_folder, fill_cache, ring_cameras

SCENE_VERSION = 3  # bump when the scene below changes what the photos look like
BACKDROPS = {"white": 0.9, "grey": 0.2, "black": 0.0}


def booth_cameras(V, width, height, rings=((15.0, 18), (40.0, 18))):
    """The booth's cameras around figure ``V`` (standing on z = 0 about the turntable's axis, the
    z axis): aimed at its middle, far enough that it fills most of the frame's height; one ring
    per (elevation, count)."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    focal = 1.25 * width
    extent = max(hi[2] - lo[2], np.linalg.norm((hi - lo)[:2]))
    distance = extent / (0.8 * height / focal)
    return ring_cameras(width, height, rings=rings, distance=distance, focal_px=focal, aim_height=0.45 * hi[2])


def booth_photos(V, F, colours, width=640, height=480, rings=((15.0, 18), (40.0, 18)), backdrop="white",
                 samples=16, drift=0.1, seed=0, prefilter="ACCURATE", mat=False, masks=True, denoise="HIGH"):
    """Renders (or takes from the cache) the booth photos of ``(V, F)`` painted with linear RGB
    ``colours``; ``drift``: the spread of the exposure (stops) and of the white balance.
    ``prefilter``: the denoiser's for its albedo and normal passes; 'FAST' takes them as they are,
    which on matte clay they nearly are, in a third of the time. ``mat``: the turntable disc
    carries the printed turntable mat (``core.mat``) instead of plain grey. ``masks``: also the
    exact silhouettes (``exact_masks``), 3.5 s a photo at 1 MP.
    ``denoise``: 'HIGH', the denoiser at its best, guided by the albedo and normal passes; 'FAST',
    its fast quality from the colour alone, which takes 0.8 s less of a 640x480 photo's 2.8 s."""
    cameras = booth_cameras(V, width, height, rings)
    key = ([SCENE_VERSION, width, height, rings, backdrop, samples, drift, seed, prefilter] + (["mat"] if mat else [])
           + ([] if masks else ["no masks"]) + ([] if denoise == "HIGH" else [f"denoise {denoise}"]))
    # ("no masks" stays in the key: the photos cached before the masks had a render of their own stay valid)
    folder = cache_folder("", key, V, F, colours, cameras)
    paths = [str(folder / f"photo{i:03d}.png") for i in range(len(cameras))]
    fill_cache(folder, lambda: _render(folder, paths, V, F, colours, cameras, rings, backdrop, samples, drift, seed,
                                       prefilter, mat, denoise))
    masks = [str(folder / f"coverage{i:03d}.png") for i in range(len(cameras))] if masks else None
    if masks:  # (a file of its own: the photos of a folder may be older than its masks)
        fill_cache(folder, lambda: _render_masks(masks, V, F, cameras, rings), "coverage done")
    return [dict(c, path=p, mask_path=masks and masks[i]) for i, (c, p) in enumerate(zip(cameras, paths))]


def exact_masks(cameras):
    """The true silhouettes of ``booth_photos``' cameras, as mattes: how much of each pixel the
    figure covers (0..1; ``reconstruct`` takes them so)."""
    from core.photos import read_photo, srgb_to_linear

    # the masks are sRGB-encoded like the photos (128 is a coverage of 0.22)
    return [srgb_to_linear(read_photo(c["mask_path"])[..., 0] / 255.0, np.float32) for c in cameras]


def _material(name, rgb=None, attribute=None, roughness=0.9):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # node trees are always on from 5.0
        material.use_nodes = True
    bsdf = material.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Specular IOR Level"].default_value = 0.25  # matte clay, a soft sheen
    if attribute:
        node = material.node_tree.nodes.new("ShaderNodeAttribute")
        node.attribute_name = attribute
        material.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    return material


def _mesh_object(scene, name, V, F, material):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(V).tolist(), [], np.asarray(F).tolist())
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def _disc(radius, depth=0.04, segments=128):
    """A turntable disc whose top is the ground plane z = 0."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(segments)], axis=1)
    V = np.concatenate([ring, ring - (0, 0, depth), [[0, 0, 0], [0, 0, -depth]]])
    n, k = segments, np.arange(segments)
    nxt = (k + 1) % n
    F = np.concatenate([np.stack([np.full(n, 2 * n), k, nxt], 1), np.stack([np.full(n, 2 * n + 1), n + nxt, n + k], 1),
                        np.stack([k, n + k, n + nxt], 1), np.stack([k, n + nxt, nxt], 1)])
    return V, F


def _mat_material():
    """The disc's material printed with the turntable mat, mapped onto its top."""
    from core.mat import turntable_mat

    pattern = turntable_mat(1024)
    image = bpy.data.images.new("Turntable mat", pattern.shape[1], pattern.shape[0])
    rgba = np.concatenate([pattern[::-1] / 255.0, np.ones(pattern.shape[:2] + (1,))], axis=2)  # Blender's rows go up
    image.pixels.foreach_set(rgba.astype(np.float32).ravel())
    material = _material("Mat", rgb=(1.0, 1.0, 1.0))
    nodes, links = material.node_tree.nodes, material.node_tree.links
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    coordinates = nodes.new("ShaderNodeTexCoord")  # 'Generated' spans the disc's bounds: the mat's square
    links.new(coordinates.outputs["Generated"], texture.inputs["Vector"])
    links.new(texture.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    return material


def _render(folder, paths, V, F, colours, cameras, rings, backdrop, samples, drift, seed, prefilter, mat=False,
            denoise="HIGH"):
    """Renders the booth photos to ``paths``; returns them."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    scene = bpy.data.scenes.new("EStop booth")
    figure = _mesh_object(scene, "Clay figure", V, F, _material("Clay", attribute="Col"))
    figure.data.shade_smooth()
    colour = figure.data.color_attributes.new("Col", 'FLOAT_COLOR', 'POINT')
    rgba = np.concatenate([colours, np.ones((len(colours), 1))], axis=1).astype(np.float32)
    colour.data.foreach_set("color", rgba.ravel())
    reach = 1.35 * np.linalg.norm(V[:, :2], axis=1).max()
    disc = _mesh_object(scene, "Turntable", *_disc(reach),
                        _mat_material() if mat else _material("Disc", rgb=(0.8, 0.8, 0.78)))
    turning = (figure, disc)

    level = BACKDROPS[backdrop]
    camera, background = _cycles_setup(scene, samples)
    scene.cycles.use_denoising = True
    scene.cycles.denoising_prefilter = prefilter
    if denoise == "FAST":
        scene.cycles.denoising_quality, scene.cycles.denoising_input_passes = 'FAST', 'RGB'
    scene.cycles.max_bounces = 3
    extent = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    lights = []
    for name, energy, size, azimuth, elevation in (("Key", 120.0, 2.5, 40.0, 50.0), ("Fill", 40.0, 4.0, -60.0, 25.0)):
        light = bpy.data.lights.new(name, 'AREA')
        light.energy, light.size = energy * extent ** 2 / 4, size * extent / 2
        obj = bpy.data.objects.new(name, light)
        scene.collection.objects.link(obj)
        lights.append((obj, np.radians(azimuth), np.radians(elevation)))

    index = 0
    for elevation, count in rings:
        for k in range(count):
            azimuth = 2 * np.pi * k / count
            # the booth stands still and the turntable turns: the camera of photo k in the figure's
            # frame is the ring's camera at this azimuth, so the figure turns the other way
            fixed = cameras[index - k]  # the ring's camera at azimuth 0
            _place_camera(scene, camera, fixed)
            eye = -fixed["R"].T @ fixed["t"]
            for obj, light_azimuth, light_elevation in lights:
                a = np.arctan2(eye[0], -eye[1]) + light_azimuth
                direction = np.array([np.cos(light_elevation) * np.sin(a), -np.cos(light_elevation) * np.cos(a),
                                      np.sin(light_elevation)])
                position = 2.0 * extent * direction
                obj.matrix_world = Matrix.Translation(position.tolist()) @ _look_at(-direction)
            for obj in turning:
                obj.matrix_world = Matrix.Rotation(-azimuth, 4, 'Z')
            tint = 1.0 + drift * 0.3 * rng.standard_normal(3)
            background.inputs["Color"].default_value = (*(level * tint / tint.mean()), 1.0)
            scene.view_settings.exposure = drift * rng.standard_normal()
            for obj, _, _ in lights:
                obj.data.color = tuple(tint / tint.mean())
            scene.render.filepath = paths[index]
            bpy.ops.render.render(write_still=True, scene=scene.name)
            index += 1
    for obj in (*turning, camera, *(light for light, _, _ in lights)):
        bpy.data.objects.remove(obj)
    bpy.data.scenes.remove(scene)
    return paths


def _cycles_setup(scene, samples):
    """``scene`` rendered by Cycles on the CPU to PNG with ``samples`` per pixel and the Standard
    view (the photos' values are sRGB-encoded light), with a camera and a world: the camera and
    the world's Background node."""
    scene.world = bpy.data.worlds.new("Backdrop")
    if bpy.app.version < (5, 0, 0):
        scene.world.use_nodes = True
    scene.render.engine = 'CYCLES'
    scene.cycles.device, scene.cycles.samples = 'CPU', samples
    scene.render.use_persistent_data = True  # the scene's BVH is built once for all the photos
    scene.view_settings.view_transform = 'Standard'
    scene.render.image_settings.file_format = 'PNG'
    scene.render.resolution_percentage = 100
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera, scene.world.node_tree.nodes["Background"]


def _place_camera(scene, camera, cam):
    from core.camera import blender_camera

    spec = blender_camera(cam["K"], cam["R"], cam["t"], cam["width"], cam["height"])
    camera.matrix_world = Matrix(spec.matrix_world.tolist())
    camera.data.lens, camera.data.sensor_width, camera.data.sensor_fit = spec.lens, spec.sensor_width, 'HORIZONTAL'
    camera.data.shift_x, camera.data.shift_y = spec.shift_x, spec.shift_y
    scene.render.resolution_x, scene.render.resolution_y = spec.width, spec.height


def _render_masks(paths, V, F, cameras, rings, samples=32):
    """The figure's exact silhouettes in the photos' views, rendered to ``paths`` (returned): how
    much of each pixel it covers (white on black, sRGB-encoded), by Cycles with the photos' pixel
    filter, so that a pixel's value adds up its coverage as the photo's does. (Workbench's
    anti-aliasing put the outline 0.1-0.2 px inside Cycles' and its area 0.3 % short.)"""
    scene = bpy.data.scenes.new("EStop booth masks")
    material = bpy.data.materials.new("Coverage")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    figure = _mesh_object(scene, "Figure", V, F, material)
    camera, background = _cycles_setup(scene, samples)
    background.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    scene.cycles.use_denoising, scene.cycles.max_bounces = False, 0
    index = 0
    for _, count in rings:
        for k in range(count):
            _place_camera(scene, camera, cameras[index - k])
            figure.matrix_world = Matrix.Rotation(-2 * np.pi * k / count, 4, 'Z')
            scene.render.filepath = paths[index]
            bpy.ops.render.render(write_still=True, scene=scene.name)
            index += 1
    for obj in (figure, camera):
        bpy.data.objects.remove(obj)
    bpy.data.scenes.remove(scene)
    return paths


def _look_at(direction):
    """The rotation (4x4) that points an object's -Z along ``direction``."""
    z = -direction / np.linalg.norm(direction)
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, :3] = np.stack([x, y, z], axis=1)
    return Matrix(M.tolist())
