"""The extension's preferences (Edit > Preferences > Add-ons > E-StopMotion)."""

import bpy

# the extension's own package (bl_ext.<repository>.estopmotion when installed): what Blender files them under
ADDON_ID = __package__.rpartition(".")[0]


class EStopPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    colmap_binary: bpy.props.StringProperty(
        name="COLMAP with CUDA", subtype='FILE_PATH',
        description="The colmap program of a CUDA build (colmap.exe on Windows). When set, its PatchMatch stereo "
                    "makes the depth maps of photo reconstructions (faster and finer with an NVIDIA GPU); "
                    "empty: the built-in CPU plane sweep")

    def draw(self, context):
        self.layout.prop(self, "colmap_binary")


def preferences(context):
    """The preferences, or None when the extension runs without its add-on entry (a bare script)."""
    addon = context.preferences.addons.get(ADDON_ID)
    return addon.preferences if addon is not None else None


def colmap_binary(context):
    prefs = preferences(context)
    return bpy.path.abspath(prefs.colmap_binary) if prefs is not None and prefs.colmap_binary else ""


CLASSES = (EStopPreferences,)
