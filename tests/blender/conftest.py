"""Blender tests: the PyPI bpy module with the extension loaded from source."""

import pathlib
import sys

import bpy
import numpy as np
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


@pytest.fixture(scope="session")
def clay_photos(tmp_path_factory, extension):
    """The clay figure photographed from two rings of 9 cameras at 1024x768 (every other camera of bench-recon's), with
    a Middlebury-style calibration file: (true vertices, faces, cameras, folder, calibration path)."""
    from core.procedural import clay_character
    from turntable_scene import cached_turntable, ring_cameras

    folder = tmp_path_factory.mktemp("clay_photos")
    V, F, colours = clay_character()
    cameras = cached_turntable(str(folder), V, F, colours, ring_cameras(1024, 768, rings=((12.0, 9), (38.0, 9))))
    calibration = folder / "clay_par.txt"
    lines = [str(len(cameras))]
    for c in cameras:
        values = np.concatenate([c["K"].ravel(), c["R"].ravel(), c["t"]])
        lines.append(pathlib.Path(c["path"]).name + " " + " ".join(f"{v:.17g}" for v in values))
    calibration.write_text("\n".join(lines) + "\n")
    return V, F, cameras, folder, calibration
