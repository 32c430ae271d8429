"""Registration benchmark (``make bench-nricp``): cheburashka rest onto four re-meshed
poses with 12 farthest-point landmarks; ours beside trimesh's ``nricp_amberg``.

Ground-truth RMSE: registered vertex i against the true pose's vertex i, as % of the
rest pose's bounding-box diagonal. Surface distance: to the re-meshed target. One small
registration runs first, so the table's times do not include loading the libraries.

``--memory``: the rest pose and poses-2/05 subdivided twice (106k vertices, the target keeps
the subdivided connectivity), registered alone in this process; prints its peak memory.
"""

import pathlib
import resource
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from core.nricp import register_nricp  # noqa: E402
from registration_cases import farthest_points, ground_truth_rmse, registration_case  # noqa: E402

FOLDER = ROOT.parent / "shared" / "data" / "cheburashka"
POSES = ["poses-1_cheburashka-1", "poses-2_cheburashka-01", "poses-2_cheburashka-05", "poses-2_cheburashka-09"]


def trimesh_amberg(Vs, Fs, Vt, Ft, landmarks):
    import trimesh
    from trimesh import registration

    source = trimesh.Trimesh(Vs, Fs, process=False)
    target = trimesh.Trimesh(Vt, Ft, process=False)
    pairs = np.asarray(landmarks)
    return registration.nricp_amberg(source, target, source_landmarks=pairs[:, 0], target_positions=Vt[pairs[:, 1]])


def surface_distance(V, Vt, Ft):
    import igl

    return np.sqrt(igl.point_mesh_squared_distance(V, Vt, Ft)[0])


def memory_case():
    import igl

    # the same connectivity both sides: no re-meshed target is needed (nor pymeshlab in this process)
    Vs, Fs = igl.read_triangle_mesh(str(FOLDER / "cheburashka_rest.obj"))
    truth, _ = igl.read_triangle_mesh(str(FOLDER / "poses-2_cheburashka-05.obj"))
    V, F = igl.upsample(Vs, Fs.astype(np.int64), 2)
    T, _ = igl.upsample(truth, Fs.astype(np.int64), 2)  # the same subdivision: vertex i matches vertex i
    start = time.perf_counter()
    result = register_nricp(V, F, T, F, [(i, i) for i in farthest_points(Vs, 12)])
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
    error = 100 * ground_truth_rmse(result.vertices, T, V)
    print(f"{len(V):,} + {len(T):,} vertices: ground-truth RMSE {error:.3f} %, {seconds:.1f} s, "
          f"peak memory {peak:.2f} GB (target <= 6 GB) -> {'met' if peak <= 6 else 'MISSED'}")


def main():
    if not FOLDER.exists():
        sys.exit(f"needs {FOLDER}")
    if "--memory" in sys.argv:
        return memory_case()
    import igl
    from core.procedural import tentacle_character

    V0, V1, F = tentacle_character(40.0, rings=20, segments=10)
    register_nricp(V0, F, V1, F, [(i, i) for i in (0, 50, 120, len(V0) - 1)])  # loads the libraries

    rows = []
    print(f"{'pose':24s} {'method':12s} {'gt rmse %':>10s} {'mean dist %':>12s} {'max dist %':>11s} {'time s':>8s}")
    for pose in POSES:
        Vs, Fs, Vt, Ft, landmarks, truth = registration_case(FOLDER, pose)
        diagonal = igl.bounding_box_diagonal(Vs)
        for method in ("E-StopMotion", "trimesh"):
            start = time.perf_counter()
            if method == "trimesh":
                V = trimesh_amberg(Vs, Fs, Vt, Ft, landmarks)
            else:
                V = register_nricp(Vs, Fs, Vt, Ft, landmarks).vertices
            seconds = time.perf_counter() - start
            d = surface_distance(V, Vt, Ft) / diagonal * 100
            error = 100 * ground_truth_rmse(V, truth, Vs)
            rows.append((pose, method, error, seconds))
            print(f"{pose:24s} {method:12s} {error:10.3f} {d.mean():12.4f} {d.max():11.4f} {seconds:8.2f}", flush=True)
    ours = [r for r in rows if r[1] == "E-StopMotion"]
    theirs = [r for r in rows if r[1] == "trimesh"]
    median = lambda values: float(np.median(values))
    e_ours, e_theirs = median([r[2] for r in ours]), median([r[2] for r in theirs])
    t_ours, t_theirs = median([r[3] for r in ours]), median([r[3] for r in theirs])
    print()
    print(f"median ground-truth RMSE: ours {e_ours:.3f} %, trimesh {e_theirs:.3f} % (ratio {e_ours / e_theirs:.2f})")
    print(f"median time per pair:     ours {t_ours:.2f} s, trimesh {t_theirs:.2f} s (ratio {t_ours / t_theirs:.2f})")
    print(f"target: median RMSE <= 0.8 %: {'met' if e_ours <= 0.8 else 'MISSED'}; <= 1 s per pair: "
          f"{'met' if t_ours <= 1.0 else 'MISSED'}; <= 1/3 of trimesh's error: "
          f"{'met' if e_ours <= e_theirs / 3 else 'MISSED'}, and time: {'met' if t_ours <= t_theirs / 3 else 'MISSED'}")


if __name__ == "__main__":
    main()
