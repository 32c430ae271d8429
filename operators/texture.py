"""A key pose's photo texture: a UV layout and an image baked from the photos of its cameras."""

import os

import bpy

from ..core.errors import EStopError
from ..core.photos import read_photo
from ..core.texture import bake_texture
from ..estopmotion_addon import mesh_bridge
from ..estopmotion_addon.photo_cameras import photo_cameras_of
from .job_operator import JobOperator
from .reconstruction import active_key_pose, pose_cameras_collection


class ESTOPMOTION_OT_bake_texture(JobOperator, bpy.types.Operator):
    """Bake a UV texture for the active key pose's mesh from its photos (keeps painted detail that vertex colours blur); bake after cleaning"""

    bl_idname = "estopmotion.bake_texture"
    bl_label = "Bake Photo Texture"

    key_pose: bpy.props.StringProperty(name="Key Pose", description="Which key pose; empty: the active one")
    texels_per_cell: bpy.props.IntProperty(name="Texels per Triangle Pair", default=24, min=4, max=128)

    def prepare(self, context):
        pose = active_key_pose(context.scene.estopmotion, self.key_pose)
        obj = pose.object
        if obj is None or obj.name not in context.scene.objects:
            raise EStopError(f"Key pose '{pose.name}' has no mesh in the scene: reconstruct it first.")
        V, F = mesh_bridge.world_triangles(obj)
        cameras = photo_cameras_of(pose_cameras_collection(pose.name))
        size = self.texels_per_cell
        name = obj.name

        def work(progress):
            images = []
            for i, camera in enumerate(cameras):
                if progress(0.3 * i / len(cameras), f"Reading photo {i + 1} of {len(cameras)}") is False:
                    raise EStopError("Texture baking cancelled.")
                image = read_photo(camera["path"])
                if image is None:
                    raise EStopError(f"'{os.path.basename(camera['path'])}' is not a readable image any more.")
                images.append(image)
            progress(0.3, "Baking the texture")
            return bake_texture(V, F, cameras, images, size)

        def finish(context, texture):
            obj = bpy.data.objects.get(name)
            if obj is None:
                raise EStopError(f"'{name}' was removed while its texture was baked.")
            image, _ = mesh_bridge.write_photo_texture(obj, texture.image, texture.uv)
            self.report({'INFO'}, f"'{name}': {image.size[0]}x{image.size[1]} texture from {len(cameras)} photos")
            return {'FINISHED'}

        return work, finish


CLASSES = (ESTOPMOTION_OT_bake_texture,)
