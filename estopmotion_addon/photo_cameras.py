"""Blender cameras for photos with known cameras (a calibration file or a reconstruction), and back."""

import os

import bpy
import numpy as np
from mathutils import Matrix

from ..core.camera import BlenderCamera, blender_camera, cv_camera
from ..core.errors import EStopError

COLLECTION = "EStop Cameras"


def add_photo_cameras(scene, cameras, collection_name=COLLECTION, prefix=""):
    """One camera per dict {K, R, t, path} (x_cam = R X + t), named ``prefix`` + its photo's name,
    the photo as background, in the collection ``collection_name``.

    Cameras already there under that name are updated, not added again. All
    photos must have one size, which becomes the render resolution.
    """
    missing = [os.path.basename(c["path"]) for c in cameras if not os.path.isfile(c["path"])]
    if missing:
        raise EStopError(f"Photos missing: {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}. "
                         "Keep the photos beside their cameras file.")
    images = [bpy.data.images.load(c["path"], check_existing=True) for c in cameras]
    sizes = {tuple(image.size) for image in images}
    if len(sizes) != 1:
        raise EStopError(f"The photos have {len(sizes)} different sizes: one camera set needs one size.")
    width, height = sizes.pop()
    collection = bpy.data.collections.get(collection_name) or bpy.data.collections.new(collection_name)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    made = []
    for camera, image in zip(cameras, images):
        spec = blender_camera(camera["K"], camera["R"], camera["t"], width, height)
        name = prefix + os.path.splitext(os.path.basename(camera["path"]))[0]
        obj = collection.objects.get(name)
        if obj is None or obj.type != 'CAMERA':
            obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
            collection.objects.link(obj)
        data = obj.data
        data.lens, data.sensor_width, data.sensor_fit = spec.lens, spec.sensor_width, 'HORIZONTAL'
        data.shift_x, data.shift_y = spec.shift_x, spec.shift_y
        data.clip_start = 1e-3
        background = data.background_images[0] if len(data.background_images) else data.background_images.new()
        background.image = image
        data.show_background_images = True
        obj.matrix_world = Matrix(spec.matrix_world.tolist())
        made.append(obj)
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    if scene.camera is None:
        scene.camera = made[0]
    return made


def photo_cameras_of(collection_name):
    """The cameras of ``collection_name`` back as dicts {K, R, t, width, height, path} (in world
    space, as the artist may have moved them), for cameras whose background is a photo on disk."""
    collection = bpy.data.collections.get(collection_name)
    cameras = []
    for obj in (collection.objects if collection is not None else ()):
        data = obj.data if obj.type == 'CAMERA' else None
        image = data.background_images[0].image if data is not None and len(data.background_images) else None
        path = bpy.path.abspath(image.filepath) if image is not None else ""
        if not os.path.isfile(path):
            continue
        width, height = image.size
        K, R, t = cv_camera(BlenderCamera(np.array(obj.matrix_world), data.lens, data.sensor_width,
                                          data.shift_x, data.shift_y, width, height))
        cameras.append({"K": K, "R": R, "t": t, "width": width, "height": height, "path": path})
    if not cameras:
        raise EStopError(f"No cameras with photos in the collection '{collection_name}': reconstruct the key pose "
                         "from its photos first (that makes its cameras).")
    return cameras
