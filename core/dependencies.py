"""The compiled libraries only some steps need, loaded when a step runs.

pymeshlab (cleaning, scan import, the reconstruction's surface) and pycolmap (photos, cameras
from photos, a known-focal-length camera solve) are bundled as wheels, but a wheel can fail to
load on a machine it was not built for (an older glibc, a missing system library). Everything
else (in-betweens, registration, cameras, compositing, export) must keep working then, and the
steps that need the library say in one line what is missing and why.
"""

import importlib

from .errors import EStopError

OPTIONAL = {
    "pymeshlab": "cleaning, scan import and reconstruction",
    "pycolmap": "photo import and reconstruction",
}


def _one_line(error):
    reason = " ".join(str(error).split()) or type(error).__name__
    return reason if len(reason) <= 240 else reason[:237] + "..."


def why_missing(name):
    """None when ``name`` imports, else the loader's error on one line (e.g. the glibc it needs)."""
    try:
        importlib.import_module(name)
    except ImportError as error:  # a .so that cannot load is an ImportError too
        return _one_line(error)
    return None


def require(name, step):
    """The module ``name``, or an EStopError naming the step, the library and the loader's error."""
    try:
        return importlib.import_module(name)
    except ImportError as error:
        raise EStopError(f"{step} needs {name}, which could not be loaded ({_one_line(error)}): install the "
                         "E-StopMotion zip made for this Blender version and system.") from None
