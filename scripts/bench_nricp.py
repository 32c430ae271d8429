"""Registration benchmark (``make bench-nricp``): per family, 16 farthest-point landmarks,
re-meshed targets; ours beside trimesh's ``nricp_amberg``, and whether each pair above 2 %
was warned about. Families: cheburashka rest onto four poses; lion pose 1 onto poses 2-9
(far apart); four generated clay figures, each with the head turned 90 degrees and an arm
150 degrees up, and lying down with a leg lifted 90 degrees and an arm 120 degrees up.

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
from registration_cases import (farthest_points, ground_truth_rmse, landmarks_at_truth,  # noqa: E402
                                registration_case, remeshed)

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


FAMILIES = {  # folder, rest pose, poses: cheburashka close to its rest pose, the lion far from it
    "cheburashka": (FOLDER, "cheburashka_rest", POSES),
    "lion": (FOLDER.parent / "lion", "1", [str(k) for k in range(2, 10)]),
    "generated": (None, None, [(build, seed, pose) for build, seed in
                               (("biped", 0), ("stocky", 1), ("long_ears", 2), ("arm_on_body", 3))
                               for pose in ({"arm": 150, "head": 90}, {"arm": 120, "leg": 90, "lie": 90})]),
}
LANDMARKS = 16


def generated_case(build, seed, pose):
    """A clay figure of the reconstruction benchmark, skinned and posed far from its rest pose:
    the truth is known per vertex. The same case form as ``registration_case``."""
    from core.procedural import figure_poses

    (V0, V1), F, _ = figure_poses(build, "plain", seed, ({}, pose), resolution=64)
    Vt, Ft = remeshed(V1, F)
    return V0, F, Vt, Ft, landmarks_at_truth(V0, Vt, V1, LANDMARKS), V1


def main():
    if not FOLDER.exists():
        sys.exit(f"needs {FOLDER}")
    if "--memory" in sys.argv:
        return memory_case()
    import igl
    from core.procedural import tentacle_character

    V0, V1, F = tentacle_character(40.0, rings=20, segments=10)
    register_nricp(V0, F, V1, F, [(i, i) for i in (0, 50, 120, len(V0) - 1)])  # loads the libraries

    print(f"{LANDMARKS} farthest-point landmarks, re-meshed targets; ground-truth RMSE and distance in % of the diagonal")
    print(f"{'pose':44s} {'method':12s} {'gt rmse %':>10s} {'mean dist %':>12s} {'time s':>8s}  warnings")
    summary = []
    for family, (folder, rest, poses) in FAMILIES.items():
        rows = []
        for pose in poses:
            if folder is None:
                Vs, Fs, Vt, Ft, landmarks, truth = generated_case(*pose)
                build, _, moves = pose
                pose = build + " " + ",".join(f"{k}{v}" for k, v in moves.items())
            else:
                Vs, Fs, Vt, Ft, landmarks, truth = registration_case(folder, pose, LANDMARKS, rest=rest)
            diagonal = igl.bounding_box_diagonal(Vs)
            for method in ("E-StopMotion", "trimesh"):
                start = time.perf_counter()
                warned = ""
                if method == "trimesh":
                    V = trimesh_amberg(Vs, Fs, Vt, Ft, landmarks)
                else:
                    result = register_nricp(Vs, Fs, Vt, Ft, landmarks)
                    V = result.vertices
                    doubts = [w for w in result.warnings if "looks wrong" in w]
                    warned = f"{len(doubts)} region(s)" if doubts else "none"
                seconds = time.perf_counter() - start
                d = surface_distance(V, Vt, Ft) / diagonal * 100
                error = 100 * ground_truth_rmse(V, truth, Vs)
                rows.append((pose, method, error, seconds, warned))
                print(f"{family + ' ' + pose:44s} {method:12s} {error:10.3f} {d.mean():12.4f} {seconds:8.2f}  {warned}",
                      flush=True)
        summary.append((family, rows))
    print()
    print(f"{'family':12s} {'ours: median':>13s} {'worst':>7s} {'trimesh: median':>16s} {'worst':>7s} "
          f"{'time/pair':>10s} {'pairs worse than trimesh':>25s} {'pairs > 2 % unwarned':>21s}")
    met = True
    for family, rows in summary:
        ours = [r for r in rows if r[1] == "E-StopMotion"]
        theirs = [r for r in rows if r[1] == "trimesh"]
        e_ours, e_theirs = [r[2] for r in ours], [r[2] for r in theirs]
        worse = sum(a > b for a, b in zip(e_ours, e_theirs))
        silent = sum(r[2] > 2.0 and r[4] == "none" for r in ours)
        seconds = float(np.median([r[3] for r in ours]))
        print(f"{family:12s} {np.median(e_ours):12.3f}% {max(e_ours):6.2f}% {np.median(e_theirs):15.3f}% "
              f"{max(e_theirs):6.2f}% {seconds:9.2f}s {worse:25d} {silent:21d}")
        met &= np.median(e_ours) <= 0.8 and max(e_ours) <= 2.0 and worse == 0 and seconds <= 1.0 and silent == 0
    print(f"targets (median <= 0.8 %, worst <= 2 %, never worse than trimesh, <= 1 s per pair, every pair above 2 % "
          f"warned) on every family: {'met' if met else 'MISSED'}")


if __name__ == "__main__":
    main()
