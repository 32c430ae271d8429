"""Key-pose photos to meshes: import the photos, preview the silhouette, reconstruct."""

import math
import os

import bpy
import numpy as np

from ..core.camera import read_middlebury_cameras
from ..core.errors import EStopError
from ..core.photos import check_photos, photo_files, read_photo
from ..core.reconstruct import ReconstructionOptions, reconstruct, silhouette
from ..core.turntable import same_booth_cameras
from ..estopmotion_addon import mesh_bridge
from ..estopmotion_addon.photo_cameras import add_photo_cameras, photo_cameras_of
from ..estopmotion_addon.preferences import colmap_binary
from .base import EStopOperator
from .job_operator import JobOperator

SILHOUETTE_PREVIEW = "EStop silhouette"


def active_key_pose(state, name=""):
    if name:
        pose = state.key_poses.get(name)
        if pose is None:
            raise EStopError(f"There is no key pose '{name}' in the shot.")
        return pose
    if not 0 <= state.key_pose_index < len(state.key_poses):
        raise EStopError("No key pose is active: import a key pose's photos first.")
    return state.key_poses[state.key_pose_index]


def pose_photos(pose):
    if not pose.photo_folder:
        raise EStopError(f"Key pose '{pose.name}' has no photo folder: import its photos first.")
    return photo_files(bpy.path.abspath(pose.photo_folder))


class ESTOPMOTION_OT_import_photos(EStopOperator, bpy.types.Operator):
    """Make a key pose from a folder of photos of the figure in that pose (or update the pose that has that folder)"""

    bl_idname = "estopmotion.import_photos"
    bl_label = "Import Photos"

    directory: bpy.props.StringProperty(subtype='DIR_PATH')
    name: bpy.props.StringProperty(name="Key Pose", description="Name of the key pose; empty: the folder's name")
    capture_mode: bpy.props.EnumProperty(
        name="Capture", default='FREE',
        items=[('FREE', "Free", ""), ('TURNTABLE', "Turntable", ""), ('CALIBRATED', "Calibrated", "")])
    photos_per_turn: bpy.props.IntProperty(name="Photos per Turn", min=0)
    calibration_file: bpy.props.StringProperty(name="Calibration", subtype='FILE_PATH')
    booth_pose: bpy.props.StringProperty(name="Same Booth As",
                                         description="Turntable: reuse this key pose's cameras (the same booth)")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def run(self, context):
        folder = bpy.path.abspath(self.directory)
        photos = check_photos(photo_files(folder))
        if self.capture_mode == 'CALIBRATED':
            calibrated_cameras(bpy.path.abspath(self.calibration_file), photos.paths)
        state = context.scene.estopmotion
        folder = os.path.normpath(folder)
        pose = next((p for p in state.key_poses if p.photo_folder and
                     os.path.normpath(bpy.path.abspath(p.photo_folder)) == folder), None)
        if pose is None:
            pose = state.key_poses.add()
            pose.name = self.name or os.path.basename(folder)
        elif self.name:
            pose.name = self.name
        pose.photo_folder, pose.photo_count = folder, len(photos.paths)
        pose.capture_mode, pose.photos_per_turn = self.capture_mode, self.photos_per_turn
        pose.calibration_file = self.calibration_file
        pose.booth_pose = self.booth_pose if self.capture_mode == 'TURNTABLE' else ""
        state.key_pose_index = list(state.key_poses).index(pose)
        exif = f", EXIF focal length {photos.focal_px:.0f} px" if photos.focal_px else ""
        self.report({'INFO'}, f"Key pose '{pose.name}': {len(photos.paths)} photos, "
                              f"{photos.width}x{photos.height}{exif}")


def calibrated_cameras(calibration_file, paths):
    """The calibration's cameras in the order of the photos (every photo must have one)."""
    if not calibration_file:
        raise EStopError("Calibrated capture needs a calibration file (a Middlebury *_par.txt): choose it.")
    cameras = {os.path.basename(c["path"]): c for c in read_middlebury_cameras(calibration_file)}
    missing = [os.path.basename(p) for p in paths if os.path.basename(p) not in cameras]
    if missing:
        raise EStopError(f"The calibration has no camera for {', '.join(missing[:5])}"
                         f"{' ...' if len(missing) > 5 else ''}: remove those photos or use Free capture.")
    return [cameras[os.path.basename(p)] for p in paths]


class ESTOPMOTION_OT_preview_silhouette(EStopOperator, bpy.types.Operator):
    """Show what the silhouette threshold keeps of one photo of the active key pose (image 'EStop silhouette')"""

    bl_idname = "estopmotion.preview_silhouette"
    bl_label = "Preview Silhouette"

    photo: bpy.props.IntProperty(name="Photo", min=0, description="Which photo of the key pose (0: the first)")

    def run(self, context):
        state = context.scene.estopmotion
        paths = pose_photos(active_key_pose(state))
        path = paths[min(self.photo, len(paths) - 1)]
        image = read_photo(path)
        if image is None:
            raise EStopError(f"'{os.path.basename(path)}' is not a readable image.")
        mask = silhouette(image, state.silhouette_threshold)
        # the figure in its colours, the backdrop dimmed to a fifth: what is kept stands out
        shown = image / 255.0 * np.where(mask, 1.0, 0.2)[..., None]
        h, w = mask.shape
        preview = bpy.data.images.get(SILHOUETTE_PREVIEW)
        if preview is None or tuple(preview.size) != (w, h):
            if preview is not None:
                bpy.data.images.remove(preview)
            preview = bpy.data.images.new(SILHOUETTE_PREVIEW, w, h)
        mesh_bridge.write_image_pixels(preview, shown)
        preview.update()
        self.report({'INFO'}, f"{100 * mask.mean():.1f} % of '{os.path.basename(path)}' is the figure "
                              f"(see the image '{SILHOUETTE_PREVIEW}')")


class ESTOPMOTION_OT_reconstruct(JobOperator, bpy.types.Operator):
    """Reconstruct the active key pose's mesh from its photos (cameras, silhouettes, stereo, surface, colours)"""

    bl_idname = "estopmotion.reconstruct"
    bl_label = "Reconstruct"

    key_pose: bpy.props.StringProperty(name="Key Pose", description="Which key pose; empty: the active one")

    def prepare(self, context):
        state = context.scene.estopmotion
        pose = active_key_pose(state, self.key_pose)
        paths = pose_photos(pose)
        cameras = None
        if pose.capture_mode == 'CALIBRATED':
            cameras = calibrated_cameras(bpy.path.abspath(pose.calibration_file), paths)
        elif pose.capture_mode == 'TURNTABLE' and pose.booth_pose:
            cameras, paths = booth_cameras(state, pose, paths)
        options = ReconstructionOptions(mode=pose.capture_mode, photos_per_turn=pose.photos_per_turn,
                                        silhouette_threshold=state.silhouette_threshold, stereo=state.stereo,
                                        remove_ground=state.remove_ground, hull_resolution=state.hull_resolution,
                                        colmap_binary=colmap_binary(context))
        pose_name = pose.name

        def work(progress):
            return reconstruct(paths, cameras, options, progress)

        def finish(context, result):
            write_reconstruction(self, context, pose_name, result)
            return {'FINISHED'}

        return work, finish


def booth_cameras(state, pose, paths):
    """The cameras of the key pose ``pose.booth_pose`` for ``pose``'s photos (same booth, same steps)."""
    booth = state.key_poses.get(pose.booth_pose)
    if booth is None or booth.name == pose.name:
        raise EStopError(f"'Same Booth As' of key pose '{pose.name}' names "
                         f"{'itself' if booth is not None else f'no key pose ({pose.booth_pose})'}: pick the key pose "
                         "shot in the same booth that is already reconstructed, or clear it.")
    if bpy.data.collections.get(pose_cameras_collection(booth.name)) is None:
        raise EStopError(f"Key pose '{booth.name}' has no cameras yet: reconstruct it first, then '{pose.name}' "
                         "reuses its booth cameras.")
    return same_booth_cameras(photo_cameras_of(pose_cameras_collection(booth.name)), pose_photos(booth), paths,
                              f"key pose '{booth.name}'")


def pose_cameras_collection(pose_name):
    return f"EStop Cameras {pose_name}"


def write_reconstruction(operator, context, pose_name, result):
    scene, state = context.scene, context.scene.estopmotion
    pose = state.key_poses.get(pose_name)
    if pose is None:
        raise EStopError(f"Key pose '{pose_name}' was removed while it was being reconstructed.")
    add_photo_cameras(scene, result.cameras, collection_name=pose_cameras_collection(pose_name), prefix=f"{pose_name} ")
    mesh = mesh_bridge.new_mesh(f"{pose_name} scan", result.vertices, result.faces, result.vertex_colors)
    obj = pose.object
    if obj is not None and obj.name in scene.objects and obj.data.shape_keys is None:
        old, obj.data = obj.data, mesh  # a rerun replaces the mesh in place
        if old.users == 0:
            bpy.data.meshes.remove(old)
    else:
        obj = bpy.data.objects.new(f"{pose_name} scan", mesh)
        scene.collection.objects.link(obj)
        pose.object = obj
    check = (f"reprojection {result.reprojection_error:.2f} px" if math.isfinite(result.reprojection_error)
             else "cameras from the turntable's steps")
    state.last_reconstruction = (f"{pose_name}: {result.registered}/{result.total} photos with cameras, {check}, "
                                 f"{len(result.faces):,} faces, {result.timings.get('total', 0):.0f} s")
    for warning in result.warnings:
        operator.report({'WARNING'}, warning)
    # where the time went, for pipeline scripts (the panel keeps the short line)
    phases = ", ".join(f"{name} {seconds:.0f} s" for name, seconds in result.timings.items() if name != "total")
    operator.report({'INFO'}, f"{state.last_reconstruction} ({phases})" if phases else state.last_reconstruction)


CLASSES = (ESTOPMOTION_OT_import_photos, ESTOPMOTION_OT_preview_silhouette, ESTOPMOTION_OT_reconstruct)
