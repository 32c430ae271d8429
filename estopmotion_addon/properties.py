import bpy


def _is_mesh(_self, obj):
    return obj.type == 'MESH'


class EStopSceneState(bpy.types.PropertyGroup):
    """The extension's per-scene settings (what the sidebar edits) and last results."""

    target: bpy.props.PointerProperty(
        name="Target", type=bpy.types.Object, poll=_is_mesh,
        description="Key pose to interpolate to; empty: the other selected mesh",
    )
    steps: bpy.props.IntProperty(
        name="In-betweens", default=9, min=1, max=999, soft_max=48,
        description="Number of poses generated between the two key poses",
    )
    method: bpy.props.EnumProperty(
        name="Method",
        items=[('ARAP', "As-rigid-as-possible", "Rotations and stretches interpolated per triangle; keeps volume"),
               ('LINEAR', "Linear", "Straight lines per vertex; shrinks rotating limbs")],
        default='ARAP',
    )
    keyframe: bpy.props.BoolProperty(
        name="Keyframe", default=True,
        description="Key the poses for stepped stop-motion playback",
    )
    frame_step: bpy.props.IntProperty(
        name="Frames per Pose", default=1, min=1, max=100,
        description="1: on ones, 2: on twos, and so on",
    )
    # Last run, shown in the panel.
    last_source: bpy.props.StringProperty()
    last_method: bpy.props.StringProperty()
    last_area_distortion: bpy.props.FloatProperty(description="Mean |relative area change| over the in-betweens")
    last_volume_distortion: bpy.props.FloatProperty(description="Mean |relative volume change| over the in-betweens")
    last_has_volume: bpy.props.BoolProperty(description="The mesh is closed, so its volume is defined")


CLASSES = (EStopSceneState,)
