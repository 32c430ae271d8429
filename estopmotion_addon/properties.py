import bpy

MAX_INBETWEENS = 999  # the panel's value goes to both operators: one range, so Blender never clips it


EXPORT_FORMATS = [
    ('GLB', "glTF binary", "Morph targets and a STEP animation of their weights (game engines)"),
    ('FBX', "FBX", "Blend shapes with their animation baked"),
    ('OBJ', "OBJ sequence", "One mesh file per frame (the paper's route)"),
]


def _is_mesh(_self, obj):
    return obj.type == 'MESH'


class EStopLandmark(bpy.types.PropertyGroup):
    """One pair of matching vertices: a vertex of the source key pose and one of the target."""

    # ``name`` comes with PropertyGroup and is what the list shows and renames.
    source_index: bpy.props.IntProperty(name="Source Vertex", min=0)
    target_index: bpy.props.IntProperty(name="Target Vertex", min=0)


class EStopImagePoint(bpy.types.PropertyGroup):
    """A point clicked on the original frame (pixels from its top-left corner) and the mesh vertex it shows."""

    u: bpy.props.FloatProperty(name="x (px)")
    v: bpy.props.FloatProperty(name="y (px)")
    vertex: bpy.props.IntProperty(name="Vertex", min=0)
    error_px: bpy.props.FloatProperty(name="Reprojection Error (px)", description="After the last alignment")


class EStopKeyPose(bpy.types.PropertyGroup):
    """One key pose of the shot, in playing order."""

    object: bpy.props.PointerProperty(name="Mesh", type=bpy.types.Object, poll=_is_mesh)
    landmarks_file: bpy.props.StringProperty(
        name="Landmarks", subtype='FILE_PATH',
        description="JSON landmark pairs from the first key pose to this one (empty: align without landmarks)",
    )
    photo_folder: bpy.props.StringProperty(name="Photos", subtype='DIR_PATH',
                                           description="Folder with this key pose's photos")
    photo_count: bpy.props.IntProperty(name="Photo Count", description="Photos found by Import Photos")
    capture_mode: bpy.props.EnumProperty(
        name="Capture", default='FREE',
        items=[('FREE', "Free", "Photos taken by hand around the figure: cameras solved from the photos"),
               ('TURNTABLE', "Turntable", "The figure turns in front of fixed cameras: photos matched along the turn"),
               ('CALIBRATED', "Calibrated", "Cameras given in a calibration file")],
    )
    photos_per_turn: bpy.props.IntProperty(
        name="Photos per Turn", default=0, min=0,
        description="Turntable: photos per revolution, one camera height after the other (0: one ring)")
    calibration_file: bpy.props.StringProperty(
        name="Calibration", subtype='FILE_PATH',
        description="Calibrated: a Middlebury-style *_par.txt (name, K, R, t per photo)")
    booth_pose: bpy.props.StringProperty(
        name="Same Booth As",
        description="Turntable: reuse the cameras of this key pose's reconstruction (photos taken in the same booth, "
                    "the same way). The key poses then share one frame, as a shot needs, and no cameras are solved "
                    "again; empty: solve this pose's own cameras")


class EStopSceneState(bpy.types.PropertyGroup):
    """The extension's per-scene settings (what the sidebar edits) and last results."""

    target: bpy.props.PointerProperty(
        name="Target", type=bpy.types.Object, poll=_is_mesh,
        description="Key pose to interpolate to; empty: the other selected mesh",
    )
    steps: bpy.props.IntProperty(
        name="In-betweens", default=9, min=1, max=MAX_INBETWEENS, soft_max=48,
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
    key_hold: bpy.props.IntProperty(name="Key Pose Hold", default=0, min=0, max=1000,
                                    description="Frames each key pose is held; 0: like the in-betweens")
    boil: bpy.props.FloatProperty(name="Boil", default=0.0, min=0.0, max=0.05, precision=4, step=0.01,
                                  description="Hand-made jitter per frame, as a fraction of the object's size")
    boil_seed: bpy.props.IntProperty(name="Boil Seed", default=0, min=0)
    image_points: bpy.props.CollectionProperty(type=EStopImagePoint)
    image_point_index: bpy.props.IntProperty(name="Active Image Point")
    alignment_mesh: bpy.props.PointerProperty(type=bpy.types.Object, poll=_is_mesh,
                                              description="The mesh whose vertices the image points show")
    last_alignment_rms: bpy.props.FloatProperty(description="RMS reprojection error of the last alignment, pixels")
    last_alignment_warning: bpy.props.StringProperty(description="What the last alignment's figures say is off")
    key_poses: bpy.props.CollectionProperty(type=EStopKeyPose)
    key_pose_index: bpy.props.IntProperty(name="Active Key Pose")
    landmarks: bpy.props.CollectionProperty(type=EStopLandmark)
    landmark_index: bpy.props.IntProperty(name="Active Landmark")
    landmark_source: bpy.props.PointerProperty(type=bpy.types.Object, poll=_is_mesh,
                                               description="The mesh the landmarks' source vertices belong to")
    landmark_target: bpy.props.PointerProperty(type=bpy.types.Object, poll=_is_mesh,
                                               description="The mesh the landmarks' target vertices belong to")
    landmark_warnings: bpy.props.StringProperty(description="What to fix about the landmarks, one per line")
    plate_inbetweens: bpy.props.EnumProperty(
        name="In-between Frames", default='NEAREST',
        items=[('NEAREST', "Nearest Key Frame", "In-betweens show the photo of the nearest key pose"),
               ('CLEAN', "Clean Plate", "In-betweens show the clean plate (the set without the figure)")],
    )
    clean_plate: bpy.props.StringProperty(name="Clean Plate", subtype='FILE_PATH',
                                          description="The set photographed without the figure")
    shadow_catcher: bpy.props.BoolProperty(name="Shadow Catcher", default=False,
                                           description="A ground plane that only receives the figure's shadows")
    export_format: bpy.props.EnumProperty(name="Format", default='GLB', items=EXPORT_FORMATS)
    export_fps: bpy.props.IntProperty(name="Frame Rate", default=12, min=1, max=240,
                                      description="Frames per second of the export (stop motion: often 12)")
    silhouette_threshold: bpy.props.FloatProperty(
        name="Silhouette Threshold", default=0.12, min=0.01, max=0.9,
        description="How far (0-1) a colour must be from the backdrop's to count as the figure")
    clean_faces: bpy.props.IntProperty(name="Target Faces", default=5000, min=100, soft_max=50000,
                                       description="Face count of cleaned meshes")
    stereo: bpy.props.BoolProperty(name="Stereo", default=True,
                                   description="Match the photos to recover hollows; off: the visual hull alone")
    hull_resolution: bpy.props.IntProperty(
        name="Detail", default=160, min=32, soft_max=320,
        description="Voxels along the figure's longest side: more keeps thinner parts, and takes longer")
    remove_ground: bpy.props.BoolProperty(
        name="Cut the Ground", default=True,
        description="Cut the figure off the turntable or table it stands on, with its contact shadows")
    # Last runs, shown in the panels.
    last_reconstruction: bpy.props.StringProperty(description="Cameras and timing of the last reconstruction")
    last_clean_before: bpy.props.StringProperty(description="Topology before the last cleaning")
    last_clean_after: bpy.props.StringProperty(description="Topology after the last cleaning")
    last_registration: bpy.props.StringProperty(description="Source and target of the last registration")
    last_registration_rmse: bpy.props.FloatProperty(description="RMS distance to the target, scene units")
    last_registration_hausdorff: bpy.props.FloatProperty(description="Two-sided Hausdorff distance, scene units")
    last_source: bpy.props.StringProperty()
    last_method: bpy.props.StringProperty()
    last_area_distortion: bpy.props.FloatProperty(description="Mean |relative area change| over the in-betweens")
    last_volume_distortion: bpy.props.FloatProperty(description="Mean |relative volume change| over the in-betweens")
    last_has_volume: bpy.props.BoolProperty(description="The mesh is closed, so its volume is defined")


CLASSES = (EStopLandmark, EStopImagePoint, EStopKeyPose, EStopSceneState)
