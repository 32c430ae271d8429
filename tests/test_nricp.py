import re

import igl
import numpy as np
import pytest

from core.errors import EStopError
from core.nricp import DOUBT_UNSETTLED, NricpOptions, pick_vertex, register_nricp
from core.procedural import tentacle_character
from registration_cases import farthest_points, ground_truth_rmse, registration_case
from shared_data import require_shared


@pytest.fixture(scope="module")
def folder():
    return require_shared("cheburashka")


@pytest.mark.parametrize("pose, bound", [("poses-2_cheburashka-05", 0.006), ("poses-2_cheburashka-01", 0.012)])
def test_registration_onto_a_remeshed_pose_finds_the_true_correspondence(folder, pose, bound):
    """Ground truth: vertex i of the registered source against vertex i of the true pose.

    Measured: 0.43 % and 0.75 % of the rest pose's diagonal (the second pose turns
    the head by 52 degrees and stretches the neck; before the geodesic places' start
    0.43 % and 0.87 %, before the strong early landmarks 0.45 % and 1.59 %, and the
    per-vertex ARAP fit before that 0.58 % and 2.19 %). Lying on the surface is not
    enough: the mean distance is ~0 while the correspondence error is not.
    """
    Vs, Fs, Vt, Ft, landmarks, truth = registration_case(folder, pose)
    result = register_nricp(Vs, Fs, Vt, Ft, landmarks)
    assert ground_truth_rmse(result.vertices, truth, Vs) <= bound
    assert np.isfinite(result.vertices).all()
    # projected onto the scan, but for the few whose nearest surface faces the other way (26 here)
    assert (result.distances > 1e-9).mean() < 0.01 and result.distances.max() < 0.02 * np.linalg.norm(np.ptp(Vt, axis=0))
    # the kept start ran its steps down to the softest: all of them, or those of the geodesic places' start
    steps, full = [step.stiffness for step in result.history], list(NricpOptions().stiffness)
    assert steps == full or steps == [k for k in full if k <= NricpOptions().descriptor_start]
    assert result.history[-1].mean_distance < 0.002 * np.linalg.norm(np.ptp(Vt, axis=0))
    # far better than the landmark-driven similarity alone
    scale, R, t = result.similarity
    assert ground_truth_rmse(scale * Vs @ R.T + t, truth, Vs) > 2 * ground_truth_rmse(result.vertices, truth, Vs)
    assert not [w for w in result.warnings if "looks wrong" in w]  # a good fit raises no doubt
    # Little of it is red. The two starts end within 1 % of each other's leftover distance on the
    # second pose, so which is kept can change with the last bits of a sum: 3.4 % red, or 5.0-5.3 %.
    assert (result.doubt > 1).mean() < 0.07


@pytest.mark.parametrize("pose, bound, contrast", [("5", 0.03, 1.4), ("7", 0.065, None)])
def test_a_lion_far_from_its_first_pose_registers_and_says_where_it_is_doubtful(pose, bound, contrast):
    """Lion pose 1 onto pose 5 (it lies down; vertices move up to 65 % of the size) and 7
    (it crouches and turns its head), 16 landmarks, re-meshed targets.

    Measured 2.22 % and 4.86 %; with the landmarks' start alone 2.96 % and 4.86 %, and
    before the geodesic matches, the area scale and the strong early landmarks, 16.9 % and
    6.9 %. Both are above 2 %, so each must warn and name a region, and the doubt map must
    be red where the error is: 92 % of pose 5's vertices more than 2 % of the size off are
    red, 93-99 % of pose 7's, and pose 5's red part has 4.5x the error of the rest. Pose 7 is
    wrong almost everywhere and 91-94 % of it is red: too little is left to compare with (the
    red part has 1.3x its error with Blender 4.5's numpy, 4.5x with 5.2's).
    """
    Vs, Fs, Vt, Ft, landmarks, truth = registration_case(require_shared("lion"), pose, 16, rest="1")
    names = [f"mark {i + 1}" for i in range(len(landmarks))]
    result = register_nricp(Vs, Fs, Vt, Ft, landmarks, landmark_names=names)
    assert ground_truth_rmse(result.vertices, truth, Vs) <= bound
    assert any(re.match(r"The registration looks wrong around mark \d+: ", w) for w in result.warnings)
    error = np.linalg.norm(result.vertices - truth, axis=1) / np.linalg.norm(np.ptp(Vs, axis=0))
    doubtful = result.doubt > 1
    assert doubtful.mean() > 0.2 and doubtful[error > 0.02].mean() > 0.88
    if contrast:
        assert error[doubtful].mean() > contrast * error[~doubtful].mean()
    # the landmarks of a lying lion are no similarity: their own fit shrank it to 0.42 of its size (pose 7)
    area_ratio = np.sqrt(igl.doublearea(truth, Fs).sum() / igl.doublearea(Vs, Fs).sum())
    assert result.similarity[0] == pytest.approx(area_ratio, rel=0.03)


def test_a_head_turned_90_degrees_and_an_arm_150_up_find_their_place():
    """A generated clay figure (long ears) with its head turned 90 degrees and an arm raised
    150 degrees, onto a re-meshed target, 16 landmarks: the truth is known per vertex.

    The landmarks' start holds the rest shape in its stiff steps while closest points pull,
    and ends with the ears and arm a little off (2.01 %); the start from the geodesic places
    gets them (1.18 %), and the fit nearer the target is kept. Where the two ended apart
    (3.1 % of the size, around one landmark) the artist is told: the kept fit is 2.2 % off
    there, against 0.6 % elsewhere.
    """
    from core.procedural import figure_poses
    from registration_cases import landmarks_at_truth, remeshed

    (Vs, truth), Fs, _ = figure_poses("long_ears", "plain", 2, ({}, {"arm": 150, "head": 90}), resolution=64)
    Vt, Ft = remeshed(truth, Fs)
    landmarks = landmarks_at_truth(Vs, Vt, truth, 16)
    names = [f"mark {i + 1}" for i in range(len(landmarks))]
    result = register_nricp(Vs, Fs, Vt, Ft, landmarks, landmark_names=names)
    error = ground_truth_rmse(result.vertices, truth, Vs)
    one_start = ground_truth_rmse(register_nricp(Vs, Fs, Vt, Ft, landmarks, options=NricpOptions(descriptor_start=0)).vertices,
                                  truth, Vs)
    assert error <= 0.015 and error < 0.75 * one_start
    unsettled = [c for c in result.regions if c.unsettled > DOUBT_UNSETTLED]
    assert [c.name for c in unsettled] == ["mark 3"]
    assert any(w.startswith("The registration looks wrong around mark 3: two fits from different starts ended ")
               for w in result.warnings)
    # the region: the vertices nearest its landmark (on the source, as the crow flies)
    sources = Vs[[s for s, _ in landmarks]]
    region = np.argmin(((Vs[:, None] - sources[None]) ** 2).sum(axis=2), axis=1) == unsettled[0].landmark
    off = np.linalg.norm(result.vertices - truth, axis=1)
    assert off[region].mean() > 2 * off[~region].mean()


def test_similar_poses_align_without_landmarks(folder):
    """Fewer than 3 landmarks: centroids, principal axes and rigid ICP find the pose
    (here turned upside down, scaled and moved), then the non-rigid fit follows."""
    Vs, Fs, Vt, Ft, _, truth = registration_case(folder, "poses-2_cheburashka-05")
    R = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    moved = lambda V: 1.5 * V @ R.T + [3.0, 0.0, -2.0]
    result = register_nricp(Vs, Fs, moved(Vt), Ft, landmarks=())
    assert ground_truth_rmse(result.vertices, moved(truth), 1.5 * Vs) <= 0.02
    assert result.similarity[0] == pytest.approx(1.5, rel=0.05)


def test_a_scan_with_a_big_hole_keeps_its_scale(folder):
    """The scale comes from the surfaces' areas, unless holes could hide part of one: a target
    scanned without the top of its head (about a tenth of its area) is not shrunk to fit."""
    Vs, Fs, Vt, Ft, landmarks, _ = registration_case(folder, "poses-2_cheburashka-05")
    kept = Vt[Ft].mean(axis=1)[:, 2] < np.quantile(Vt[:, 2], 0.9)
    used = np.unique(Ft[kept])
    index = np.full(len(Vt), -1)
    index[used] = np.arange(len(used))
    moved = lambda V: 2.0 * V + [1.0, 0.0, 0.0]
    landmarks = [(s, index[t]) for s, t in landmarks if index[t] >= 0]
    result = register_nricp(Vs, Fs, moved(Vt[used]), index[Ft[kept]], landmarks)
    assert result.similarity[0] == pytest.approx(2.0, rel=0.03)
    assert any("holes" in w for w in result.warnings)


def test_unalignable_meshes_without_landmarks_say_what_to_add():
    import igl
    V0, _, F = tentacle_character(0.0, rings=30, segments=12)
    ball, ball_faces = igl.icosahedron()
    ball, ball_faces = igl.loop(ball, ball_faces)
    with pytest.raises(EStopError, match="add at least 3 landmark pairs"):
        register_nricp(V0, F, ball + [10.0, 0.0, 0.0], ball_faces, landmarks=[(0, 0)])


def test_bad_landmarks_and_meshes():
    V0, V1, F = tentacle_character(90.0, rings=20, segments=10)
    with pytest.raises(EStopError, match="Landmark 2 .* out of range"):
        register_nricp(V0, F, V1, F, landmarks=[(0, 0), (5, 10_000)])
    with pytest.raises(EStopError, match="no vertices"):
        register_nricp(np.zeros((0, 3)), F, V1, F)
    with pytest.raises(EStopError, match="no faces"):
        register_nricp(V0, np.zeros((0, 3), dtype=int), V1, F)


def test_holes_loose_vertices_and_a_landmark_on_one_never_give_nan():
    V0, V1, F = tentacle_character(60.0, rings=24, segments=12)
    Vs = np.vstack([V0, [[5.0, 5.0, 5.0]]])  # a loose vertex
    holed = F[20:]  # the target has a hole
    landmarks = [(int(i), int(i)) for i in (0, 100, 200, len(V0) - 1)] + [(len(V0), 3)]
    result = register_nricp(Vs, F, V1, holed, landmarks)
    assert np.isfinite(result.vertices).all()
    assert any("holes" in w for w in result.warnings) and any("loose" in w for w in result.warnings)


def test_pick_vertex_returns_the_nearest_corner_of_the_hit_face():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    vertex, face, point = pick_vertex([0.9, 0.8, 1.0], [0, 0, -1], V, F)
    assert (vertex, face) == (3, 1) and np.allclose(point, [0.9, 0.8, 0.0])
    assert pick_vertex([5.0, 5.0, 1.0], [0, 0, -1], V, F) is None


def test_progress_reports_and_cancels():
    V0, V1, F = tentacle_character(40.0, rings=20, segments=10)
    landmarks = [(i, i) for i in (0, 50, 120, len(V0) - 1)]
    seen = []
    register_nricp(V0, F, V1, F, landmarks, progress=lambda f, m: seen.append(f) or True)
    assert len(seen) >= len(NricpOptions().stiffness) and seen == sorted(seen) and seen[-1] < 1
    with pytest.raises(EStopError, match="cancelled"):
        register_nricp(V0, F, V1, F, landmarks, progress=lambda f, m: f < 0.3)


@pytest.mark.parametrize("case", ["one triangle", "degenerate faces", "duplicate vertices", "two pieces"])
def test_odd_meshes_register_without_nan(case):
    """Odd input the artist may bring: the result is finite and lies on the target."""
    V0, V1, F = tentacle_character(50.0, rings=16, segments=8)
    landmarks = [(i, i) for i in (0, 40, 90, len(V0) - 1)]
    Ft = F
    if case == "one triangle":
        V0, V1, F = V0[:3], V1[:3] + [0.1, 0.0, 0.0], np.array([[0, 1, 2]])
        Ft = F
        landmarks = [(0, 0), (1, 1), (2, 2)]
    elif case == "degenerate faces":
        F = np.vstack([F, [[0, 0, 1], [5, 6, 5], [3, 3, 3]]])  # index-degenerate triangles
    elif case == "duplicate vertices":
        # a seam: the first ring's faces refer to copies of their vertices
        copies = np.unique(F[:8])
        index = np.arange(len(V0))
        index[copies] = len(V0) + np.arange(len(copies))
        V0, F = np.vstack([V0, V0[copies]]), np.vstack([index[F[:8]], F[8:]])
    elif case == "two pieces":
        V0 = np.vstack([V0, V0 + [3.0, 0.0, 0.0]])
        F = np.vstack([F, F + len(V1)])
        V1, Ft = np.vstack([V1, V1 + [3.0, 0.0, 0.0]]), F
        landmarks += [(i + len(V1) // 2, i + len(V1) // 2) for i in (0, 90)]
    result = register_nricp(V0, F, V1, Ft, landmarks)
    assert np.isfinite(result.vertices).all() and np.isfinite(result.distances).all()
    in_faces = np.unique(F)  # loose vertices stay where the similarity puts them
    assert result.distances[in_faces].max() < 1e-6 * np.linalg.norm(np.ptp(V1, axis=0))


def test_a_region_that_slid_along_the_surface_is_doubtful(folder):
    """A fit can lie on the target with a part slid along it, which no distance shows: the
    vertices then end at other distances from the landmarks around them. Here the true pose,
    with one ear's region slid a tenth of the size sideways over the surface, against the
    true pose itself: only that region ends far from its places (1.5x and more), on the surface."""
    from core.nricp import DOUBT_PLACE, _fit_checks, _geodesic_descriptors, _Target

    Vs, Fs = igl.read_triangle_mesh(str(folder / "cheburashka_rest.obj"))
    truth, _ = igl.read_triangle_mesh(str(folder / "poses-2_cheburashka-05.obj"))
    Fs = Fs.astype(np.int64)
    marks = farthest_points(Vs, 16)
    pairs = np.stack([marks, marks], axis=1)
    places, target_places = _geodesic_descriptors(Vs, Fs, marks), _geodesic_descriptors(truth, Fs, marks)
    region = np.argmin(places, axis=1)
    ear = int(np.argmax(Vs[marks, 1]))  # the highest landmark: an ear's tip
    diagonal = igl.bounding_box_diagonal(truth)
    target = _Target(truth, Fs)

    def checks(X):
        d2, face, closest = target.tree.squared_distance(truth, Fs, X)
        return {c.landmark: c for c in _fit_checks(Vs, X, Fs, target, face, closest, pairs, places, target_places,
                                                   None, diagonal)[0]}

    assert max(c.place for c in checks(truth).values()) < DOUBT_PLACE / 2
    slid = truth.copy()
    mine = np.flatnonzero(region == ear)
    shifted = np.linalg.norm(Vs[None, :, :] - (Vs[mine] + [0.1 * diagonal, 0.0, 0.0])[:, None, :], axis=2).argmin(axis=1)
    slid[mine] = truth[shifted]
    found = checks(slid)
    assert found[ear].place > DOUBT_PLACE and found[ear].doubtful and found[ear].distance < 0.001
    assert all(c.place < DOUBT_PLACE for k, c in found.items() if k != ear)
