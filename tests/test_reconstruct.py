"""Reconstruction pieces that need no renders: silhouettes, turntable pairing, the real Middlebury rings."""

import numpy as np
import pytest

from core.errors import EStopError
from core.photos import linear_to_srgb, srgb_to_linear
from core.reconstruct import ReconstructionOptions, reconstruct, silhouette, turntable_pairs
from shared_data import require_shared


def disc_photo(centre, radius, figure_rgb, backdrop_rgb, size=(240, 320), supersample=4):
    """An anti-aliased disc (the exact area is pi r^2) as an 8-bit sRGB photo of the given sRGB
    colours; an edge pixel mixes them by its coverage in linear light, as a camera or a renderer does."""
    h, w = size
    ys, xs = np.mgrid[0:h * supersample, 0:w * supersample]
    inside = np.hypot((xs + 0.5) / supersample - centre[0], (ys + 0.5) / supersample - centre[1]) < radius
    coverage = inside.reshape(h, supersample, w, supersample).mean(axis=(1, 3))[..., None]
    mixed = coverage * srgb_to_linear(figure_rgb) + (1 - coverage) * srgb_to_linear(backdrop_rgb)
    return np.rint(255 * linear_to_srgb(mixed)).astype(np.uint8)


def test_silhouettes_keep_the_outline_even_when_the_figure_is_close_to_the_backdrop():
    for figure in ((0.95, 0.88, 0.67), (0.55, 0.2, 0.1)):  # cream on grey is barely above the threshold
        photo = disc_photo((150.3, 110.7), 62.4, np.array(figure), (0.81, 0.84, 0.86))
        mask = silhouette(photo, 0.12)
        area = np.pi * 62.4 ** 2
        assert abs(mask.sum() - area) < 0.005 * area


def test_a_silhouettes_distance_within_its_reach_is_exact_and_beyond_it_at_least_the_reach():
    from core.reconstruct import _signed_pixel_distance

    rng = np.random.default_rng(1)
    for shape, reach in (((60, 80), 3), ((120, 90), 12), ((50, 50), 40)):
        for _ in range(5):
            mask = np.zeros(shape, dtype=bool)
            r0, c0 = rng.integers(0, shape[0] // 2), rng.integers(0, shape[1] // 2)
            mask[r0:r0 + rng.integers(1, shape[0] // 2), c0:c0 + rng.integers(1, shape[1] // 2)] = True
            mask &= rng.random(shape) < 0.7  # ragged, with holes and specks
            full, near = _signed_pixel_distance(mask), _signed_pixel_distance(mask, reach)
            close = full < reach
            assert np.array_equal(near[close], full[close]) and (near[~close] >= reach).all()
            assert (near <= full).all()
    empty = np.zeros((20, 30), dtype=bool)
    assert np.array_equal(_signed_pixel_distance(empty, 3), _signed_pixel_distance(empty))


def _zero_radius(distance, centre, radius, rays=720):
    """Where the bilinear field ``distance`` crosses zero along rays from ``centre``, as the hull
    samples it (0.1 px either side of ``radius`` and more is searched)."""
    from core.reconstruct import _bilinear_inside

    angle = np.linspace(0, 2 * np.pi, rays, endpoint=False)
    lo, hi = np.full(rays, radius - 3.0), np.full(rays, radius + 3.0)
    for _ in range(30):
        mid = (lo + hi) / 2
        inside = _bilinear_inside(distance, centre[0] + mid * np.cos(angle), centre[1] + mid * np.sin(angle)) < 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return lo


def test_a_silhouettes_outline_runs_between_pixels_where_the_photo_puts_it():
    """Beside a paler backdrop (the booth's) to within a twentieth of a pixel. Beside a darker one
    a photo's values are read both as linear and as sRGB, the larger coverage kept (the hull's
    safe side, as the silhouette does), so the outline lies a little outside, nearer the truth
    than the pixels' borders but not always less far out."""
    from core.reconstruct import _bilinear_inside, _signed_pixel_distance, outline_coverage

    rng = np.random.default_rng(4)
    for figure, backdrop in (((0.55, 0.2, 0.1), (0.9, 0.9, 0.9)), ((0.8, 0.75, 0.6), (0.45, 0.47, 0.5)),
                             ((0.8, 0.75, 0.6), (0.02, 0.02, 0.02))):
        centre, radius = (150 + rng.random(), 110 + rng.random()), 40 + 30 * rng.random()
        photo = disc_photo(centre, radius, np.array(figure), np.array(backdrop))
        mask = silhouette(photo, 0.12)
        coverage = outline_coverage(photo, mask)
        at = (centre[0] - 0.5, centre[1] - 0.5)  # (in array coordinates, a pixel's centre is on its index)
        sharp = _zero_radius(_signed_pixel_distance(mask, 10), at, radius) - radius
        between = _signed_pixel_distance(mask, 10, coverage)
        fine = _zero_radius(between, at, radius) - radius
        print(f"backdrop {backdrop}: the outline's offset from the true circle (px): pixel borders mean "
              f"{sharp.mean():+.3f} |{np.abs(sharp).mean():.3f}| max {np.abs(sharp).max():.3f}; by coverage mean "
              f"{fine.mean():+.3f} |{np.abs(fine).mean():.3f}| max {np.abs(fine).max():.3f}")
        assert np.abs(sharp).mean() > 0.15  # (a check that the case needs it)
        assert np.abs(fine).max() < np.abs(sharp).max()
        if sum(figure) < sum(backdrop):
            assert np.abs(fine).mean() < 0.06 and abs(fine.mean()) < 0.03
        else:
            assert np.abs(fine).mean() < 0.8 * np.abs(sharp).mean() and 0 < fine.mean() <= sharp.mean() + 0.01
        # and it is a distance: a pixel out from the outline, one pixel
        angle = np.linspace(0, 2 * np.pi, 90, endpoint=False)
        out = _bilinear_inside(between, at[0] + (radius + 1) * np.cos(angle), at[1] + (radius + 1) * np.sin(angle))
        assert abs(out.mean() - 1.0) < 0.25


def test_coverage_moves_the_outline_but_never_turns_a_pixel_of_the_mask():
    from core.reconstruct import _signed_pixel_distance

    rng = np.random.default_rng(2)
    for shape in ((40, 60), (1, 30), (25, 25)):
        for _ in range(4):
            mask = rng.random(shape) < 0.6
            mask[: shape[0] // 2] |= rng.random() < 0.3  # sometimes touching the border, or all of it
            coverage = np.clip(mask + rng.normal(0, 0.4, shape), 0, 1)  # often disagreeing with it
            field = _signed_pixel_distance(mask, 4, coverage)
            assert np.isfinite(field).all() and (field[mask] <= 0).all() and (field[~mask] > 0).all()
    assert (_signed_pixel_distance(np.ones((8, 8), dtype=bool), 3, np.ones((8, 8))) < 0).all()


def test_silhouettes_fill_holes_unlike_the_backdrop_and_drop_specks():
    photo = disc_photo((150, 110), 60, np.array((0.6, 0.3, 0.1)), (0.1, 0.4, 0.1))
    photo[80:90, 140:150] = np.rint(photo[5, 5] + 0.3 * (photo[110, 150] - photo[5, 5].astype(float)))  # near it
    photo[120:130, 140:150] = photo[5, 5]        # the backdrop's own colour: paint, or a slit seen through
    photo[20:22, 300:302] = (200, 50, 50)        # dust on the backdrop
    mask = silhouette(photo, 0.12)
    assert mask[85, 145] and not mask[21, 301]
    # only the other photos can tell a slit from paint (settle_silhouette_holes): the hole stays
    assert not mask[122:128, 142:148].any() and mask[118, 145] and mask[132, 145]
    # on a black backdrop a hole of its colour is most often a shadowed crevice: filled
    photo = disc_photo((150, 110), 60, np.array((0.6, 0.3, 0.1)), (0.0, 0.0, 0.0))
    photo[120:130, 140:150] = 0
    assert silhouette(photo, 0.12)[122:128, 142:148].all()


def test_silhouettes_leave_out_shadows_on_the_backdrop_but_keep_dark_paint_and_grey_figures():
    backdrop = np.array((0.93, 0.94, 0.95))
    ys, xs = np.mgrid[0:240, 0:320]
    figure = np.hypot(xs - 160, ys - 100) < 50
    shadow = (np.hypot((xs - 185) / 70, (ys - 170) / 18) < 1) & ~figure  # soft light: 70-85 % of the backdrop
    paint = figure & (ys > 120)  # the figure's lower part painted nearly black
    for clay, grey in (((0.85, 0.45, 0.3), False), (0.65 * backdrop, True)):
        photo = np.empty((240, 320, 3))
        photo[:] = backdrop
        photo[shadow] = backdrop * (0.7 + 0.15 * (xs[shadow] - 115) / 140)[:, None]
        photo[figure] = clay
        photo[paint] = (0.08, 0.07, 0.07)
        mask = silhouette(np.rint(255 * photo).astype(np.uint8), 0.12)
        kept = mask[figure].mean()
        print(f"{'grey' if grey else 'clay'} figure: {100 * kept:.2f} % kept, {100 * mask[shadow].mean():.2f} % of "
              "the shadow taken for figure")
        assert kept > 0.995 and mask[paint].all()
        # a figure of the backdrop's own grey: no colour tells its shadow from it, and nothing of it is lost
        assert mask[shadow].mean() > 0.95 if grey else mask[shadow].mean() < 0.01


def test_silhouettes_leave_out_a_contact_shadow_tinted_by_the_figure_but_keep_its_own_shade():
    from core.reconstruct import _chroma

    backdrop = np.array((0.93, 0.94, 0.95))
    clay = np.array((0.85, 0.45, 0.3))
    ys, xs = np.mgrid[0:240, 0:320]
    figure = np.hypot(xs - 160, ys - 100) < 50
    shade = figure & (xs < 140)  # the figure's own dark side: its hue, a third of the light
    contact = (np.hypot((xs - 160) / 60, (ys - 160) / 14) < 1) & ~figure  # lit by light off the clay
    photo = np.empty((240, 320, 3))
    photo[:] = backdrop
    photo[figure] = clay
    photo[shade] = clay / 3
    tinted = 0.75 * (2 / 3 * backdrop + 1 / 3 * clay * backdrop.sum() / clay.sum())
    photo[contact] = tinted
    photo = np.rint(255 * photo).astype(np.uint8)
    share = _chroma(tinted, backdrop) / _chroma(clay, backdrop)
    mask = silhouette(photo, 0.12)
    print(f"shadow at {share:.2f} of the figure's chroma: {100 * mask[contact].mean():.2f} % taken for figure, "
          f"{100 * mask[figure].mean():.2f} % of the figure kept")
    assert 0.3 < share < 0.4  # was all taken for figure, as the booth's contact shadows between two feet
    beyond_outline = contact & (np.hypot(xs - 160, ys - 100) > 52)  # the outline's pixels are half each
    assert mask[beyond_outline].mean() < 0.01 and mask[contact].mean() < 0.03
    assert mask[figure].mean() > 0.995 and mask[shade].all()


def test_silhouettes_mark_a_dim_crevice_on_a_black_backdrop_doubtful_and_not_the_backdrop():
    ys, xs = np.mgrid[0:240, 0:320]
    figure = np.hypot(xs - 160, ys - 120) < 60
    crevice = figure & (abs(xs - 205) < 8) & (ys > 120)  # a shadowed cut into the outline: under the threshold
    photo = np.zeros((240, 320, 3))
    photo[figure] = 0.7
    photo[crevice] = 0.12
    mask, doubt = silhouette(np.rint(255 * photo).astype(np.uint8), 0.19, doubtful=True)
    assert mask[crevice].mean() < 0.01 and doubt[crevice].mean() > 0.99
    assert not doubt[~figure].any() and not (mask & doubt).any()


def test_silhouettes_doubt_a_pale_patch_of_the_figure_but_not_the_lit_turntable_beside_it():
    from core.reconstruct import _dilate

    # the booth's turntable, lit from above, is whiter than the backdrop and as far from it as a pale
    # patch of grey clay: only the patch lies on the way from the backdrop to the figure's colour
    backdrop = np.array((0.92, 0.95, 0.93))
    ys, xs = np.mgrid[0:240, 0:320]
    figure = np.hypot(xs - 160, ys - 100) < 50
    turntable = (np.hypot((xs - 160) / 120, (ys - 175) / 40) < 1) & ~figure
    patch = figure & (np.hypot(xs - 205, ys - 100) < 14)  # at the outline
    photo = np.empty((240, 320, 3))
    photo[:] = backdrop
    photo[turntable] = 1.0
    photo[figure] = 0.65 * backdrop
    photo[patch] = 0.88 * backdrop
    distance = np.linalg.norm(photo - backdrop, axis=2) / np.sqrt(3)
    assert 0.06 < distance[turntable].min() and distance[patch].max() < 0.12  # both nearer the threshold
    mask, doubt = silhouette(np.rint(255 * photo).astype(np.uint8), 0.12, doubtful=True)
    # (the outline's pixels are the coverage cut's, and the blur beside the figure no doubt)
    inner_patch = patch & (np.hypot(xs - 160, ys - 100) < 48) & ~_dilate(mask, 1)
    print(f"the patch: {100 * mask[inner_patch].mean():.1f} % figure, {100 * doubt[inner_patch].mean():.1f} % "
          f"doubtful; the turntable {100 * mask[turntable].mean():.2f} / {100 * doubt[turntable].mean():.2f} %")
    assert inner_patch.sum() > 300 and doubt[inner_patch].all()
    assert doubt[turntable].mean() < 0.01 and mask[turntable].mean() < 0.01


def test_silhouettes_leave_the_blur_beside_a_pale_backdrop_out_of_their_doubts():
    # an antialiased outline: the pixels under half coverage are the backdrop's, decided by the
    # coverage cut; as doubts they let a few views' rims be outvoted, and the hull keeps a skin
    ys, xs = np.mgrid[0:240, 0:320]
    coverage = np.clip((61 - np.hypot(xs + 0.5 - 160, ys + 0.5 - 120)) / 2, 0.0, 1.0)[..., None]  # (a 2-px blur)
    backdrop, clay = np.array((0.95, 0.95, 0.94)), np.array((0.75, 0.72, 0.69))  # grey clay, as the booth biped
    photo = np.rint(255 * (coverage * clay + (1 - coverage) * backdrop)).astype(np.uint8)
    mask, doubt = silhouette(photo, 0.12, doubtful=True)
    blur = (coverage[..., 0] > 0.2) & ~mask
    assert blur.sum() > 100  # the outline's under-half pixels, far enough from the backdrop to be doubted
    assert not doubt.any()  # (nor anything else: the rest is plain backdrop)
    assert abs(mask.sum() - coverage.sum()) < 0.01 * coverage.sum()


def test_silhouettes_keep_a_pale_figures_washed_out_lit_side_but_not_a_pale_grey_beside_it():
    rng = np.random.default_rng(4)
    backdrop = np.array((0.99, 0.99, 0.985))
    ys, xs = np.mgrid[0:240, 0:320]
    figure = np.hypot(xs - 150, ys - 120) < 60
    lit = figure & (xs > 170)  # cream clay under the key light: 0.07-0.09 from the backdrop, under the threshold
    glare = (np.hypot(xs - 235, ys - 120) < 25) & ~figure  # a pale grey reflector's glow touching the figure
    photo = np.empty((240, 320, 3))
    photo[:] = backdrop
    photo[figure] = (0.9, 0.72, 0.45)
    photo[lit] = (1.0, 0.93, 0.8) - 0.02 * ((xs[lit] - 170) / 40)[:, None]
    photo[glare] = 0.9 * backdrop
    photo += rng.normal(0, 0.004, photo.shape)
    mask = silhouette(np.rint(255 * np.clip(photo, 0, 1)).astype(np.uint8), 0.12)
    print(f"{100 * mask[lit].mean():.2f} % of the lit side kept, {100 * mask[glare].mean():.2f} % of the grey taken")
    assert mask[lit].mean() > 0.98 and mask[figure].mean() > 0.99
    assert mask[glare].mean() < 0.01


def test_turntable_pairs_wrap_around_and_link_the_rings():
    pairs = set(turntable_pairs(36, 18))
    assert (0, 17) in pairs and (0, 1) in pairs and (18, 35) in pairs  # the ring closes on itself
    assert (0, 18) in pairs and (17, 35) in pairs                      # the two heights are matched
    assert (0, 9) not in pairs and len(pairs) < 36 * 35 // 2 // 3  # exhaustive: 630


def middlebury_ring(name, par):
    from core.camera import read_middlebury_cameras

    return read_middlebury_cameras(require_shared("middlebury", name, par))


def novel_view_ious(name, par, stereo=True):
    """Reconstruct a Middlebury ring from its odd views; the cleaned mesh's silhouette IoU in
    each even (unseen) view, and the result."""
    from core.cleanup import clean_mesh
    from core.metrics import middlebury_box, middlebury_view_ious

    cameras = middlebury_ring(name, par)
    box = middlebury_box(require_shared("middlebury", name, "README.txt"))
    seen, unseen = cameras[0::2], cameras[1::2]
    result = reconstruct([c["path"] for c in seen], seen,
                         ReconstructionOptions(mode="CALIBRATED", silhouette_threshold=0.19, stereo=stereo))
    V, F, report = clean_mesh(result.vertices, result.faces, 5000)
    assert report.after.watertight
    ious = middlebury_view_ious(V, F, unseen, box)
    print(f"{name} {'stereo' if stereo else 'hull'}: novel-view IoU mean {np.mean(ious):.4f}, min {np.min(ious):.4f}")
    return ious, result


@pytest.mark.one_line
def test_the_middlebury_dino_from_its_odd_views_matches_the_silhouettes_of_the_even_ones():
    """Pure numpy, scipy and pycolmap (no Blender): run on the Blender 5.2 line only."""
    ious, result = novel_view_ious("dinoSparseRing", "dinoSR_par.txt")
    # the published calibration fits the photos: their SIFT points triangulate within a pixel
    assert result.reprojection_error < 1.0 and not result.warnings
    # measured 0.918 (min 0.843): eight views 45 degrees apart leave the hull wide between them, and
    # the untextured plaster gives stereo nothing to match (issue 4's target of 0.965 is withdrawn)
    assert ious.mean() >= 0.90 and ious.min() > 0.83


@pytest.mark.one_line
def test_stereo_on_the_sparse_temple_ring_keeps_what_the_hull_has():
    """Pure numpy, scipy and pycolmap (no Blender): run on the Blender 5.2 line only."""
    hull, _ = novel_view_ious("templeSparseRing", "templeSR_par.txt", stereo=False)
    stereo, _ = novel_view_ious("templeSparseRing", "templeSR_par.txt")
    # measured: hull 0.936, stereo 0.936; when any one depth map could carve, stereo's mismatches
    # at 45 degrees cut into the columns and steps (0.911, every unseen view below the hull's)
    assert stereo.mean() >= hull.mean() - 0.003 and (stereo >= hull - 0.005).all()


def test_cancel_stops_inside_pycolmaps_feature_extraction(tmp_path):
    import threading
    import time

    from core.reconstruct import _extract_features, image_names

    # both rings (32 photos): an extraction long enough that stopping inside it shows
    cameras = (middlebury_ring("dinoSparseRing", "dinoSR_par.txt")
               + middlebury_ring("templeSparseRing", "templeSR_par.txt"))
    paths = [c["path"] for c in cameras]
    options = ReconstructionOptions(mode="CALIBRATED")
    began = time.perf_counter()
    _extract_features(str(tmp_path / "database.db"), *image_names(paths), options, None, False)
    extraction = time.perf_counter() - began

    moments = {}

    def progress(fraction, message):  # cancel from the watcher, while pycolmap extracts
        if "Finding features" in message:
            moments.setdefault("extracting", time.perf_counter())
            if threading.current_thread() is not threading.main_thread():
                moments.setdefault("asked", time.perf_counter())
        return "asked" not in moments

    with pytest.raises(EStopError, match="cancelled"):
        reconstruct(paths, cameras, options, progress)
    stopped = time.perf_counter()
    print(f"stopped {stopped - moments['asked']:.2f} s after the request, {stopped - moments['extracting']:.2f} s "
          f"into an extraction that takes {extraction:.1f} s")
    assert stopped - moments["extracting"] < 0.6 * extraction


@pytest.mark.one_line
def test_cancel_during_the_stereo_drops_the_depth_maps_not_begun(monkeypatch):
    """Pure numpy and pycolmap (no Blender): run on the Blender 5.2 line only."""
    import time

    import core.reconstruct as reconstruction

    cameras = middlebury_ring("dinoSparseRing", "dinoSR_par.txt")[::2]  # 8 photos
    swept = []
    sweep = reconstruction.plane_sweep_depth

    def counted(index, *args):  # the real sweep, counted, each taking 2 s at least (1.3 s at most here)
        swept.append(index)
        began = time.perf_counter()
        depth = sweep(index, *args)
        time.sleep(max(0.0, 2.0 - (time.perf_counter() - began)))
        return depth

    monkeypatch.setattr(reconstruction, "plane_sweep_depth", counted)
    with pytest.raises(EStopError, match="cancelled"):
        reconstruct([c["path"] for c in cameras], cameras, ReconstructionOptions(mode="CALIBRATED"),
                    lambda fraction, message: not message.startswith("Depth map 1 of"))
    # two maps are made at once, and each thread that finishes one begins the next before the cancel
    # is seen: the first two maps and the two after them, of 8
    assert 1 <= len(swept) <= 4 < len(cameras)


def test_the_calibration_check_tells_too_little_texture_from_a_calibration_that_does_not_fit(tmp_path):
    import pycolmap

    from core.metrics import mesh_mask
    from core.reconstruct import _Steps, triangulate_given_cameras

    def check(cameras):
        steps = _Steps(None, False)
        steps.begin("cameras", "Checking")
        return triangulate_given_cameras(cameras, ReconstructionOptions(mode="CALIBRATED"), steps)

    temple = [dict(c, width=640, height=480) for c in middlebury_ring("templeSparseRing", "templeSR_par.txt")[0::2]]
    fits = check(temple)
    assert fits.verdict is None and fits.points >= 10 and fits.reprojection_error < 1.0
    # the photos in another order than their cameras: textured photos, so the check can tell
    shuffled = [dict(c, path=temple[(i + 3) % len(temple)]["path"]) for i, c in enumerate(temple)]
    wrong = check(shuffled)
    assert wrong.matches >= wrong.MIN_MATCHES and "does not fit" in wrong.verdict
    # a flat-painted ball on a plain backdrop: nothing to match but its outline
    V = np.array([[0, 0.08, 0]]) + 0.04 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    plain = []
    for i, camera in enumerate(temple):
        photo = np.full((480, 640, 3), 40, dtype=np.uint8)
        ball = mesh_mask(V, F, camera)
        assert ball.mean() > 0.01  # in view
        photo[ball] = (180, 120, 90)
        path = tmp_path / f"ball{i}.png"
        pycolmap.Bitmap.from_array(photo).write(str(path))
        plain.append(dict(camera, path=str(path)))
    untextured = check(plain)
    assert untextured.matches < untextured.MIN_MATCHES and "too little texture" in untextured.verdict
    # another key pose's booth cameras (Turntable, 'Same Booth As'): the message names them, not a file
    from dataclasses import replace

    from core.reconstruct import BOOTH_CAMERAS
    assert "check the booth's cameras" in replace(untextured, **BOOTH_CAMERAS).verdict
    assert "clear 'Same Booth As'" in replace(wrong, **BOOTH_CAMERAS).verdict
    print(f"fits {fits}; shuffled {wrong}; plain {untextured}")


@pytest.mark.one_line
def test_a_consensus_hull_keeps_what_one_bad_silhouette_cuts_away():
    import igl

    from core.metrics import mesh_mask
    from core.reconstruct import figure_grid, hull_field

    V, F = igl.read_triangle_mesh(str(require_shared("cheburashka", "cheburashka_rest.obj")))
    V = V - V.mean(axis=0)
    cameras = []
    for k in range(24):  # one ring around the figure, 15 degrees apart
        a = 2 * np.pi * k / 24
        eye = 3.0 * np.array([np.sin(a), -np.cos(a), 0.35])
        forward = -eye / np.linalg.norm(eye)
        right = np.cross(forward, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        R = np.stack([right, np.cross(forward, right), forward])
        K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
        cameras.append({"K": K, "R": R, "t": -R @ eye, "width": 320, "height": 240})
    masks = [mesh_mask(V, F, c) for c in cameras]
    bad = [m.copy() for m in masks]
    bad[5][:, :160] = False  # one photo misses half the figure (a dark side on a dark backdrop)

    def volume(masks, dissent):
        grid = figure_grid(cameras, masks, 64, dissent)
        return (hull_field(grid, cameras, masks, dissent) < 0).sum() * grid.spacing ** 3

    def doubtful_volume(masks, doubts):  # only the doubtful pixels may be outvoted, by 2 of 24
        loose = [m | d for m, d in zip(masks, doubts)]
        grid = figure_grid(cameras, masks, 64, 1 / 12, loose)
        return (hull_field(grid, cameras, masks, 1 / 12, loose) < 0).sum() * grid.spacing ** 3

    true_hull = volume(masks, 0.0)
    missed = [b != m for b, m in zip(bad, masks)]
    none = [np.zeros_like(m) for m in masks]
    kept, cut, clean = doubtful_volume(bad, missed), doubtful_volume(bad, none), doubtful_volume(masks, none)
    print(f"doubtful pixels outvoted: the bad photo's {kept:.4f}; the bad photo's as clear backdrop {cut:.4f}, "
          f"exact silhouettes {clean:.4f}")
    assert kept > 0.97 * true_hull and cut < 0.8 * true_hull and clean == true_hull
    strict, consensus, price = volume(bad, 0.0), volume(bad, 1 / 12), volume(masks, 1 / 12)
    print(f"hull volume: exact silhouettes {true_hull:.4f} ({price:.4f} with consensus), one bad photo "
          f"{strict:.4f}, with consensus {consensus:.4f}")
    assert strict < 0.8 * true_hull       # every view carves: the bad photo cuts half the figure away
    assert consensus > 0.97 * true_hull   # two of 24 may disagree: nothing is cut
    # its price: what only one or two views carve stays (measured 12 % more volume at 64 voxels)
    assert consensus < 1.2 * true_hull and abs(consensus - price) < 0.03 * true_hull


def sphere_depth_maps(cameras, radius, noise, rng, dent=None):
    """Each camera's depth map (camera z) of a sphere of ``radius`` at the origin, plus Gaussian
    ``noise``; ``dent``: (direction, radius) of a ball bitten out of the sphere's side."""
    from core.reconstruct import _centre, pixel_rays

    maps = []
    for cam in cameras:
        v, u = np.mgrid[0:cam["height"], 0:cam["width"]] + 0.5
        rays = pixel_rays(cam, u.ravel(), v.ravel())
        C = _centre(cam)
        a, b = (rays * rays).sum(1), 2 * rays @ C
        z = np.full(len(rays), np.nan)
        hit = b * b - 4 * a * (C @ C - radius ** 2) > 0
        z[hit] = (-b[hit] - np.sqrt(b[hit] ** 2 - 4 * a[hit] * (C @ C - radius ** 2))) / (2 * a[hit])
        if dent is not None:  # march on inside the bitten ball until its far wall
            centre, r = dent
            c = C - centre
            bb, cc = 2 * rays @ c, c @ c - r ** 2
            inside = hit & (bb * bb - 4 * a * cc > 0)
            far = (-bb + np.sqrt(np.maximum(bb * bb - 4 * a * cc, 0))) / (2 * a)
            near = (-bb - np.sqrt(np.maximum(bb * bb - 4 * a * cc, 0))) / (2 * a)
            inside &= (near <= z) & (far > z)
            z[inside] = far[inside]
        maps.append((z + noise * rng.standard_normal(len(z))).reshape(u.shape))
    return maps


def test_fusion_carves_a_bitten_hollow_but_gives_back_a_surface_the_hull_already_fits():
    """Fusing depth maps of what the hull already is gives the hull back, not a surface leaning
    inward (along a ray, a voxel is further from the surface than along the normal: measured
    -0.105 voxels when the maps' distances were taken along their rays); a hollow the hull does
    not see is still carved."""
    from core.reconstruct import VoxelGrid, fuse_depths
    from core.turntable import ring_of_cameras

    radius, n = 1.0, 48
    spacing = 2.6 * radius / n
    grid = VoxelGrid(np.full(3, -1.3 * radius), spacing, (n + 1,) * 3)
    P = grid.points()
    hull = np.clip((np.linalg.norm(P, axis=1) - radius) / grid.truncation, -1.0, 1.0)
    cameras = (ring_of_cameras(12, 15.0, 4.0, 0.0, 0.0, 1, 300.0, 160, 160)
               + ring_of_cameras(12, 45.0, 4.0, 0.0, 0.2, 1, 300.0, 160, 160))
    rng = np.random.default_rng(0)
    directions = rng.standard_normal((4000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    steps = np.linspace(0.6 * radius, 1.2 * radius, 601)

    def surface_radius(field_):  # where the field crosses zero along each direction
        values = grid.sample(field_, (directions[:, None, :] * steps[None, :, None]).reshape(-1, 3)).reshape(
            len(directions), len(steps))
        first = np.argmax(values >= 0, axis=1)
        return steps[first]

    noisy = fuse_depths(grid, hull, cameras, sphere_depth_maps(cameras, radius, 0.4 * spacing, rng), 1)
    shift = (surface_radius(noisy) - surface_radius(hull)) / spacing
    print(f"maps of the hull's own sphere, 0.4 voxels of noise: the surface moves {shift.mean():+.3f} voxels")
    side = np.array([0.0, -1.0, 0.0])
    dent = (side * 1.25 * radius, 0.5 * radius)  # 0.25 radii deep
    carved = fuse_depths(grid, hull, cameras, sphere_depth_maps(cameras, radius, 0.4 * spacing, rng, dent), 1)
    depth = radius - surface_radius(carved)[directions @ side > 0.999].mean()
    print(f"the bitten hollow: carved {depth / radius:.3f} radii deep of 0.25")
    assert abs(depth - 0.25 * radius) < 0.5 * spacing
    assert abs(shift.mean()) < 0.05


def test_sfm_cameras_of_a_turntable_land_in_the_frame_of_its_steps():
    """SfM leaves the turn and the scale of a ring free; key poses of one booth need one frame."""
    from core.reconstruct import _centre, turntable_frame
    from core.turntable import ring_of_cameras

    solved = ring_of_cameras(8, 20.0, 3.7, 0.0, 0.9, 1, 800.0, 640, 480)  # another turn and size
    for i, camera in enumerate(solved):
        camera["path"] = f"photo{i}.png"
    placed = turntable_frame(solved, [c["path"] for c in solved])
    steps = ring_of_cameras(8, 20.0, 1.0, 0.0, 0.0, 1, 800.0, 640, 480)
    assert np.abs(np.array([_centre(c) for c in placed]) - np.array([_centre(c) for c in steps])).max() < 1e-9


def test_a_later_key_pose_reuses_the_booth_cameras_photo_by_photo():
    from core.turntable import ring_of_cameras, same_booth_cameras

    booth = [dict(c, path=f"/shoot/pose_a/IMG_{i:02d}.jpg") for i, c in
             enumerate(ring_of_cameras(12, 20.0, 1.0, 0.0, 0.0, 1, 800.0, 640, 480))]
    del booth[5]  # a photo of the first pose that got no camera
    booth_paths = [f"/shoot/pose_a/IMG_{i:02d}.jpg" for i in range(12)]
    paths = [f"/shoot/pose_b/IMG_{i + 40:02d}.jpg" for i in range(12)]
    cameras, used = same_booth_cameras(booth[::-1], booth_paths, paths)  # in any order
    assert used == paths[:5] + paths[6:] and [c["path"] for c in cameras] == used
    assert all(np.array_equal(c["R"], b["R"]) and np.array_equal(c["t"], b["t"]) for c, b in zip(cameras, booth))
    with pytest.raises(EStopError, match="has 11 photos and Pose A, whose booth cameras it reuses, 12"):
        same_booth_cameras(booth, booth_paths, paths[:11], "Pose A")
    with pytest.raises(EStopError, match="reconstruct it first"):
        same_booth_cameras(booth[:2], booth_paths, paths)


def _ring_cameras(elevations, per_ring=12, distance=3.0, target=(0.0, 0.0, 0.0)):
    """Cameras on rings about +Z looking at ``target``, 320x240."""
    cameras = []
    for elevation in elevations:
        for k in range(per_ring):
            a, e = 2 * np.pi * (k + 0.5 * (elevation < 0)) / per_ring, np.radians(elevation)
            eye = np.asarray(target) + distance * np.array([np.cos(e) * np.sin(a), -np.cos(e) * np.cos(a), np.sin(e)])
            forward = (np.asarray(target) - eye) / np.linalg.norm(np.asarray(target) - eye)
            right = np.cross(forward, [0, 0, 1.0])
            right /= np.linalg.norm(right)
            R = np.stack([right, np.cross(forward, right), forward])
            K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
            cameras.append({"K": K, "R": R, "t": -R @ eye, "width": 320, "height": 240})
    return cameras


@pytest.mark.one_line
def test_the_ground_and_the_contact_shadow_are_cut_away_and_the_figure_kept():
    """A figure standing on z = 0 with a dark shadow on the ground round its feet (in every
    silhouette, as on a white turntable), photographed from two rings above: the hull below the
    ground (a cone no photo can carve) is cut, nothing of the figure above it."""
    import igl

    from core.metrics import mesh_mask
    from core.reconstruct import cut_below_ground, figure_grid, ground_height, ground_plane, hull_field

    V, F = igl.read_triangle_mesh(str(require_shared("cheburashka", "cheburashka_rest.obj")))
    V = V - [*V[:, :2].mean(axis=0), V[:, 2].min()]
    height = V[:, 2].max()
    feet = V[V[:, 2] < 0.02 * height]
    centre = feet[:, :2].mean(axis=0)
    radius = np.linalg.norm(feet[:, :2] - centre, axis=1).max() + 0.15 * height
    a = np.linspace(0, 2 * np.pi, 65)[:-1]
    shadow = np.vstack([[*centre, 0.0], np.c_[centre + radius * np.c_[np.cos(a), np.sin(a)], np.zeros(64)]])
    fan = np.c_[np.zeros(64, dtype=int), 1 + np.arange(64), 1 + (np.arange(64) + 1) % 64]
    cameras = _ring_cameras((15.0, 40.0), target=(0.0, 0.0, 0.4 * height))
    masks = [mesh_mask(V, F, c) | mesh_mask(shadow, fan, c) for c in cameras]
    grid = figure_grid(cameras, masks, 96)
    hull = hull_field(grid, cameras, masks)
    z = grid.points()[:, 2]
    ground = ground_height(grid, hull, cameras, masks, np.array([0.0, 0.0, 1.0]))
    up, height = ground_plane(grid, hull, cameras, masks)
    assert np.allclose(up, (0, 0, 1)) and height == ground
    cut = cut_below_ground(grid, hull, (up, height))
    below, above = z < -grid.spacing, z > grid.spacing
    print(f"ground found at {ground / grid.spacing:+.2f} voxels; hull voxels below the ground "
          f"{(hull[below] < 0).sum()} -> {(cut[below] < 0).sum()}, above {(hull[above] < 0).sum()} -> "
          f"{(cut[above] < 0).sum()}")
    assert -grid.spacing <= ground <= 0.5 * grid.spacing
    assert (hull[below] < 0).sum() > 100 and not (cut[below] < 0).any()  # measured 206 voxels of cone
    assert np.array_equal(cut[above] < 0, hull[above] < 0)


@pytest.mark.one_line
def test_a_figure_seen_from_below_too_keeps_its_underside():
    """Cameras above and below a floating figure: its underside is seen, there is no ground to cut."""
    import igl

    from core.metrics import mesh_mask
    from core.reconstruct import figure_grid, ground_plane, hull_field

    V, F = igl.read_triangle_mesh(str(require_shared("cheburashka", "cheburashka_rest.obj")))
    V = V - V.mean(axis=0)
    cameras = _ring_cameras((-35.0, 20.0))
    masks = [mesh_mask(V, F, c) for c in cameras]
    grid = figure_grid(cameras, masks, 96)
    assert ground_plane(grid, hull_field(grid, cameras, masks), cameras, masks) is None


def _grid_surface(point, n_u, n_v):
    """A closed surface from a periodic (u, v) parametrisation ``point(u, v)`` (u, v in [0, 2 pi))."""
    u, v = np.meshgrid(2 * np.pi * np.arange(n_u) / n_u, 2 * np.pi * np.arange(n_v) / n_v, indexing="ij")
    V = point(u.ravel(), v.ravel())
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="ij")
    a, b = i * n_v + j, ((i + 1) % n_u) * n_v + j
    c, d = ((i + 1) % n_u) * n_v + (j + 1) % n_v, i * n_v + (j + 1) % n_v
    return V, np.concatenate([np.c_[a.ravel(), b.ravel(), c.ravel()], np.c_[a.ravel(), c.ravel(), d.ravel()]])


def _front_faces(V, F, camera):
    """Per pixel the nearest face a camera sees there (-1: none), by a z-buffer."""
    from core.metrics import covered_pixels

    z = V @ camera["R"][2] + camera["t"][2]
    depth = np.full(camera["height"] * camera["width"], np.inf)
    face = np.full(len(depth), -1)
    for faces, row, col, weights in covered_pixels(V, F, camera):
        pixel, zz = row * camera["width"] + col, np.einsum("nk,nk->n", weights, z[F[faces]])
        np.minimum.at(depth, pixel, zz)
        nearest = zz == depth[pixel]
        face[pixel[nearest]] = faces[nearest]
    return face.reshape(camera["height"], camera["width"])


@pytest.mark.one_line
def test_holes_in_silhouettes_that_other_photos_see_as_solid_are_filled_and_see_through_holes_kept():
    """A pale patch of paint on a ball, as light as the backdrop, leaves a hole in every silhouette
    that shows it; a ring standing beside it has a real hole. Filled: the patch's holes, so the hull
    has no tunnel through the ball. Kept open: the ring's hole. Nothing is added beyond the true
    silhouettes."""
    from core.reconstruct import figure_grid, hull_field, settle_silhouette_holes

    ring_V, ring_F = _grid_surface(lambda u, v: np.c_[(0.35 + 0.12 * np.cos(v)) * np.cos(u) - 0.6,
                                                      0.12 * np.sin(v), (0.35 + 0.12 * np.cos(v)) * np.sin(u) + 0.5],
                                   48, 16)
    ball_V, ball_F = _grid_surface(lambda u, v: np.c_[0.55 + 0.35 * np.sin(v / 2) * np.cos(u),
                                                      0.35 * np.sin(v / 2) * np.sin(u), 0.45 + 0.35 * np.cos(v / 2)],
                                   40, 48)
    V, F = np.vstack([ring_V, ball_V]), np.vstack([ring_F, ball_F + len(ring_V)])
    centroids = V[F].mean(axis=1)
    outward = (centroids - [0.55, 0.0, 0.45]) / 0.35
    pale = (np.arange(len(F)) >= len(ring_F)) & (outward @ np.array([0.0, -0.94, 0.34]) > np.cos(np.radians(20)))
    cameras = _ring_cameras((15.0, 40.0), target=(0.0, 0.0, 0.45))
    faces = [_front_faces(V, F, c) for c in cameras]
    exact = [f >= 0 for f in faces]
    separated = [(f >= 0) & ~pale[f] for f in faces]  # the patch looks like the backdrop
    settled = settle_silhouette_holes(cameras, separated)

    def inside(masks):
        grid = figure_grid(cameras, masks, 96)
        points = grid.points()
        hull = hull_field(grid, cameras, masks) < 0
        ball = np.linalg.norm(points - [0.55, 0.0, 0.45], axis=1) < 0.3
        hole = (np.hypot(points[:, 0] + 0.6, points[:, 2] - 0.5) < 0.15) & (np.abs(points[:, 1]) < 0.1)
        return hull[ball].mean(), hull[hole].mean()

    (ball_exact, hole_exact), (ball_separated, _), (ball_settled, hole_settled) = map(inside, (exact, separated,
                                                                                               settled))
    print(f"ball's inside in the hull: exact silhouettes {100 * ball_exact:.1f} %, separated {100 * ball_separated:.1f} "
          f"%, settled {100 * ball_settled:.1f} %; the ring's hole in the hull {100 * hole_exact:.1f} % -> "
          f"{100 * hole_settled:.1f} %")
    assert ball_exact == 1.0 and ball_separated < 0.9   # the patch's holes tunnel through the ball
    # measured 27.7 -> 93.7 %: what is left are the views where the patch meets the ball's outline,
    # a bay open to the backdrop, which is left as it is
    assert ball_settled > 0.9
    assert hole_exact < 0.01 and hole_settled < 0.01   # the ring's hole stays open
    added = max((s & ~e).sum() / e.sum() for s, e in zip(settled, exact))
    print(f"added beyond the true silhouette: {100 * added:.2f} % of its area at most")
    assert added < 0.005


def test_turntable_coherence_peaks_at_the_true_rings_and_its_cache_changes_nothing():
    """The turntable fit's objective, on a figure's exact silhouettes from two rings of 8: highest
    at the true cameras, lower for a second ring a little off in each of its unknowns; a score
    from cached views is the score of the same cameras computed afresh."""
    from core.metrics import mesh_mask
    from core.procedural import clay_figure
    from core.turntable import _Coherence, ring_of_cameras

    V, F, _ = clay_figure("quadruped", "plain", seed=3)
    V = (V - [0.0, 0.0, 0.5 * V[:, 2].max()]) / (3.0 * np.ptp(V, axis=0).max())  # in the fit's frame: rings at 1

    def rings(elevation=40.0, distance=1.0, height=0.0, start=0.0):
        return (ring_of_cameras(8, 15.0, 1.0, 0.0, 0.0, 1, 600.0, 320, 240) +
                ring_of_cameras(8, elevation, distance, height, start, 1, 600.0, 320, 240))

    truth = rings()
    masks = [mesh_mask(V, F, c) for c in truth]
    score = _Coherence(masks)
    best = score(truth, range(16))
    assert best > 0.98  # a coarse hull (40 voxels) still explains nearly every silhouette pixel
    for off in (dict(elevation=35.0), dict(distance=1.1), dict(height=0.03), dict(start=0.1)):
        assert score(rings(**off), range(16)) < best - 1e-3, off
    again = rings(height=0.01)  # its first ring's views come from the cache, its second's are new
    assert score(again, range(16)) == _Coherence(masks)(again, range(16))


@pytest.mark.one_line
def test_the_turntable_fit_explains_a_ring_in_order_and_not_one_out_of_order():
    """The fit's coherence is what the 'unreliable cameras' warning reads (below 0.85): a ring of
    exact silhouettes in photo order fits its equal steps; the same photos shuffled fit none. The
    focal length comes from the outlines' tangency (the coarse hull's coherence alone: 15 % off)."""
    from core.metrics import mesh_mask
    from core.procedural import clay_figure
    from core.turntable import ring_of_cameras, turntable_cameras

    V, F, _ = clay_figure("biped", "plain", seed=1)
    V = V - [0.0, 0.0, 0.5 * V[:, 2].max()]
    truth = ring_of_cameras(8, 20.0, 3.0 * np.ptp(V, axis=0).max(), 0.0, 0.0, 1, 400.0, 320, 240)
    masks = [mesh_mask(V, F, c) for c in truth]
    fit = turntable_cameras(masks, 8)
    shuffled = turntable_cameras([masks[i] for i in (0, 3, 1, 6, 2, 7, 5, 4)], 8)
    print(f"coherence in order {fit.coherence:.3f} (elevation {fit.elevations[0]:.1f}, focal {fit.focal_px:.0f} px); "
          f"shuffled {shuffled.coherence:.3f}")
    assert fit.coherence > 0.88 and abs(fit.elevations[0] - 20.0) < 1.0 and abs(fit.focal_px / 400.0 - 1) < 0.05
    assert shuffled.coherence < 0.85


def _on_the_mat(cameras, textured=True):
    """Photos of a plain clay ball (radius 0.5, on z = 0) standing on a turntable mat of radius 1.2
    (or a plain grey disc), before a white backdrop, by casting each pixel's ray; and the ball's pixels."""
    from core.mat import turntable_mat
    from core.reconstruct import _centre, pixel_rays

    pattern = turntable_mat(512).astype(np.float64) if textured else np.full((512, 512, 3), 200.0)
    photos, balls = [], []
    for cam in cameras:
        v, u = np.mgrid[0:cam["height"], 0:cam["width"]]
        rays = pixel_rays(cam, u.ravel() + 0.5, v.ravel() + 0.5)
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        C = _centre(cam)
        offset = C - (0.0, 0.0, 0.5)
        b = rays @ offset
        hit = b * b - (offset @ offset - 0.25)
        ball = hit > 0
        normal = offset + rays * (-b - np.sqrt(np.maximum(hit, 0)))[:, None]
        grey = 0.35 + 0.5 * np.clip(normal @ np.array([0.3, -0.5, 0.8]) / 0.5 / np.linalg.norm([0.3, -0.5, 0.8]), 0, 1)
        ground = C + rays * (-C[2] / rays[:, 2])[:, None]
        on_mat = ~ball & (rays[:, 2] < 0) & (np.hypot(ground[:, 0], ground[:, 1]) < 1.2)
        photo = np.full((len(rays), 3), 245.0)
        photo[ball] = 255 * grey[ball, None] * (0.85, 0.82, 0.78)
        col = np.clip((ground[on_mat, :2] / 2.4 + 0.5) * 511, 0, 511).astype(int)
        photo[on_mat] = pattern[511 - col[:, 1], col[:, 0]]
        photos.append(np.rint(photo).reshape(cam["height"], cam["width"], 3).astype(np.uint8))
        balls.append(ball.reshape(cam["height"], cam["width"]))
    return photos, balls


def test_a_textured_mat_under_the_figure_is_found_on_its_plane_and_taken_away_and_the_figure_kept():
    from core.reconstruct import ground_pixels

    cameras = _ring_cameras((15.0, 40.0), per_ring=12, distance=4.0, target=(0.0, 0.0, 0.4))
    photos, balls = _on_the_mat(cameras)
    masks = [(np.abs(p.astype(int) - 245).sum(axis=2) > 30) | b for p, b in zip(photos, balls)]
    spacing = 0.02
    flat, (up, height) = ground_pixels(cameras, photos, masks, (np.array([0.0, 0.0, 1.0]), -0.05), spacing)
    mat = [m & ~b for m, b in zip(masks, balls)]
    taken = sum((f & m).sum() for f, m in zip(flat, mat)) / sum(m.sum() for m in mat)
    lost = sum((f & b).sum() for f, b in zip(flat, balls)) / sum(b.sum() for b in balls)
    print(f"ground settled at {height / spacing:+.2f} voxels (started at -2.5); {100 * taken:.1f} % of the mat's "
          f"pixels taken, {100 * lost:.3f} % of the ball's")
    assert abs(height) <= 0.25 * spacing
    # the mat's textured edges by the patches (47 % of it), its plain blobs by their colour; the
    # ball, which touches the mat, keeps its pixels
    assert taken > 0.9 and lost < 0.001
    # a plain disc gives nothing to match: no mat, nothing taken
    photos, balls = _on_the_mat(cameras, textured=False)
    masks = [(np.abs(p.astype(int) - 245).sum(axis=2) > 30) | b for p, b in zip(photos, balls)]
    assert ground_pixels(cameras, photos, masks, (np.array([0.0, 0.0, 1.0]), 0.0), spacing) is None


def test_the_turntable_mat_gives_sift_a_thousand_features_where_plain_clay_gives_none():
    import pycolmap

    from core.mat import turntable_mat

    mat = turntable_mat(768)
    corner = mat[:40, :40]
    sift = pycolmap.FeatureExtractor.create(device=pycolmap.Device.cpu)
    keypoints, _ = sift.extract(pycolmap.Bitmap.from_array(mat).clone_as_grey())
    plain, _ = sift.extract(pycolmap.Bitmap.from_array(np.full_like(mat, 180)).clone_as_grey())
    print(f"SIFT: {len(keypoints)} features on the mat, {len(plain)} on plain clay")
    assert len(keypoints) > 1000 and len(plain) == 0 and (corner == 255).all()
    assert not np.array_equal(turntable_mat(256, seed=1), turntable_mat(256))
    with pytest.raises(EStopError, match="64 to 12000"):
        turntable_mat(10)


def test_depth_maps_are_made_with_a_depth_pixel_nearest_half_a_voxel_wide():
    """Depth maps coarser than the voxels lose what the hull's grid could hold (the painted booth
    figure at 480x360, a voxel 1.9 photo pixels: 0.160 % Chamfer at scale 2, 0.141 % at 1); finer
    ones only cost time and false matches. ``stereo_scale`` 0 chooses by the cameras and the grid."""
    from core.reconstruct import VoxelGrid, stereo_pixel_scale

    cameras = _ring_cameras((15.0, 40.0))  # 300 px focal length at 3 units: 100 photo pixels a unit
    chosen = {}
    for pixels_per_voxel in (1.0, 1.9, 3.0, 4.2, 6.0, 8.0):
        spacing = pixels_per_voxel / 100.0
        grid = VoxelGrid(np.full(3, -spacing * 40), spacing, (81, 81, 81))
        chosen[pixels_per_voxel] = stereo_pixel_scale(cameras, grid)
    assert chosen == {1.0: 1, 1.9: 1, 3.0: 2, 4.2: 2, 6.0: 3, 8.0: 4}
    assert ReconstructionOptions().stereo_scale == 0


def test_a_clay_figure_with_its_hollows_filled_has_the_same_outline_and_more_volume():
    """bench-recon scores the truth with its hollows filled (what a surface that misses them is at
    best): the same figure, the same box (what the silhouettes show), about 0.8 % more volume."""
    from core.metrics import areas_and_volumes
    from core.procedural import clay_figure

    for build in ("biped", "quadruped"):
        V, F, _ = clay_figure(build, "plain", seed=1, resolution=64)
        Vf, Ff, _ = clay_figure(build, "plain", seed=1, resolution=64, hollows=False)
        spacing = np.ptp(V, axis=0).max() / 64
        assert np.abs(V.min(axis=0) - Vf.min(axis=0)).max() < spacing
        assert np.abs(V.max(axis=0) - Vf.max(axis=0)).max() < spacing
        volume = areas_and_volumes([V], F)[1][0]
        filled = areas_and_volumes([Vf], Ff)[1][0]
        print(f"{build}: filled volume / hollowed {filled / volume:.4f}")
        assert 1.002 < filled / volume < 1.05
