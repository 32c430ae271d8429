import traceback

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
        except Exception as error:  # noqa: BLE001 - the last line of defence, see report_error
            report_error(self, error)
            return {'CANCELLED'}


def report_error(operator, error, level='ERROR'):
    """A domain error as its message; anything else (a bug) as one line naming the step, with the
    traceback in the console, instead of Blender's "Python: Traceback" in the artist's face."""
    if isinstance(error, EStopError):
        operator.report({level}, str(error))
        return
    traceback.print_exception(error)
    detail = " ".join(str(error).split())[:160]
    operator.report({'ERROR'}, f"{operator.bl_label} failed unexpectedly ({type(error).__name__}: {detail}): "
                               "the details are in the system console; please report them.")


def remove_active_item(state, collection, index, what):
    """Removes the active entry of one of the scene state's lists (``collection``, ``index``: property names)."""
    items, active = getattr(state, collection), getattr(state, index)
    if not 0 <= active < len(items):
        raise EStopError(f"No {what} is active: click one in the list first.")
    items.remove(active)
    setattr(state, index, min(active, len(items) - 1))
