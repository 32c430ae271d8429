class EStopError(Exception):
    """A problem with the artist's input that they can fix.

    The message is shown as-is in Blender's status bar, so it says what went
    wrong and what to do about it. Operators report it as it is; anything else
    is a bug, reported as one line naming the step, its traceback in the console.
    """
