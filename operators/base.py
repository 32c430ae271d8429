from ..core.errors import EStopError


class EStopOperator:
    """Mixin for the extension's operators: the one place where domain errors become reports.

    Subclasses implement ``run(context)``, which must compute everything before
    it writes to Blender, so an error leaves the scene exactly as it was.
    """

    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        try:
            return self.run(context) or {'FINISHED'}
        except EStopError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
