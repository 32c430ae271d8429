import numpy as np
import pytest

from core.arap import ArapInterpolator, linear_interpolate, rotation_matrices, rotation_vectors
from core.errors import EStopError
from core.metrics import distortion_report, face_area_change, still_part_drift
from core.procedural import arm_raised, tentacle_character


def diagonal(V):
    return np.linalg.norm(V.max(axis=0) - V.min(axis=0))


def area_weighted_centroid(V, F):
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    mass = np.bincount(F.ravel(), weights=np.repeat(area / 3, 3), minlength=len(V))
    return (mass[:, None] * V).sum(axis=0) / mass.sum()


def test_endpoints_are_exact_on_real_poses(cheburashka):
    V0, F = cheburashka("rest")
    V1, F1 = cheburashka("poses-2_cheburashka-01")
    assert np.array_equal(F, F1)
    interpolate = ArapInterpolator(V0, V1, F)
    d = diagonal(V0)
    assert np.abs(interpolate(0.0) - V0).max() <= 1e-9 * d
    assert np.abs(interpolate(1.0) - V1).max() <= 1e-9 * d
    middle = interpolate(0.5)
    assert np.isfinite(middle).all()
    # A real in-between, not a copy of either end.
    assert np.abs(middle - V0).max() > 0.02 * d and np.abs(middle - V1).max() > 0.02 * d


@pytest.mark.parametrize("seed", range(4))
def test_rigid_rotation_interpolates_by_angle(seed):
    rng = np.random.default_rng(seed)
    V0, _, F = tentacle_character(0.0, rings=40, segments=16)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    theta = rng.uniform(0.3, 0.97) * np.pi
    c = area_weighted_centroid(V0, F)
    rotate = lambda angle: (V0 - c) @ rotation_matrices([axis * angle])[0].T + c
    interpolate = ArapInterpolator(V0, rotate(theta), F)
    for t in (0.25, 0.5, 0.8):
        assert np.abs(interpolate(t) - rotate(t * theta)).max() <= 1e-6 * diagonal(V0)


def test_curl_beyond_180_degrees_keeps_area_and_volume():
    V0, V1, F = tentacle_character(270.0, body_radius=0.3, tentacle_radius=0.2, tentacle_length=3.2)
    ts = np.linspace(0.1, 0.9, 9)
    arap = distortion_report(ArapInterpolator(V0, V1, F).many(ts), ts, V0, V1, F)
    linear = distortion_report([linear_interpolate(V0, V1, t) for t in ts], ts, V0, V1, F)
    assert np.abs(arap.area).max() <= 5e-4
    assert np.abs(arap.volume).max() <= 5e-4
    assert np.abs(linear.area).max() > 0.10
    assert np.abs(linear.volume).max() > 0.10


def test_what_does_not_move_stays_still():
    """The body of a curling tentacle, and of a figure raising one arm, stays where it is in the
    in-betweens (the centroid rule moved it by 1.5 % and 0.28 % of the figure's size)."""
    ts = np.arange(1, 10) / 10
    for V0, V1, F in (tentacle_character(200.0, rings=48, segments=16), arm_raised("biped", 0, resolution=64)):
        held = ArapInterpolator(V0, V1, F).many(ts)
        centroid = ArapInterpolator(V0, V1, F, keep_still=False, keep_area=False).many(ts)
        assert still_part_drift(held, ts, V0, V1) <= 5e-4  # measured 0.003 % and 0.002 %
        assert still_part_drift(centroid, ts, V0, V1) > 2e-3
        held_report, centroid_report = (distortion_report(f, ts, V0, V1, F, edge_lengths=False) for f in (held, centroid))
        assert held_report.volume_stats["mean_abs"] <= 1.05 * centroid_report.volume_stats["mean_abs"]
        assert held_report.area_stats["mean_abs"] <= 1.05 * centroid_report.area_stats["mean_abs"]


def test_deep_in_a_held_part_holding_exactly_is_solving(monkeypatch):
    """Vertices a few rings inside a held part are held exactly, not solved (a smaller system):
    the in-betweens are those of solving every vertex, give or take the area step, which no
    longer inflates the held part a little (measured 6e-7 and 7e-5 of the size)."""
    import core.arap

    ts = np.arange(1, 10) / 10
    for V0, V1, F in (tentacle_character(200.0, rings=48, segments=16), arm_raised("biped", 0, resolution=64)):
        shortcut = ArapInterpolator(V0, V1, F)
        assert shortcut._n_unknown < 0.9 * len(V0)  # measured 0.78 and 0.23
        with monkeypatch.context() as patch:
            patch.setattr(core.arap, "STILL_EXACT", 0.0)  # no vertex that still: every vertex solved
            solved = ArapInterpolator(V0, V1, F)
        assert solved._n_unknown == len(V0)
        assert np.abs(shortcut.many(ts) - solved.many(ts)).max() <= 2e-4 * diagonal(V0)


def test_held_parts_do_not_cost_the_moving_part_its_area():
    """Held still, the body of a figure raising an arm no longer absorbs the least-squares fit's
    shrinkage: without the area restored the shoulder loses up to 0.1 % of the total area.
    Restored, the total is the key poses' blend, and the faces' own area change is no worse than
    the centroid rule's."""
    ts = np.arange(1, 10) / 10
    V0, V1, F = arm_raised("biped", 0, resolution=64)
    runs = {name: ArapInterpolator(V0, V1, F, **kw).many(ts) for name, kw in
            {"restored": {}, "shrunk": {"keep_area": False}, "centroid": {"keep_still": False, "keep_area": False}}.items()}
    total = {name: distortion_report(f, ts, V0, V1, F, edge_lengths=False).area_stats["max_abs"] for name, f in runs.items()}
    assert total["shrunk"] > 5e-4 and total["restored"] <= 2e-5  # measured 8.8e-4 and 1.9e-6

    change = {name: face_area_change(runs[name], ts, V0, V1, F) for name in ("restored", "centroid")}
    assert change["restored"] <= change["centroid"]  # measured 0.0026 vs 0.0030


def test_with_nothing_still_each_part_follows_its_interpolated_centroid():
    V0, V1, F = tentacle_character(120.0, rings=32, segments=12)
    V1 = V1 @ rotation_matrices([[0.3, -0.2, 0.5]])[0].T + [2.0, 0.5, -1.0]  # the whole figure moves
    for t in (0.3, 0.7):
        X = ArapInterpolator(V0, V1, F)(t)
        expected = (1 - t) * area_weighted_centroid(V0, F) + t * area_weighted_centroid(V1, F)
        assert np.abs(area_weighted_centroid(X, F) - expected).max() <= 1e-3 * diagonal(V0)


@pytest.mark.parametrize("degrees, tolerance", [(270.0, 1e-3), (450.0, 1e-2), (600.0, 1e-2)])
def test_curl_follows_the_real_curl_not_the_short_way(degrees, tolerance):
    """Half-way through a curl of 270 degrees the tentacle is curled 135 degrees.

    Without consistent rotation branches the tip faces rotate -90 degrees
    instead and the in-between is far from any bend. Past a turn the faces near
    the tip are a full turn apart from the base's: measured 0.025 % (270), 0.5 %
    (450) and 0.8 % (600) of the size off (branches walked layer by layer with
    the projected angle: 21 % at 450)."""
    V0, V1, F = tentacle_character(degrees)
    half = ArapInterpolator(V0, V1, F)(0.5)
    truth = tentacle_character(degrees / 2)[1]
    a, b = half - half.mean(axis=0), truth - truth.mean(axis=0)
    U, _, Wt = np.linalg.svd(a.T @ b)
    aligned = a @ (U @ Wt)
    assert np.abs(aligned - b).max() <= tolerance * diagonal(V0)


def test_result_does_not_depend_on_vertex_order():
    V0, V1, F = tentacle_character(200.0, rings=30, segments=12)
    order = np.random.default_rng(3).permutation(len(V0))
    inverse = np.argsort(order)
    plain = ArapInterpolator(V0, V1, F)(0.4)
    shuffled = ArapInterpolator(V0[order], V1[order], inverse[F])(0.4)[inverse]
    assert np.abs(plain - shuffled).max() <= 1e-9 * diagonal(V0)


def test_split_seam_moves_like_the_welded_mesh():
    V0, V1, F = tentacle_character(200.0, rings=30, segments=12)
    # Split the mesh along a ring: duplicate its vertices for the faces on one side.
    ring = np.arange(1 + 10 * 12, 1 + 11 * 12)
    copies = np.arange(len(V0), len(V0) + len(ring))
    split_F = F.copy()
    beyond = np.isin(F, np.arange(1 + 11 * 12, len(V0))).any(axis=1)
    mapping = dict(zip(ring, copies))
    for i in np.flatnonzero(beyond):
        split_F[i] = [mapping.get(v, v) for v in F[i]]
    S0, S1 = np.vstack([V0, V0[ring]]), np.vstack([V1, V1[ring]])
    split = ArapInterpolator(S0, S1, split_F)(0.5)
    welded = ArapInterpolator(V0, V1, F)(0.5)
    assert np.abs(split[: len(V0)] - welded).max() <= 1e-9 * diagonal(V0)
    assert np.abs(split[copies] - split[ring]).max() <= 1e-9 * diagonal(V0)


def test_odd_meshes_give_finite_output_and_exact_ends():
    V0, V1, F = tentacle_character(120.0, rings=20, segments=10)
    n = len(V0)
    # second component, shifted and rotated differently
    R = rotation_matrices([[0.0, 0.0, 2.5]])[0]
    W0, W1 = V0 + [5, 0, 0], V1 @ R.T + [5, 2, 0]
    faces = [F, F + n]
    verts0, verts1 = [V0, W0], [V1, W1]
    base = 2 * n
    # a zero-area triangle (collinear) hanging off the mesh, a duplicate vertex, a lone vertex
    verts0.append(np.array([[0, 0, 3.0], [1, 0, 3.0], [2, 0, 3.0], [0, 0, 3.0], [9, 9, 9]]))
    verts1.append(np.array([[0, 1, 3.0], [1, 1, 3.0], [2, 1, 3.0], [0, 1, 3.0], [8, 8, 8]]))
    faces += [np.array([[base, base + 1, base + 2], [base + 3, base + 1, base + 2], [0, 0, 1]])]
    # a triangle collapsed in the target only
    faces += [np.array([[F[0, 0], F[0, 1], F[0, 2]]])]
    V0a, V1a, Fa = np.vstack(verts0), np.vstack(verts1), np.vstack(faces)
    V1a[F[5]] = V1a[F[5, 0]]  # collapse one target face to a point
    interpolate = ArapInterpolator(V0a, V1a, Fa)
    frames = interpolate.many(np.linspace(0, 1, 7))
    assert np.isfinite(frames).all()
    d = diagonal(V0a)
    assert np.abs(frames[0] - V0a).max() <= 1e-9 * d
    assert np.abs(frames[-1] - V1a).max() <= 1e-9 * d
    # the lone vertex has no shape to keep: it moves linearly
    assert np.allclose(frames[3][-1], linear_interpolate(V0a, V1a, 0.5)[-1])


def test_single_triangle():
    V0 = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    R = rotation_matrices([[0, 0, np.pi / 2]])[0]
    V1 = V0 @ R.T * 2.0
    frames = ArapInterpolator(V0, V1, [[0, 1, 2]]).many([0.0, 0.5, 1.0])
    assert np.isfinite(frames).all()
    assert np.allclose(frames[0], V0) and np.allclose(frames[2], V1)
    # half-way: rotated 45 degrees, its area the key poses' blend of 0.5 and 2 (restored by one
    # Newton and one secant step: measured 1.24991)
    e, f = frames[1][1] - frames[1][0], frames[1][2] - frames[1][0]
    assert np.isclose(0.5 * np.linalg.norm(np.cross(e, f)), 1.25, rtol=1e-3) and np.isclose(np.degrees(np.arctan2(e[1], e[0])), 45.0)


def test_mismatched_connectivity_says_what_to_do():
    V0, V1, F = tentacle_character(90.0, rings=20, segments=10)
    with pytest.raises(EStopError, match=r"share connectivity \(182 vs 181 vertices\): register them first"):
        ArapInterpolator(V0, V1[:-1], F)
    with pytest.raises(EStopError, match="no faces"):
        ArapInterpolator(V0, V1, np.zeros((0, 3), dtype=int))
    with pytest.raises(EStopError, match="NaN"):
        ArapInterpolator(np.where(V0 > 0.5, np.nan, V0), V1, F)
    with pytest.raises(EStopError, match="refer to vertex"):
        ArapInterpolator(V0, V1, F + 1)


def test_rotation_vectors_round_trip_including_half_turns():
    rng = np.random.default_rng(1)
    r = rng.normal(size=(500, 3))
    r *= (rng.uniform(0, np.pi, 500) / np.linalg.norm(r, axis=1))[:, None]
    r[:3] = [[np.pi, 0, 0], [0, -np.pi, 0], [0, 0, 0]]
    R = rotation_matrices(r)
    assert np.allclose(rotation_matrices(rotation_vectors(R)), R, atol=1e-9)


def test_face_maps_split_into_rotation_and_symmetric_stretch():
    from core.arap import _face_rotations_and_stretches
    rng = np.random.default_rng(2)
    V0, V1, F = tentacle_character(150.0, rings=20, segments=10)
    V1 = V1 + rng.normal(scale=0.05, size=V1.shape)
    V1[F[3]] = V1[F[3, [0, 2, 1]]]  # one flipped triangle
    r, S = _face_rotations_and_stretches(V0, V1, F)
    R = rotation_matrices(r)
    S = S.transpose(2, 1, 0)  # [face, row, column]
    assert np.allclose(np.linalg.det(R), 1.0) and np.allclose(S, S.transpose(0, 2, 1))
    # R S maps each source triangle's edges and unit normal onto the target's
    def frame(V):
        e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
        n = np.cross(e1, e2)
        return np.stack([e1, e2, n / np.linalg.norm(n, axis=1, keepdims=True)], axis=2)
    assert np.allclose(R @ S @ frame(V0), frame(V1), atol=1e-9)
    # where the triangle keeps its orientation R is the closest rotation (the SVD's)
    A = frame(V1) @ np.linalg.inv(frame(V0))
    U, _, Wt = np.linalg.svd(A)
    keep = np.linalg.det(A) > 0
    assert np.allclose(R[keep], (U @ Wt)[keep], atol=1e-8)


@pytest.mark.parametrize("seed", range(12))
def test_fuzz_random_meshes_never_give_nan(seed):
    """Random soups: repeated and collapsed triangles, shared and loose vertices, coincident points."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 40))
    V0 = rng.normal(size=(n, 3))
    V0[rng.random(n) < 0.2] = V0[0]  # coincident vertices
    V1 = V0 @ rotation_matrices([rng.normal(size=3) * 2])[0].T + rng.normal(scale=0.3, size=(n, 3))
    m = int(rng.integers(1, 3 * n))
    F = rng.integers(0, n, size=(m, 3))
    collapsed = rng.random(m) < 0.1
    F[collapsed, 2] = F[collapsed, 0]  # index-degenerate triangles
    F[: m // 4] = F[0]  # repeated face
    frames = ArapInterpolator(V0, V1, F).many(np.linspace(0, 1, 5))
    assert np.isfinite(frames).all()
    d = max(diagonal(V0), diagonal(V1))
    assert np.abs(frames[0] - V0).max() <= 1e-9 * d and np.abs(frames[-1] - V1).max() <= 1e-9 * d


def test_result_does_not_depend_on_face_order_near_half_turns(cheburashka):
    """poses-2/01 has faces rotated by almost 180 degrees, where a rotation's axis
    flips between neighbours: the branch choice must not depend on how the
    faces happen to be listed."""
    V0, F = cheburashka("rest")
    V1, _ = cheburashka("poses-2_cheburashka-01")
    order = np.random.default_rng(5).permutation(len(F))
    a = ArapInterpolator(V0, V1, F)(0.5)
    b = ArapInterpolator(V0, V1, F[order])(0.5)
    assert np.abs(a - b).max() <= 1e-9 * diagonal(V0)


@pytest.mark.parametrize("degrees", [90.0, 600.0])
def test_many_inbetweens_from_a_few_solves_match_solving_each(degrees):
    """``many`` solves a few Chebyshev nodes and interpolates in t: the in-betweens agree with
    one solve per t to 5e-8 of the size (below a float32 shape key's resolution), also for a
    curl of almost two turns; t = 0 and 1 stay the key poses. The area, restored at a few of
    those poses and interpolated between them, moves them by less than 1e-4 of the size."""
    V0, V1, F = tentacle_character(degrees, rings=120, segments=24)
    ts = np.r_[0.0, np.arange(1, 24) / 24, 1.0]
    size = np.linalg.norm(np.ptp(V0, axis=0))
    for keep_area, tolerance in ((False, 5e-8), (True, 1e-4)):
        arap = ArapInterpolator(V0, V1, F, keep_area=keep_area)
        together = arap.many(ts)
        one_by_one = np.stack([arap(t) for t in ts])
        assert np.abs(together - one_by_one).max() < tolerance * size
    assert np.abs(together[0] - V0).max() < 1e-12 * size and np.abs(together[-1] - V1).max() < 1e-12 * size
