"""Shared fixtures. The repository root is the extension package, so core tests
import ``core`` as a top-level package and never touch bpy; Blender tests (in
tests/blender/) load the whole extension from source or from the built zip."""

import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from shared_data import require_shared  # noqa: E402


@pytest.fixture(scope="session")
def cheburashka():
    """Loader for the cheburashka poses: ``cheburashka('rest')`` -> (V, F)."""
    import igl

    folder = require_shared("cheburashka")

    def load(name):
        file = folder / ("cheburashka_rest.obj" if name == "rest" else f"{name}.obj")
        V, F = igl.read_triangle_mesh(str(file))
        return V.astype("float64"), F.astype("int64")

    return load


def pytest_configure(config):
    config.addinivalue_line("markers", "one_line: pure numpy/pycolmap work whose result does not depend on the "
                                       "Blender line (Blender may render its photos): run on the Blender 5.2 line "
                                       "(Python 3.13) only")


def pytest_collection_modifyitems(config, items):
    if sys.version_info >= (3, 13):
        return
    skip = pytest.mark.skip(reason="pure numpy/pycolmap, the same on both lines: run on the Blender 5.2 line")
    for item in items:
        if "one_line" in item.keywords:
            item.add_marker(skip)


_exit_status = 0


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    # The PyPI bpy 4.5 module can deadlock in its exit handlers (a worker
    # thread's condition variable is destroyed while waited on). Everything is
    # reported by now, so leave without running them.
    if "bpy" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status)
