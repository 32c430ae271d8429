"""Blender tests: the PyPI bpy module with the extension loaded from source."""

import pathlib
import sys

import bpy
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "scripts"))
from dev_extension import load_from_source  # noqa: E402


@pytest.fixture(scope="session")
def extension():
    return load_from_source()


@pytest.fixture(autouse=True)
def empty_file(extension):
    """Every test starts from an empty file with a fresh undo history."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield
    bpy.ops.wm.read_homefile(use_empty=True)
