import igl
import numpy as np
import pytest

from core.metrics import distortion_report, enclosed_volume, is_closed, surface_area


def cube():
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    F = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
    return V, F


def test_cube_measures():
    V, F = cube()
    assert is_closed(F)
    assert np.isclose(surface_area(V, F), 6.0)
    assert np.isclose(enclosed_volume(V, F), 1.0)
    assert np.isclose(enclosed_volume(V, F[:, ::-1]), -1.0)
    assert not is_closed(F[:-1])
    assert not is_closed(np.vstack([F[:-1], F[-1:, ::-1]]))  # one face flipped


def test_changes_are_relative_to_the_blended_reference():
    V, F = cube()
    # source area 6, target 24 (scaled 2x): at t = 0.5 the reference area is 15, volume 4.5
    report = distortion_report([V * np.sqrt(15 / 6), V], [0.5, 0.5], V, 2 * V, F)
    assert np.allclose(report.area, [0.0, 6 / 15 - 1])
    assert np.allclose(report.volume, [(15 / 6) ** 1.5 / 4.5 - 1, 1 / 4.5 - 1])
    assert report.area_stats["max_abs"] == pytest.approx(1 - 6 / 15)


def test_report_on_open_mesh_has_no_volume():
    V, F = igl.triangulated_grid(4, 4)
    V = np.c_[V, np.zeros(len(V))]
    report = distortion_report([V * 1.1], [0.5], V, V, F)
    assert report.volume is None and report.volume_stats is None
    assert np.isclose(report.area[0], 1.21 - 1)
    assert np.isclose(report.edge_length[0], 0.1)


def test_holds_and_boil():
    from core.procedural import tentacle_character
    from core.timing import boil_displacement, boil_values, stepped_keyframes

    keys, last = stepped_keyframes(4, 1, 2, holds=[6, None, None, 4])  # hold the key poses longer
    assert keys[0] == [(1, 0.0), (7, 1.0), (9, 0.0)] and keys[2][1] == (11, 1.0) and last == 14
    V, _, F = tentacle_character(0.0, rings=20, segments=10)
    a, b = boil_displacement(V, F, 0.01, seed=3), boil_displacement(V, F, 0.01, seed=3)
    assert np.array_equal(a, b) and np.isclose(np.linalg.norm(a, axis=1).max(), 0.01)
    edges = igl.edges(F)
    # smooth: neighbours move alike (independent offsets would differ by about 1.4x their size)
    assert np.linalg.norm(a[edges[:, 0]] - a[edges[:, 1]], axis=1).mean() < 0.35 * np.linalg.norm(a, axis=1).mean()
    values = boil_values(50, seed=3)
    assert np.array_equal(values, boil_values(50, seed=3)) and values.min() >= -1 and values.max() <= 1
    assert not np.array_equal(values, boil_values(50, seed=4))
