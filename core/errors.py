class EStopError(Exception):
    """A problem with the artist's input that they can fix.

    The message is shown as-is in Blender's status bar, so it says what went
    wrong and what to do about it. Operators turn this (and only this) into an
    error report; anything else is a bug and keeps its traceback.
    """
