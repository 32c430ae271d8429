"""Photos to key-pose meshes, against the ground truth of the clay figure rendered by Blender.

Blender only renders the photos: what these measure is core's reconstruction, the same on both
Blender lines, so they run on the 5.2 line (the operators' path runs on both, in
test_photo_operators and test_demo)."""

import bpy  # noqa: F401  (before pycolmap, as Blender has it)
import igl
import numpy as np
import pytest

from core.meshcheck import bounding_box_diagonal
from core.metrics import compare_surfaces
from core.reconstruct import ReconstructionOptions, reconstruct


def camera_centres(cameras):
    return np.array([-c["R"].T @ c["t"] for c in cameras])


@pytest.mark.one_line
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
    # measured with these 18 photos: hull 0.29 %, F 0.78; stereo 0.23 %, F 0.87 (truth against itself: 0.15 %,
    # F 0.96 at 100k samples)
    assert stereo.chamfer < 0.85 * hull.chamfer and stereo.f_score > hull.f_score + 0.03
    # the given cameras are checked against the photos: SIFT points triangulate onto them within a pixel
    assert result.registered == result.total == len(cameras) and result.reprojection_error < 1.0
    assert not result.warnings
    assert result.vertex_colors.shape == result.vertices.shape


@pytest.mark.one_line
def test_free_capture_solves_cameras_from_the_photos(clay_photos):
    V, F, cameras, _, _ = clay_photos
    diagonal = bounding_box_diagonal(V)
    result = reconstruct([c["path"] for c in cameras], None, ReconstructionOptions(mode="TURNTABLE", photos_per_turn=9,
                                                                                  stereo=False))
    assert result.registered == len(cameras) and result.reprojection_error < 1.0 and not result.warnings
    truth = {c["path"]: c for c in cameras}
    solved = camera_centres(result.cameras)
    true = camera_centres([truth[c["path"]] for c in result.cameras])
    s, R, t = igl.procrustes(solved, true, True, False)  # the photos fix the figure only up to a similarity
    error = np.linalg.norm(s * solved @ R + t - true, axis=1)
    print(f"camera centres {100 * error.mean() / diagonal:.3f} % of the diagonal")
    assert error.max() < 0.01 * diagonal  # measured 0.17 % mean, 0.42 % worst
    score = compare_surfaces(s * result.vertices @ R + t, result.faces, V, F, 0.003 * diagonal, samples=100_000)
    print(f"hull from solved cameras {100 * score.chamfer / diagonal:.3f} % F {score.f_score:.3f}")
    assert score.chamfer < 0.006 * diagonal  # measured 0.28 %


def srgb(linear):
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.maximum(linear, 0) ** (1 / 2.4) - 0.055)


@pytest.mark.one_line
def test_a_baked_texture_keeps_the_paint_that_vertex_colours_blur(clay_photos):
    from scipy.ndimage import map_coordinates

    from core.cleanup import clean_mesh
    from core.photos import read_photo
    from core.procedural import clay_character
    from core.reconstruct import vertex_colours
    from core.texture import bake_texture

    V, F, cameras, _, _ = clay_photos
    truth_colours = clay_character()[2]
    Vc, Fc, _ = clean_mesh(V, F, 5000)  # a key pose as the artist has it after Clean Up
    images = [read_photo(c["path"]) for c in cameras]
    texture = bake_texture(Vc, Fc, cameras, images)
    per_vertex = vertex_colours(Vc, Fc, cameras, images)
    rng = np.random.default_rng(0)
    faces = rng.integers(0, len(Fc), 20000)
    bary = rng.dirichlet((1, 1, 1), len(faces))
    points = np.einsum("nk,nkd->nd", bary, Vc[Fc[faces]])
    # the truth there: the rendered mesh's colours (linear, shown sRGB-encoded) at the closest point
    _, closest_face, closest = igl.point_mesh_squared_distance(points, V, F)
    weights = igl.barycentric_coordinates(closest, *(V[F[closest_face, k]] for k in range(3)))
    truth = srgb(np.einsum("nk,nkd->nd", weights, truth_colours[F[closest_face]]))
    uv = np.einsum("nk,nkd->nd", bary, texture.uv[faces])
    size = texture.image.shape[0]
    rows, cols = (1 - uv[:, 1]) * size - 0.5, uv[:, 0] * size - 0.5
    from_texture = np.stack([map_coordinates(texture.image[..., c], [rows, cols], order=1) for c in range(3)], 1)
    from_vertices = np.einsum("nk,nkd->nd", bary, per_vertex[Fc[faces]])
    texture_error = np.abs(from_texture - truth).mean()
    vertex_error = np.abs(from_vertices - truth).mean()
    print(f"{size}x{size} texture: mean colour error {texture_error:.4f}; vertex colours {vertex_error:.4f}")
    assert texture_error < 0.6 * vertex_error and texture_error < 0.03


# the booth biped's photos, plain and on the mat: no test reads the exact masks
BOOTH_SHOTS = dict(width=480, height=360, rings=((15.0, 8), (40.0, 8)), samples=12, masks=False, denoise="FAST")


@pytest.fixture(scope="module")
def booth_biped():
    """A figure of one clay colour on a turntable in a white booth (Cycles, 16 photos at 480x360,
    the denoiser's fast quality: a quarter of the time), and its hull from the true cameras:
    (V, F, cameras, hull)."""
    from booth_scene import booth_photos
    from core.procedural import clay_figure

    V, F, colours = clay_figure("biped", "plain", seed=0)
    cameras = booth_photos(V, F, colours, **BOOTH_SHOTS)
    hull = reconstruct([c["path"] for c in cameras], cameras, ReconstructionOptions(mode="CALIBRATED", stereo=False))
    return V, F, cameras, hull


@pytest.mark.one_line
def test_stereo_on_plain_clay_in_a_booth_is_never_worse_than_the_hull(booth_biped):
    """Plain clay's shading alone matches at many depths, which the plane sweep once took for
    hollows (stereo 0.87 % against the hull's 0.31 %, most of the mesh carved inside the figure)."""
    from bench_recon import score_figure

    V, F, cameras, hull_result = booth_biped
    stereo_result = reconstruct([c["path"] for c in cameras], cameras, ReconstructionOptions(mode="CALIBRATED"))
    hull, hull_f, hull_junk = score_figure(hull_result.vertices, hull_result.faces, V, F)
    stereo, stereo_f, stereo_junk = score_figure(stereo_result.vertices, stereo_result.faces, V, F)
    print(f"plain clay in the booth: hull {hull:.3f} % F {hull_f:.3f} junk {hull_junk:.2f} %; stereo {stereo:.3f} % "
          f"F {stereo_f:.3f} junk {stereo_junk:.2f} %")
    assert stereo <= 1.02 * hull and stereo_f >= hull_f - 0.01
    # issue 12: the turntable, the shadows on it and the cone under the feet are no figure (3 % of the area before)
    assert hull_junk <= 2.0 and stereo_junk <= 2.0


@pytest.mark.one_line
def test_free_capture_of_plain_clay_on_the_printed_mat_takes_the_mat_away(booth_biped):
    """The same figure standing on the printed turntable mat (``core.mat``): SIFT matches the mat, so
    Free mode solves every camera, and the mat goes with the ground: its textured edges by patches
    on the ground plane, its plain blobs by their colour. Only the edges went before, and the blobs
    beside the feet and between the legs stayed figure (24 photos: Chamfer 0.35 % against 0.20 %
    calibrated on the plain disc, 2.8 % junk; now 0.21 %, 0.06 %)."""
    from bench_recon import into_truth_frame, score_figure
    from booth_scene import booth_photos
    from core.procedural import clay_figure

    _, _, _, given = booth_biped
    V, F, colours = clay_figure("biped", "plain", seed=0)
    on_mat = booth_photos(V, F, colours, mat=True, **BOOTH_SHOTS)
    result = reconstruct([c["path"] for c in on_mat], None, ReconstructionOptions(mode="FREE", stereo=False))
    calibrated, _, _ = score_figure(given.vertices, given.faces, V, F)
    free, f_score, junk = score_figure(into_truth_frame(result, on_mat, V, F), result.faces, V, F)
    print(f"free on the mat: {result.registered} of {result.total} cameras, hull {free:.3f} % F {f_score:.3f} "
          f"junk {junk:.2f} %, against {calibrated:.3f} % calibrated on the plain disc")
    assert result.registered == result.total
    # measured: 0.280 % against 0.280 %, junk 0.15 %
    assert free <= 1.15 * calibrated and junk <= 2.0


@pytest.mark.one_line
def test_turntable_cameras_of_plain_clay_come_from_the_steps_and_the_silhouettes(booth_biped):
    """The booth's plain figure: SIFT finds too little on it, so Turntable mode fits rings of equal
    steps to the silhouettes; the hull from those cameras is scored in the truth's frame (the photos
    fix it only up to a similarity)."""
    from bench_recon import into_truth_frame, score_figure

    V, F, cameras, given = booth_biped
    paths = [c["path"] for c in cameras]
    result = reconstruct(paths, None, ReconstructionOptions(mode="TURNTABLE", photos_per_turn=8, stereo=False))
    assert result.registered == len(paths) and any("turntable's equal steps" in w for w in result.warnings)
    assert not any("unreliable" in w for w in result.warnings)
    truth = {c["path"]: c for c in cameras}
    solved = camera_centres(result.cameras)
    s, R, t = igl.procrustes(solved, camera_centres([truth[c["path"]] for c in result.cameras]), True, False)
    error = np.linalg.norm(s * solved @ R + t - camera_centres([truth[c["path"]] for c in result.cameras]), axis=1)
    diagonal = bounding_box_diagonal(V)
    calibrated, _, _ = score_figure(given.vertices, given.faces, V, F)
    turntable, _, _ = score_figure(into_truth_frame(result, cameras, V, F), result.faces, V, F)
    print(f"turntable cameras {100 * error.mean() / diagonal:.2f} % of the diagonal off (worst "
          f"{100 * error.max() / diagonal:.2f} %); hull {turntable:.3f} % against {calibrated:.3f} % calibrated")
    # issue 12's target: the hull within 10 % of the calibrated one. The cameras came out 0.77 %
    # (worst 0.85 %) off on one machine and 1.82 % (worst 2.16 %) on another, from the same code
    # and packages: the fit follows small changes in the rendered photos. Scoring each ray by how
    # near it passes the hull (not hit or miss): 0.62 % (worst 0.72 %), hull 0.329 % against 0.324 %.
    # Polished by the outlines' tangency: 0.30 % (worst 0.31 %), hull 0.301 % against 0.299 %.
    assert error.max() < 0.02 * diagonal and turntable <= 1.1 * calibrated
