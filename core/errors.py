class EStopError(Exception):
    """A problem with the artist's input that they can fix.

    The message is shown as-is in Blender's status bar, so it says what went
    wrong and what to do about it. Operators report it as it is; anything else
    is a bug, reported as one line naming the step, its traceback in the console.
    """


def listed(items, shown=6):
    """Items for a message: the first ``shown``, then how many more."""
    items = [str(item) for item in items]
    return ", ".join(items[:shown]) + (f" and {len(items) - shown} more" if len(items) > shown else "")
