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


def remove_active_item(state, collection, index, what):
    """Removes the active entry of one of the scene state's lists (``collection``, ``index``: property names)."""
    items, active = getattr(state, collection), getattr(state, index)
    if not 0 <= active < len(items):
        raise EStopError(f"No {what} is active: click one in the list first.")
    items.remove(active)
    setattr(state, index, min(active, len(items) - 1))
