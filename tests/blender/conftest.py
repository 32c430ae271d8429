"""Blender tests: the PyPI bpy module with the extension loaded from source.

The package is loaded under the name Blender would not use (``estopmotion``),
which is enough for relative imports; the install test covers the real path.
"""

import importlib.util
import pathlib
import sys

import bpy
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _load_extension():
    if "estopmotion" in sys.modules:
        return sys.modules["estopmotion"]
    spec = importlib.util.spec_from_file_location(
        "estopmotion", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["estopmotion"] = module
    spec.loader.exec_module(module)
    module.register()
    return module


@pytest.fixture(scope="session")
def extension():
    return _load_extension()


@pytest.fixture(autouse=True)
def empty_file(extension):
    """Every test starts from an empty file with a fresh undo history."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield
    bpy.ops.wm.read_homefile(use_empty=True)
