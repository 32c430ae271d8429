"""Photo reconstruction (``make bench-recon``).

(0) The booth family: six procedural clay figures of different builds (core.procedural.CLAY_FAMILY:
plain clay with faint noise, one painted, one with dark paint; each with a mouth, eye sockets and a
pocket no silhouette shows) photographed on a turntable in a white booth by Cycles (soft shadows,
exposure and white balance drifting): per figure and mode (Calibrated, Turntable with its known
steps, Free with the figure on the printed mat) the hull and the stereo, beside the hull carved
from the figure's exact silhouettes, Chamfer and F@0.3 % above the ground, the junk share of the
area and the time (renders cached in .cache/renders); then the issue's targets, worst beside median.
The truth against itself (the sampling's floor) and with its hollows filled show what the hollows
are worth: on plain clay all of stereo's gain over the hull must come from them.
(0b) The same figures photographed with 12, 24 and 36 photos: more photos must not make the
hull or the stereo worse (Chamfer within 2 % of the best of fewer photos).
(1) The clay figure (open mouth, eye sockets, belly pocket: hollows no silhouette shows), rendered
by Blender from two rings of 18 cameras at 1024x768: Chamfer distance and F-score at 0.3 % of the
diagonal against the true mesh, in Free and Turntable capture (cameras solved from the photos; the
result is brought into the truth's frame by the similarity between solved and true camera centres,
then a few scaled ICP steps) and with the true cameras, each beside the visual hull alone.
(2) Middlebury dinoSparseRing and templeSparseRing with their cameras: reconstruct from 8, 12 and
16 of the photos, project the mesh into all 16 views and compare with their silhouettes (the
dataset's threshold of 0.19, closed by 10 px, inside its published bounding box: see
core.metrics.middlebury_silhouette): more photos must not make it worse.

(3) with --memory, alone: peak memory of a Turntable reconstruction from 60 photos at 2 MP.

    python scripts/bench_recon.py [--quick | --memory]    # with the bpy module (it renders the photos)
"""

import os
import pathlib
import sys
import tempfile
import time

import bpy  # noqa: F401  (first: the renders)
import igl
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "scripts")]

from core.camera import read_middlebury_cameras  # noqa: E402
from core.cleanup import clean_mesh  # noqa: E402
from core.meshcheck import bounding_box_diagonal  # noqa: E402
from core.metrics import compare_surfaces, middlebury_box, middlebury_view_ious, surface_samples  # noqa: E402
from core.procedural import CLAY_FAMILY, clay_character, clay_figure  # noqa: E402
from core.errors import EStopError  # noqa: E402
from core.reconstruct import ReconstructionOptions, reconstruct  # noqa: E402
from booth_scene import booth_photos, exact_masks  # noqa: E402
from turntable_scene import render_turntable, ring_cameras  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "middlebury"
MODE_NAMES = {"CALIBRATED": "CALIBRATED", "TURNTABLE": "TURNTABLE", "FREE": "FREE+MAT"}


def centres(cameras):
    return np.array([-c["R"].T @ c["t"] for c in cameras])


def true_centres_for(solved_cameras, true_cameras):
    """The true camera centres, in the order of the solved cameras (matched by photo)."""
    truth = {c["path"]: c for c in true_cameras}
    return centres([truth[c["path"]] for c in solved_cameras])


def into_truth_frame(result, true_cameras, V, F):
    return similarity_to_truth(centres(result.cameras), true_centres_for(result.cameras, true_cameras), result.vertices,
                               result.faces, V, F)[0]


def into_truth_frames(results, true_cameras, V, F):
    """Solved-camera results of one capture (its hull, its stereo) in the truth's frame. Results on
    the same cameras share one similarity, fitted to all their surfaces at once, so that a different
    last fit does not pass for a different surface (a solved result stands at its own mesh's base:
    the same cameras come back shifted)."""
    first = centres(results[0].cameras)
    shifts = []
    for result in results:
        solved = centres(result.cameras)
        shift = (first - solved).mean(axis=0) if solved.shape == first.shape else None
        if shift is None or not np.allclose(solved + shift, first, atol=1e-9 * np.abs(first).max()):
            return [into_truth_frame(r, true_cameras, V, F) for r in results]
        shifts.append(shift)
    starts = np.cumsum([0] + [len(r.vertices) for r in results])
    X = np.vstack([r.vertices + shift for r, shift in zip(results, shifts)])
    faces = np.vstack([r.faces + start for r, start in zip(results, starts)])
    s, R, t = similarity_to_truth(first, true_centres_for(results[0].cameras, true_cameras), X, faces, V, F)[1]
    return [s * (r.vertices + shift) @ R + t for r, shift in zip(results, shifts)]


def similarity_to_truth(solved_centres, true_centres, X, F, V_true, F_true):
    """A reconstruction ``(X, F)`` in the truth's frame, and the similarity ``(s, R, t)`` that took
    it there (x -> s x R + t): its cameras onto the true ones, then, as the similarity is not
    observable from photos, its last bit fitted to the true surface."""
    s, R, t = igl.procrustes(solved_centres, true_centres, True, False)
    X = s * X @ R + t
    P = surface_samples(X, F, 20000)
    for _ in range(10):
        d2, _, closest = igl.point_mesh_squared_distance(P, V_true, F_true)
        keep = d2 <= np.percentile(d2, 90)
        s2, R2, t2 = igl.procrustes(P[keep], closest[keep], True, False)
        P, X = s2 * P @ R2 + t2, s2 * X @ R2 + t2
        s, R, t = s * s2, R @ R2, s2 * t @ R2 + t2
    return X, (s, R, t)


def synthetic(width, height, rings):
    V, F, colours = clay_character()
    diagonal = bounding_box_diagonal(V)
    folder = tempfile.mkdtemp(prefix="estop_bench_recon_")
    cameras = render_turntable(folder, V, F, colours, ring_cameras(width, height, rings=rings))
    floor = compare_surfaces(V, F, V, F, 0.003 * diagonal)
    print(f"(1) clay figure, {len(cameras)} photos at {width}x{height}; truth against itself: "
          f"Chamfer {100 * floor.chamfer / diagonal:.3f} %, F {floor.f_score:.3f}")
    print(f"{'capture':11s} {'method':12s} {'Chamfer %':>9s} {'F@0.3%':>7s} {'cameras':>8s} {'time s':>7s}  cleaned")
    rows = {}
    for mode in ("FREE", "TURNTABLE", "CALIBRATED"):
        for stereo in (False, True):
            options = ReconstructionOptions(mode=mode, photos_per_turn=rings[0][1], stereo=stereo)
            start = time.perf_counter()
            result = reconstruct([c["path"] for c in cameras], cameras if mode == "CALIBRATED" else None, options)
            elapsed = time.perf_counter() - start
            X = result.vertices if mode == "CALIBRATED" else into_truth_frame(result, cameras, V, F)
            score = compare_surfaces(X, result.faces, V, F, 0.003 * diagonal)
            _, Fc, report = clean_mesh(X, result.faces, 5000)
            cleaned = "watertight 2-manifold" if report.after.watertight else "NOT watertight"
            method = "stereo" if stereo else "visual hull"
            print(f"{mode:11s} {method:12s} {100 * score.chamfer / diagonal:9.3f} {score.f_score:7.3f} "
                  f"{result.registered:>3d}/{result.total:<4d} {elapsed:7.1f}  {cleaned}, {len(Fc)} faces", flush=True)
            rows[mode, stereo] = (score.chamfer / diagonal, score.f_score, elapsed)
    return rows


def score_figure(result_vertices, result_faces, V, F):
    """Chamfer and F@0.3 % of the part above the ground (1 % of the diagonal up: the ground cut
    closes the soles), and the junk: the share of the result's area within 5 % of the diagonal of
    the ground and 0.9 % or more off the figure (the turntable and its shadows)."""
    diagonal = bounding_box_diagonal(V)
    score = compare_surfaces(result_vertices, result_faces, V, F, 0.003 * diagonal, above=0.01 * diagonal,
                             ground_band=0.05 * diagonal)
    return 100 * score.chamfer / diagonal, score.f_score, 100 * score.junk


def cut_away(result_vertices, result_faces, V, F, samples=250_000):
    """The share (%) of the true surface above the ground that lies outside the result by more than
    F's threshold (0.3 % of the diagonal). For the hull, what the silhouettes cut away, which no
    depth map wins back (stereo only carves): on the painted figure at 1 MP 1.0 % of the truth,
    pale paint at the outline taken for a faint shadow, against 0 % with the exact silhouettes.
    Stereo's share above its hull's is what it carved too deep (mostly on the quadruped's face:
    0.01 -> 0.23 % at 480x360, its Chamfer 0.145 -> 0.146 %)."""
    diagonal = bounding_box_diagonal(V)
    truth = surface_samples(V, F, samples, 1)
    truth = truth[truth[:, 2] > 0.01 * diagonal]
    outside = igl.signed_distance(truth, np.asarray(result_vertices, dtype=np.float64),
                                  np.asarray(result_faces, dtype=np.int64))[0]
    return 100 * float((outside > 0.003 * diagonal).mean())


def booth_family(width, height, rings, figures=CLAY_FAMILY, modes=("CALIBRATED",), seed=0):
    """Each figure of the family photographed in the booth: per mode the hull and the stereo, beside
    the hull carved from the exact silhouettes of the same photos."""
    print(f"(0) booth family: {len(figures)} figures, {sum(n for _, n in rings)} photos at {width}x{height}, "
          "Cycles; Chamfer % / F@0.3 % above the ground, junk % of the area, cut %: the truth's share outside "
          "the result by more than F's threshold")
    print(f"{'figure':24s} {'mode':11s} {'method':12s} {'Chamfer %':>9s} {'F@0.3%':>7s} {'junk %':>7s} {'cut %':>6s} "
          f"{'time s':>7s}")
    rows = []
    for build, surface in figures:
        V, F, colours = clay_figure(build, surface, seed)
        cameras = booth_photos(V, F, colours, width, height, rings, seed=seed)
        # Free capture of a plain figure needs the printed mat under it (SIFT finds too little on clay)
        on_mat = booth_photos(V, F, colours, width, height, rings, seed=seed, mat=True) if "FREE" in modes else None
        name = f"{build}/{surface}"
        # what the hollows are worth: the truth against itself (the sampling's floor) and with them filled
        for method, (Vr, Fr) in (("truth", (V, F)), ("hollows filled", clay_figure(build, surface, seed, hollows=False)[:2])):
            chamfer, f, junk = score_figure(Vr, Fr, V, F)
            print(f"{name:24s} {'':11s} {method:14s} {chamfer:7.3f} {f:7.3f} {junk:7.2f}", flush=True)
            rows.append((name, "", method, chamfer, f, junk, 0.0))
        runs = [("CALIBRATED", ["exact hull"], exact_masks(cameras))]
        runs += [(mode, ["visual hull", "stereo"], None) for mode in modes]
        for mode, methods, masks in runs:
            shots = on_mat if mode == "FREE" else cameras
            paths = [c["path"] for c in shots]
            done = []
            for method in methods:
                options = ReconstructionOptions(mode=mode, photos_per_turn=rings[0][1], stereo=method == "stereo")
                start = time.perf_counter()
                try:
                    result = reconstruct(paths, shots if mode == "CALIBRATED" else None, options, masks=masks)
                except EStopError as error:
                    print(f"{name:24s} {MODE_NAMES[mode]:11s} {method:12s} failed: {error}", flush=True)
                    rows.append((name, mode, method, np.inf, 0.0, np.inf, time.perf_counter() - start))
                    continue
                done.append((method, result, time.perf_counter() - start))
            if not done:
                continue
            results = [result for _, result, _ in done]
            placed = [r.vertices for r in results] if mode == "CALIBRATED" else into_truth_frames(results, shots, V, F)
            for (method, result, elapsed), X in zip(done, placed):
                chamfer, f, junk = score_figure(X, result.faces, V, F)
                cut = cut_away(X, result.faces, V, F)
                print(f"{name:24s} {MODE_NAMES[mode]:11s} {method:12s} {chamfer:9.3f} {f:7.3f} {junk:7.2f} {cut:6.2f} "
                      f"{elapsed:7.1f}", flush=True)
                rows.append((name, mode, method, chamfer, f, junk, elapsed))
    return rows


def family_targets(rows):
    """Issue 12's targets on every figure of the family, each with its worst case beside the median."""
    chamfer = {(name, mode, method): c for name, mode, method, c, *_ in rows}
    names = sorted({name for name, *_ in rows})
    modes = sorted({mode for _, mode, *_ in rows if mode}, key=list(MODE_NAMES).index)

    def line(target, values, limit):
        if not values:
            return
        worst = max(values, key=values.get)
        print(f"target: {target}: median {np.median(list(values.values())):.3f}, worst {values[worst]:.3f} "
              f"({' '.join(worst)}) -> {'met' if round(values[worst], 3) <= limit else 'MISSED'}")

    line("our hull within 5 % of the exact-silhouette hull (ratio)", {
        (n,): chamfer[n, "CALIBRATED", "visual hull"] / chamfer[n, "CALIBRATED", "exact hull"] for n in names}, 1.05)
    for mode in modes:
        line(f"{MODE_NAMES[mode]} stereo <= hull (ratio)", {
            (n,): chamfer[n, mode, "stereo"] / chamfer[n, mode, "visual hull"] for n in names}, 1.0)
        if mode != "CALIBRATED":
            line(f"{MODE_NAMES[mode]} within 10 % of Calibrated (ratio)", {
                (n, m): chamfer[n, mode, m] / chamfer[n, "CALIBRATED", m] for n in names
                for m in ("visual hull", "stereo")}, 1.1)
    plain = [n for n in names if n.endswith("/plain")]
    line("plain clay: Calibrated stereo 10 % below the exact-silhouette hull (ratio <= 0.9)", {
        (n,): chamfer[n, "CALIBRATED", "stereo"] / chamfer[n, "CALIBRATED", "exact hull"] for n in plain}, 0.9)
    painted = {(n, MODE_NAMES[mode]): (c, f) for n, mode, method, c, f, *_ in rows
               if method == "stereo" and n.endswith("/painted")}
    line("painted: stereo Chamfer % <= 0.15", {k: c for k, (c, _) in painted.items()}, 0.15)
    line("painted: stereo 1 - F <= 0.05", {k: 1 - f for k, (_, f) in painted.items()}, 0.05)
    line("junk <= 2 % of the area", {(n, MODE_NAMES[mode], method): junk for n, mode, method, _, _, junk, _ in rows
                                     if method in ("visual hull", "stereo")}, 2.0)
    # the most stereo can win on plain clay is the hollows' share of the exact hull's Chamfer
    print("plain clay: the hollows' share of the exact-silhouette hull's Chamfer (the truth with them filled, less "
          "the truth against itself), which is all the 10 % must come from: " + ", ".join(
              f"{n} {100 * (chamfer[n, '', 'hollows filled'] - chamfer[n, '', 'truth']) / chamfer[n, 'CALIBRATED', 'exact hull']:.0f} %"
              for n in plain))


def photo_counts(width, height, counts=(12, 24, 36), figures=CLAY_FAMILY, seed=0):
    """Each figure photographed with 12, 24 and 36 photos (two rings, 15 and 40 degrees, half of
    them each), its Calibrated hull and stereo: adding photos must not make them worse."""
    print(f"(0b) photo counts: {', '.join(map(str, counts))} photos at {width}x{height} in two rings, Calibrated; "
          "Chamfer % / F@0.3 % above the ground, junk % of the area")
    print(f"{'figure':24s} {'photos':>6s} {'method':12s} {'Chamfer %':>9s} {'F@0.3%':>7s} {'junk %':>7s} "
          f"{'time s':>7s}")
    chamfers = {}
    for build, surface in figures:
        V, F, colours = clay_figure(build, surface, seed)
        name = f"{build}/{surface}"
        for count in counts:
            cameras = booth_photos(V, F, colours, width, height, ((15.0, count // 2), (40.0, count // 2)), seed=seed)
            for method in ("visual hull", "stereo"):
                start = time.perf_counter()
                result = reconstruct([c["path"] for c in cameras], cameras,
                                     ReconstructionOptions(mode="CALIBRATED", stereo=method == "stereo"))
                elapsed = time.perf_counter() - start
                chamfer, f, junk = score_figure(result.vertices, result.faces, V, F)
                print(f"{name:24s} {count:6d} {method:12s} {chamfer:9.3f} {f:7.3f} {junk:7.2f} {elapsed:7.1f}",
                      flush=True)
                chamfers.setdefault((name, method), []).append(chamfer)
    for method in ("visual hull", "stereo"):
        # a count's loss: how far its Chamfer is above the best of the fewer photos before it
        losses = {name: max(0.0, *(c[k] / min(c[:k]) - 1 for k in range(1, len(c))))
                  for (name, m), c in chamfers.items() if m == method}
        name = max(losses, key=losses.get)
        print(f"target {method}: more photos lose at most 2 % Chamfer: median "
              f"{100 * np.median(list(losses.values())):.1f} %, worst {100 * losses[name]:.1f} % ({name}) -> "
              f"{'met' if losses[name] <= 0.02 else 'MISSED'}")


def middlebury():
    print("(2) Middlebury rings with their cameras: 8, 12 and 16 photos in (evenly spread), the mesh's "
          "silhouette IoU in all 16 views")
    print(f"{'set':18s} {'photos':>6s} {'method':18s} {'IoU mean':>8s} {'IoU min':>8s} {'time s':>7s}")
    for name, par in (("dinoSparseRing", "dinoSR_par.txt"), ("templeSparseRing", "templeSR_par.txt")):
        if not (SHARED / name).exists():
            print(f"{name}: ../shared/data missing")
            continue
        cameras = read_middlebury_cameras(SHARED / name / par)
        box = middlebury_box(SHARED / name / "README.txt")
        scores = {}
        for count in (8, 12, 16):
            seen = [cameras[i] for i in np.round(np.linspace(0, len(cameras), count, endpoint=False)).astype(int)]
            for method, settings in (("visual hull", dict(stereo=False)),
                                     ("hull, all carve", dict(stereo=False, hull_dissent=0.0)),
                                     ("stereo", dict(stereo=True))):
                start = time.perf_counter()
                options = ReconstructionOptions(mode="CALIBRATED", silhouette_threshold=0.19, **settings)
                result = reconstruct([c["path"] for c in seen], seen, options)
                elapsed = time.perf_counter() - start
                Vc, Fc, _ = clean_mesh(result.vertices, result.faces, 5000)
                ious = middlebury_view_ious(Vc, Fc, cameras, box)
                print(f"{name:18s} {count:6d} {method:18s} {np.mean(ious):8.4f} {np.min(ious):8.4f} {elapsed:7.1f}",
                      flush=True)
                scores.setdefault(method, []).append(np.mean(ious))
        for method, ious in scores.items():
            drop = max(max(ious[:k]) - ious[k] for k in range(1, len(ious)))
            print(f"target {name} {method}: more photos lose at most 0.003 IoU: {drop:.4f} -> "
                  f"{'met' if drop <= 0.003 else 'MISSED'}")


def memory(count=60, width=1632, height=1224):
    """Peak memory of a Turntable reconstruction with stereo from 60 photos at 2 MP."""
    import resource

    V, F, colours = clay_character()
    folder = tempfile.mkdtemp(prefix="estop_bench_memory_")
    cameras = render_turntable(folder, V, F, colours, ring_cameras(width, height, rings=((12.0, 30), (38.0, 30))))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
    start = time.perf_counter()
    result = reconstruct([c["path"] for c in cameras], None,
                         ReconstructionOptions(mode="TURNTABLE", photos_per_turn=30))
    elapsed = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
    print(f"(3) {count} photos at {width}x{height} ({width * height / 1e6:.1f} MP), Turntable with stereo: "
          f"{result.registered}/{result.total} cameras, {elapsed:.0f} s, peak memory of the whole benchmark "
          f"process {peak:.2f} GB (before this case {before:.2f} GB) -> {'met' if peak <= 8 else 'MISSED'} (<= 8 GB)")


if __name__ == "__main__":
    if "--memory" in sys.argv:  # alone: its peak is then the reconstruction's, not an earlier case's
        memory()
        sys.stdout.flush()
        os._exit(0)
    quick = "--quick" in sys.argv
    family = booth_family(*((480, 360) if quick else (1024, 768)), rings=((15.0, 12), (40.0, 12)) if quick
                          else ((15.0, 18), (40.0, 18)), modes=("CALIBRATED", "TURNTABLE", "FREE"))
    family_targets(family)
    photo_counts(*((480, 360) if quick else (1024, 768)))
    rows = synthetic(*((512, 384) if quick else (1024, 768)), rings=((12.0, 18), (38.0, 18)))
    for mode in ("FREE", "TURNTABLE"):
        chamfer, f, elapsed = rows[mode, True]
        print(f"target {mode}: Chamfer <= 0.15 %: {100 * chamfer:.3f} -> {'met' if chamfer <= 0.0015 else 'MISSED'}; "
              f"F >= 0.95: {f:.3f} -> {'met' if f >= 0.95 else 'MISSED'}; 36 photos in <= 600 s: {elapsed:.0f} s -> "
              f"{'met' if elapsed <= 600 else 'MISSED'}")
    middlebury()
    sys.stdout.flush()
    os._exit(0)  # bpy 4.5 can hang in its exit handlers
