"""Photos to key-pose meshes, against the ground truth of the clay figure rendered by Blender."""

import os

import bpy
import igl
import numpy as np
import pytest

from core.meshcheck import bounding_box_diagonal
from core.metrics import compare_surfaces
from core.reconstruct import ReconstructionOptions, reconstruct


def camera_centres(cameras):
    return np.array([-c["R"].T @ c["t"] for c in cameras])


def test_stereo_recovers_the_hollows_the_visual_hull_misses(clay_photos):
    V, F, cameras, _, _ = clay_photos
    diagonal = bounding_box_diagonal(V)
    paths = [c["path"] for c in cameras]
    scores = {}
    for stereo in (False, True):
        options = ReconstructionOptions(mode="CALIBRATED", stereo=stereo)
        result = reconstruct(paths, cameras, options)
        scores[stereo] = compare_surfaces(result.vertices, result.faces, V, F, 0.003 * diagonal, samples=100_000)
    hull, stereo = scores[False], scores[True]
    print(f"hull {100 * hull.chamfer / diagonal:.3f} % F {hull.f_score:.3f}; "
          f"stereo {100 * stereo.chamfer / diagonal:.3f} % F {stereo.f_score:.3f}")
    # measured: hull 0.20 %, F 0.91; stereo 0.15 %, F 0.97 (truth against itself: 0.15 %, F 0.96 at 100k samples)
    assert stereo.chamfer < 0.85 * hull.chamfer and stereo.f_score > hull.f_score + 0.03
    assert result.registered == result.total == len(cameras) and result.reprojection_error == 0.0
    assert result.vertex_colors.shape == result.vertices.shape


def test_free_capture_solves_cameras_from_the_photos(clay_photos):
    V, F, cameras, _, _ = clay_photos
    diagonal = bounding_box_diagonal(V)
    result = reconstruct([c["path"] for c in cameras], None, ReconstructionOptions(mode="TURNTABLE", photos_per_turn=18,
                                                                                  stereo=False))
    assert result.registered == len(cameras) and result.reprojection_error < 1.0 and not result.warnings
    truth = {c["path"]: c for c in cameras}
    solved = camera_centres(result.cameras)
    true = camera_centres([truth[c["path"]] for c in result.cameras])
    s, R, t = igl.procrustes(solved, true, True, False)  # the photos fix the figure only up to a similarity
    error = np.linalg.norm(s * solved @ R + t - true, axis=1)
    print(f"camera centres {100 * error.mean() / diagonal:.3f} % of the diagonal")
    assert error.max() < 0.01 * diagonal
    score = compare_surfaces(s * result.vertices @ R + t, result.faces, V, F, 0.003 * diagonal, samples=100_000)
    print(f"hull from solved cameras {100 * score.chamfer / diagonal:.3f} % F {score.f_score:.3f}")
    assert score.chamfer < 0.006 * diagonal
