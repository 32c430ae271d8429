"""Cleaning scans into watertight key-pose meshes (pymeshlab), fuzzed with broken input."""

import igl
import numpy as np
import pytest

from core.cleanup import clean_mesh, mesh_report, transfer_colours
from core.errors import EStopError
from core.meshcheck import bounding_box_diagonal
from core.metrics import enclosed_volume, surface_samples
from core.procedural import clay_character, tentacle_character
from core.scan_files import read_scan
from shared_data import require_shared


def damaged_scan():
    """The tentacle figure with what scans come with: a hole, a fin, a floating crumb,
    unreferenced duplicate vertices and a degenerate face."""
    V, _, F = tentacle_character(120.0, rings=40, segments=16)
    fin_tip = V[F[100, 0]] + [0.0, 0.0, 0.3]
    crumb = np.array([[5, 5, 5], [5.1, 5, 5], [5, 5.1, 5], [5, 5, 5.1]])
    W = np.vstack([V, V[:5], [fin_tip], crumb])
    fin = [[F[100, 0], F[100, 1], len(V) + 5]]
    crumb_faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]) + len(V) + 6
    G = np.vstack([F[20:], fin, crumb_faces, [[F[0, 0], F[0, 0], F[0, 1]]]])
    return V, F, W, G


def test_a_damaged_scan_becomes_one_watertight_manifold_at_the_target_count():
    V, F, W, G = damaged_scan()
    Vc, Fc, report = clean_mesh(W, G, 3000)
    before, after = report.before, report.after
    assert before.boundary_edges > 0 and before.non_manifold_edges > 0 and before.components > 1
    assert not before.watertight
    assert after.watertight and after.components == 1 and after.genus == 0
    assert after.non_manifold_edges == after.non_manifold_vertices == 0
    assert after.faces == len(Fc) and abs(len(Fc) - 3000) <= 30
    assert mesh_report(Vc, Fc).watertight
    # still the same figure: every cleaned vertex lies on the original surface (the filled hole nearly)
    distance = np.sqrt(igl.point_mesh_squared_distance(Vc, V, F)[0])
    assert distance.max() < 0.01 * bounding_box_diagonal(V)


def test_too_little_to_clean_says_so():
    with pytest.raises(EStopError, match="only 1 usable faces"):
        clean_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], 3000)
    with pytest.raises(EStopError, match="at least 100"):
        clean_mesh(*tentacle_character(rings=12, segments=8)[::2], 10)
    with pytest.raises(EStopError, match="no vertices"):
        clean_mesh(np.zeros((0, 3)), np.zeros((0, 3), int), 3000)


def test_a_target_the_scan_cannot_support_and_a_triangle_soup_say_so():
    V, _, F = tentacle_character(rings=12, segments=8)
    with pytest.raises(EStopError, match=f"A target of 10,000,000 faces is more than this scan of {len(F):,} faces"):
        clean_mesh(V, F, 10_000_000)
    rng = np.random.default_rng(1)
    soup = rng.normal(size=(300, 3))[:, None, :] + 0.01 * rng.normal(size=(300, 3, 3))  # 300 loose triangles
    with pytest.raises(EStopError, match="falls apart into 300 pieces"):
        clean_mesh(soup.reshape(-1, 3), np.arange(900).reshape(-1, 3), 3000)
    steps = []
    with pytest.raises(EStopError, match="Cleaning cancelled"):
        clean_mesh(V, F, 2000, progress=lambda fraction, message: steps.append(message) or len(steps) < 2)
    assert steps == ["Cleaning: repairing", "Cleaning: closing holes"]


def test_real_scan_to_the_papers_face_count():
    folder = require_shared("cheburashka")
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(folder / "cheburashka_rest.obj"))
    V, F = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    Vc, Fc, report = clean_mesh(V, F, 5000)
    assert report.after.watertight and report.after.components == 1 and len(Fc) == 5000
    there = np.sqrt(igl.point_mesh_squared_distance(Vc, V, F)[0])
    back = np.sqrt(igl.point_mesh_squared_distance(V, Vc, Fc)[0])
    assert max(there.max(), back.max()) < 0.01 * bounding_box_diagonal(V)  # measured: 0.4 %
    assert abs(enclosed_volume(Vc, Fc) / enclosed_volume(V, F) - 1) < 0.005  # measured: +0.18 % (-1.1 % on the corners)


def test_the_cleaned_surface_lies_on_the_scan_not_inside_it():
    # Remeshing puts the corners on the scan and the faces between them inside wherever it is
    # convex: 1000 faces of the tentacle figure were 2.8 % short in volume, every point inside.
    V, _, F = tentacle_character(120.0, rings=40, segments=16)
    Vc, Fc, _ = clean_mesh(V, F, 1000)
    assert abs(enclosed_volume(Vc, Fc) / enclosed_volume(V, F) - 1) < 0.01  # measured: +0.41 %
    points = surface_samples(Vc, Fc, 50_000)
    off = igl.signed_distance(points, V, F)[0]
    assert abs(off.mean()) < 0.5 * np.abs(off).mean()  # measured: 0.32 (0.99, all inside, on the corners)
    assert np.abs(off).mean() < 0.0006 * bounding_box_diagonal(V)  # measured: 0.042 % (0.084 %)


def test_scans_load_with_their_colours_and_colours_survive_remeshing(tmp_path):
    import pymeshlab

    V, F, colours = clay_character(resolution=48)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32),
                               v_color_matrix=np.concatenate([colours, np.ones((len(V), 1))], axis=1)))
    ms.save_current_mesh(str(tmp_path / "scan.ply"))
    Vl, Fl, Cl = read_scan(tmp_path / "scan.ply")
    assert Vl.shape == V.shape and len(Fl) == len(F)
    assert np.abs(Cl - colours).max() < 1 / 255 + 1e-6  # 8-bit colours in the file
    Vc, Fc, _ = clean_mesh(Vl, Fl, 2000)
    moved = transfer_colours(Vc, Vl, Fl, Cl)
    nearest = Cl[np.argmin(((Vc[:, None] - Vl[None]) ** 2).sum(axis=2), axis=1)]
    assert np.median(np.abs(moved - nearest)) < 0.05
    (tmp_path / "broken.ply").write_text("ply\nnot really\n")
    with pytest.raises(EStopError, match="'broken.ply' is not a readable PLY file"):
        read_scan(tmp_path / "broken.ply")
