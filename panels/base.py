class EStopPanel:
    """Where every panel of the extension lives: the 3D viewport's sidebar, tab "E-StopMotion"."""

    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "E-StopMotion"
