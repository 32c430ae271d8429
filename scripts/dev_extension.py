"""Loads the extension from this source tree into the running bpy, as package ``estopmotion``.

For the demo, benchmarks and tests. Artists install the zip instead (make extension);
tests/blender/test_installed_extension.py covers that path.
"""

import importlib.util
import pathlib
import sys

import bpy

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_from_source():
    if "estopmotion" in sys.modules:
        return sys.modules["estopmotion"]
    spec = importlib.util.spec_from_file_location(
        "estopmotion", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["estopmotion"] = module
    spec.loader.exec_module(module)
    module.register()
    if bpy.context.preferences.addons.get("estopmotion") is None:  # as if enabled: its preferences exist
        bpy.context.preferences.addons.new().module = "estopmotion"
    return module
