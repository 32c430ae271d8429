"""Which of the optional compiled libraries load here, for the panels (see core.dependencies)."""

import functools

from ..core.dependencies import OPTIONAL, why_missing


@functools.cache  # a library that failed to load fails again until Blender restarts: ask once
def missing_libraries():
    """(library, the steps that need it, the loader's error) for each one that does not load."""
    return tuple((name, steps, reason) for name, steps in OPTIONAL.items()
                 if (reason := why_missing(name)) is not None)
