"""The registration cases of issues 3 and 16, shared by the tests and scripts/bench_nricp.py:
a rest pose (cheburashka's, or the lion's pose 1) -> a pose whose target is re-meshed
(pymeshlab isotropic remeshing, so connectivity differs), 12 or 16 landmarks by
farthest-point sampling on the source, each mapped to the target vertex nearest the
ground-truth point."""

import igl
import numpy as np

from core.landmarks import farthest_points  # noqa: F401  (the cases' landmarks; tests and bench import it here)


def remeshed(V, F, edge_percent=1.0):
    import pymeshlab

    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(V, F))
    meshes.meshing_isotropic_explicit_remeshing(iterations=3, targetlen=pymeshlab.PercentageValue(edge_percent))
    mesh = meshes.current_mesh()
    return mesh.vertex_matrix().astype(np.float64), mesh.face_matrix().astype(np.int64)


def registration_case(folder, pose, landmark_count=12, rest="cheburashka_rest"):
    """(source V, source F, target V, target F, landmarks, ground truth V)."""
    Vs, Fs = igl.read_triangle_mesh(str(folder / f"{rest}.obj"))
    Vg, _ = igl.read_triangle_mesh(str(folder / f"{pose}.obj"))
    Fs = Fs.astype(np.int64)
    Vt, Ft = remeshed(Vg, Fs)
    return Vs, Fs, Vt, Ft, landmarks_at_truth(Vs, Vt, Vg, landmark_count), Vg


def landmarks_at_truth(Vs, Vt, truth, count):
    """``count`` farthest-point source vertices, each paired with the target vertex nearest its true place."""
    source = farthest_points(Vs, count)
    target = np.array([np.argmin(np.linalg.norm(Vt - truth[i], axis=1)) for i in source])
    return list(zip(source, target))


def ground_truth_rmse(V, truth, rest):
    """Correspondence error as a fraction of the rest pose's bounding-box diagonal (1.274 here)."""
    return float(np.sqrt(((V - truth) ** 2).sum(axis=1).mean()) / igl.bounding_box_diagonal(rest))
