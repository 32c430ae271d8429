"""ARAP in-betweens benchmark (``make bench``): distortion in the paper's Table 1/2
layout, then speed at 3.5k faces and at 100k vertices, core and in Blender.

Prints its figures beside the targets of issue 2. Timings are the best of a
few runs (this is a shared 2-core machine).
"""

import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from core.arap import ArapInterpolator, linear_interpolate  # noqa: E402
from core.metrics import distortion_report, face_area_change, still_part_drift  # noqa: E402
from core.procedural import arm_raised, tentacle_character  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "cheburashka"


def best_of(runs, fn):
    times, result = [], None
    for _ in range(runs):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), result


def distortion_rows(name, V0, V1, F, steps=9):
    ts = np.arange(1, steps + 1) / (steps + 1)
    arap = ArapInterpolator(V0, V1, F).many(ts)
    linear = [linear_interpolate(V0, V1, t) for t in ts]
    rows = []
    for method, frames in (("linear", linear), ("ARAP", arap)):
        r = distortion_report(frames, ts, V0, V1, F)
        a, v = r.area_stats, r.volume_stats
        rows.append((name, method, a["mean_abs"], a["std"], v["mean_abs"] if v else np.nan,
                     v["std"] if v else np.nan, r.edge_stats["mean_abs"]))
    return rows


def print_distortion(rows):
    print("Table 1/2: relative change over the in-betweens (t = 0.1 ... 0.9), vs (1-t) A(src) + t A(tgt)")
    print(f"{'pair':34s} {'method':7s} {'area |mean|':>12s} {'area sd':>10s} {'vol |mean|':>12s} "
          f"{'vol sd':>10s} {'edge |mean|':>12s}")
    for name, method, am, asd, vm, vsd, em in rows:
        print(f"{name:34s} {method:7s} {am:12.3e} {asd:10.3e} {vm:12.3e} {vsd:10.3e} {em:12.3e}")


def still_cases():
    cases = [("tentacle curl 200 deg", *tentacle_character(200.0))]
    if SHARED.exists():
        import igl

        V0, F = igl.read_triangle_mesh(str(SHARED / "cheburashka_rest.obj"))
        for pose in ("01", "02", "03", "04"):
            V1, _ = igl.read_triangle_mesh(str(SHARED / f"poses-2_cheburashka-{pose}.obj"))
            cases.append((f"cheburashka rest -> poses-2/{pose}", V0, V1, F.astype(np.int64)))
    for build, seed in (("biped", 0), ("stocky", 1), ("long_ears", 2), ("arm_on_body", 3)):
        cases.append((f"{build} (seed {seed}): one arm up 70 deg", *arm_raised(build, seed)))
    return cases


def print_still_parts(steps=9):
    """Issue 13: what does not move between the key poses stays still in the in-betweens."""
    ts = np.arange(1, steps + 1) / (steps + 1)
    print("Still parts: largest drift of the vertices that move < 0.1 % of the diagonal between the key poses,")
    print("over the in-betweens, % of the diagonal; distortion (mean |relative change|) with still parts")
    print("held and the area restored, as a multiple of the centroid rule's (each part following its")
    print("interpolated centroid, no area restored: the interpolation before issue 13);")
    print("'per face': each triangle's |relative area change| (area-weighted), which the total's signed sum")
    print("can hide: where a body bends a little everywhere and a shoulder shrinks, the changes cancel")
    print(f"{'pair':40s} {'drift: centroid':>15s} {'still parts':>12s} {'area':>7s} {'volume':>7s} {'per face':>18s}")
    worst_drift, worst_area, worst_volume = 0.0, 0.0, 0.0
    for name, V0, V1, F in still_cases():
        runs = []
        for held in (False, True):
            frames = ArapInterpolator(V0, V1, F, keep_still=held, keep_area=held).many(ts)
            report = distortion_report(frames, ts, V0, V1, F, edge_lengths=False)
            runs.append((still_part_drift(frames, ts, V0, V1), report.area_stats["mean_abs"],
                         report.volume_stats["mean_abs"] if report.volume is not None else np.nan,
                         face_area_change(frames, ts, V0, V1, F)))
        (d0, a0, v0, f0), (d1, a1, v1, f1) = runs
        worst_drift = max(worst_drift, d1 or 0.0)
        worst_area, worst_volume = max(worst_area, a1 / a0), max(worst_volume, v1 / v0)
        shown = lambda d: "-" if d is None else f"{100 * d:.4f} %"  # noqa: E731
        print(f"{name:40s} {shown(d0):>15s} {shown(d1):>12s} {a1 / a0:6.2f}x {v1 / v0:6.2f}x "
              f"{100 * f1:8.4f} % {f1 / f0:5.2f}x")
    print(f"target: drift <= 0.05 %: worst {100 * worst_drift:.4f} % -> {'met' if worst_drift <= 5e-4 else 'MISSED'}; "
          f"distortion within 5 % of the centroid rule's: worst area {worst_area:.2f}x, volume {worst_volume:.2f}x -> "
          f"{'met' if max(worst_area, worst_volume) <= 1.05 else 'MISSED'}")


def core_timing(label, V0, V1, F, steps):
    ts = np.arange(1, steps + 1) / (steps + 1)
    runs = []
    for _ in range(3):  # a fresh interpolator each time: it keeps work for its first many()
        start = time.perf_counter()
        interpolator = ArapInterpolator(V0, V1, F)
        built = time.perf_counter()
        interpolator.many(ts)
        runs.append((built - start, time.perf_counter() - built))
    factor, solve = min(runs, key=sum)
    print(f"{label:30s} V={len(V0):7,d} F={len(F):7,d}  factor {factor * 1e3:8.1f} ms   "
          f"per step {solve / steps * 1e3:7.2f} ms   {steps} steps incl. factor {(factor + solve) * 1e3:8.1f} ms")
    return factor + solve


def blender_timing(V0, V1, F, steps):
    import bpy
    from dev_extension import load_from_source

    load_from_source()
    from estopmotion.estopmotion_addon import mesh_bridge

    def scene():
        bpy.ops.wm.read_homefile(use_empty=True)
        objects = []
        for name, V in (("Rest", V0), ("Pose", V1)):
            mesh = bpy.data.meshes.new(name)
            mesh.vertices.add(len(V))
            mesh.vertices.foreach_set("co", V.astype(np.float32).ravel())
            mesh.loops.add(3 * len(F))
            mesh.loops.foreach_set("vertex_index", F.astype(np.int32).ravel())
            mesh.polygons.add(len(F))
            mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(F), 3, dtype=np.int32))
            mesh.update()
            obj = bpy.data.objects.new(name, mesh)
            bpy.context.scene.collection.objects.link(obj)
            obj.select_set(True)
            objects.append(obj)
        bpy.context.view_layer.objects.active = objects[0]
        return objects[0]

    timings = []
    for _ in range(3):
        source = scene()
        start = time.perf_counter()
        bpy.ops.estopmotion.interpolate(steps=steps)
        timings.append(time.perf_counter() - start)
    frames = np.repeat(V0[None], steps + 1, axis=0)
    names = [f"bench {i}" for i in range(steps + 1)]
    write, _ = best_of(3, lambda: mesh_bridge.write_shape_keys(source, list(zip(names, frames))))
    return min(timings), write


def main():
    rows = []
    if SHARED.exists():
        import igl

        V0, F = igl.read_triangle_mesh(str(SHARED / "cheburashka_rest.obj"))
        V1, _ = igl.read_triangle_mesh(str(SHARED / "poses-2_cheburashka-01.obj"))
        rows += distortion_rows("cheburashka rest -> poses-2/01", V0, V1, F.astype(np.int64))
    else:
        print(f"(no {SHARED}: cheburashka rows left out)")
    V0, V1, F = tentacle_character(270.0)
    rows += distortion_rows("synthetic tentacle, 270 deg curl", V0, V1, F)
    print_distortion(rows)
    curl = [r for r in rows if r[0].startswith("synthetic") and r[1] == "ARAP"][0]
    print(f"target: curl mean |area| and |volume| <= 1e-4: area {curl[2]:.2e}, volume {curl[4]:.2e} -> "
          f"{'met' if max(curl[2], curl[4]) <= 1e-4 else 'MISSED'}")
    print()
    print_still_parts()
    print()

    print("Speed (best of 3)")
    small = tentacle_character(200.0, rings=56, segments=32)
    t_small = core_timing("3.5k faces, 10 in-betweens", *small, steps=10)
    large = {"tentacle": tentacle_character(200.0, rings=1000, segments=100)}
    if SHARED.exists():
        large["cheburashka"] = subdivided_cheburashka(2)
    core = {name: core_timing(f"{name}, 24 in-betweens", *pair, steps=24) for name, pair in large.items()}
    print()
    print("In Blender (bpy), 24 in-betweens")
    results = {}
    for name, pair in large.items():
        t_op, t_write = blender_timing(*pair, steps=24)
        results[name] = t_op
        print(f"{name:13s} V={len(pair[0]):7,d}  shape-key writes (25 keys) {t_write * 1e3:6.1f} ms   "
              f"estopmotion.interpolate (read, solve, metrics, keys, keyframes) {t_op * 1e3:7.1f} ms")
    print(f"target: 10 steps of a 3.5k-face pair <= 0.1 s: {t_small:.3f} s -> {'met' if t_small <= 0.1 else 'MISSED'}")
    for name, t_core in core.items():
        print(f"target: 24 in-betweens of ~100k vertices, core alone <= 2.5 s ({name}): "
              f"{t_core:.2f} s -> {'met' if t_core <= 2.5 else 'MISSED'}")
    for name, t_op in results.items():
        print(f"target: 24 in-betweens of ~100k vertices <= 3 s incl. shape-key writes ({name}): "
              f"{t_op:.2f} s -> {'met' if t_op <= 3.0 else 'MISSED'}")


def subdivided_cheburashka(levels):
    """rest -> poses-2/01, Loop-subdivided: a real character at ~100k vertices, same connectivity."""
    import igl

    poses = []
    for name in ("cheburashka_rest.obj", "poses-2_cheburashka-01.obj"):
        V, F = igl.read_triangle_mesh(str(SHARED / name))
        for _ in range(levels):
            V, F = igl.loop(V, F)
        poses.append((V, F.astype(np.int64)))
    assert np.array_equal(poses[0][1], poses[1][1])
    return poses[0][0], poses[1][0], poses[0][1]


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    import os

    os._exit(0)  # the bpy module can hang in its exit handlers (see tests/conftest.py)
