"""Cameras of a turntable capture from the silhouettes alone, for figures too plain to match.

A booth turns the figure by equal steps before cameras that stand still, aimed at the turntable's
axis: in the figure's frame, the photos of one camera height lie on a ring, ``photos_per_turn``
equal steps apart. What is left to find is a few numbers per ring (its elevation, and for the
rings after the first their distance, aim height and the azimuth they start at), the direction of
the turn and, without EXIF, the focal length. They are found by silhouette coherence: with the
right cameras every silhouette pixel's ray meets the visual hull the silhouettes carve; with wrong
ones the hull shrinks and rays miss it. That coarse fit is then polished by epipolar tangency of
the outlines, which holds the focal length the coarse hull cannot. The first ring fixes the
frame: the axis is +Z, its camera 0 looks along +Y from distance 1 at the origin.
"""

import os
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .errors import EStopError


@dataclass
class TurntableFit:
    cameras: list        # dicts K, R, t, width, height, in photo order
    coherence: float     # share of silhouette pixels whose rays meet the hull (1: all explained)
    elevations: list     # degrees, per ring
    focal_px: float
    direction: int       # +1: the figure turns clockwise seen from above (the cameras anticlockwise)


def look_at_camera(eye, target, focal_px, width, height):
    eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    R = np.stack([right, np.cross(forward, right), forward])
    K = np.array([[focal_px, 0.0, width / 2], [0.0, focal_px, height / 2], [0.0, 0.0, 1.0]])
    return {"K": K, "R": R, "t": -R @ eye, "width": width, "height": height}


def ring_of_cameras(count, elevation, distance, height, start, direction, focal_px, width, height_px):
    """``count`` cameras equally spaced on a ring about the Z axis, each aimed at (0, 0, height)."""
    e = np.radians(elevation)
    cameras = []
    for k in range(count):
        a = start + direction * 2 * np.pi * k / count
        eye = [distance * np.cos(e) * np.sin(a), -distance * np.cos(e) * np.cos(a), height + distance * np.sin(e)]
        cameras.append(look_at_camera(eye, (0.0, 0.0, height), focal_px, width, height_px))
    return cameras


class _Coherence:
    """Silhouette coherence of candidate cameras: a coarse hull on a box about the origin, and how
    well it explains sampled silhouette pixels (the same ones for every candidate). A pixel's ray
    scores 1 where it meets the hull and falls off to 0 over two voxels outside it: a hit count
    moves in steps as the cameras move and stalls the simplex search. On six booth figures (16
    photos, no EXIF) the camera centres came out 0.46 % of the diagonal off at the median, 2.6 %
    at worst (the painted figure), against 0.57 % and 5.1 % by hit count.

    The box is sized from the first camera (the first ring's fixes the frame), so a camera that
    stays put from one candidate to the next (the rings already fitted) keeps its share of the hull
    and its rays' samples: those are cached, and fitting a ring costs only that ring's views."""

    def __init__(self, masks, rays=300, voxels=40, samples=72, seed=0, cached_views=96):
        from .reconstruct import _signed_pixel_distance

        rng = np.random.default_rng(seed)
        self.distances = [_signed_pixel_distance(m) for m in masks]
        self.pixels = []
        for mask in masks:
            rows, cols = np.nonzero(mask)
            pick = rng.integers(0, len(rows), rays)
            self.pixels.append(np.stack([cols[pick] + 0.5, rows[pick] + 0.5], axis=1))
        self.voxels, self.samples = voxels, samples
        self._views, self._cached_views = OrderedDict(), cached_views
        self._points = (None, None)
        n = voxels
        self._corners = np.array([dx + n * (dy + n * dz) for dz in (0, 1) for dy in (0, 1) for dx in (0, 1)])

    def _view(self, i, cam, half, spacing, points):
        """Photo ``i``'s share of the hull (its silhouette distance in world units, -inf where it
        does not see) and its rays' samples across the box (trilinear corners and weights)."""
        from .reconstruct import _centre, _silhouette_distance_at, pixel_rays

        key = (i, cam["K"].tobytes(), cam["R"].tobytes(), cam["t"].tobytes(), half)
        view = self._views.get(key)
        if view is not None:
            self._views.move_to_end(key)
            return view
        share, seen = _silhouette_distance_at(cam, self.distances[i], points)
        share = share.astype(np.float32)
        centre = _centre(cam)
        rays = pixel_rays(cam, self.pixels[i][:, 0], self.pixels[i][:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):  # each ray's stretch inside the box
            a, b = (-half - centre) / rays, (half - centre) / rays
        near = np.nanmax(np.minimum(a, b), axis=1).clip(0.0)
        far = np.nanmin(np.maximum(a, b), axis=1)
        misses = ~(far > near)
        far[misses] = near[misses]
        steps = (np.arange(self.samples) + 0.5) / self.samples
        X = centre + rays[:, None, :] * (near[:, None] + (far - near)[:, None] * steps)[..., None]
        q = np.clip((X.reshape(-1, 3) + half) / spacing, 0.0, self.voxels - 1)
        corner = np.minimum(q.astype(np.int64), self.voxels - 2)
        f = (q - corner).astype(np.float32)
        fx, fy, fz = (np.stack([1 - f[:, k], f[:, k]], axis=1) for k in range(3))
        weights = (fz[:, :, None, None] * fy[:, None, :, None] * fx[:, None, None, :]).reshape(-1, 8)
        index = corner[:, 0] + self.voxels * (corner[:, 1] + self.voxels * corner[:, 2])
        view = (share, seen, index[:, None] + self._corners, weights, misses)
        self._views[key] = view
        if len(self._views) > self._cached_views:
            self._views.popitem(last=False)
        return view

    def __call__(self, cameras, views, hits=False):
        """The score of ``cameras`` over photos ``views``; ``hits``: the plain share of rays that meet
        the hull instead, which tells photos out of order apart better (a shuffled ring 0.66 against
        0.92 in order; the smooth score gives them 0.93 against 0.99)."""
        from .reconstruct import VoxelGrid, _centre

        cams = [cameras[i] for i in views]
        first = cams[0]
        half = float(np.linalg.norm(_centre(first)) * 0.5 * max(first["width"], first["height"]) / first["K"][0, 0])
        spacing = 2 * half / (self.voxels - 1)
        if self._points[0] != half:
            self._points = (half, VoxelGrid(np.full(3, -half), spacing, (self.voxels,) * 3).points())
        points = self._points[1]
        shares = [self._view(i, cam, half, spacing, points) for i, cam in zip(views, cams)]
        hull = np.max([s[0] for s in shares], axis=0)
        hull[np.sum([s[1] for s in shares], axis=0) < 2] = np.inf  # as the hull: two views at least
        hull = np.minimum(hull, 10 * spacing)
        scores = []
        for _, _, index, weights, misses in shares:
            least = (hull[index] * weights).sum(axis=1).reshape(len(misses), -1).min(axis=1)
            least[misses] = np.inf
            scores.append((least < 0).mean() if hits else np.clip(1.0 - least / (2 * spacing), 0.0, 1.0).mean())
        return float(np.mean(scores))


ELEVATIONS = (-20.0, 85.0)  # degrees: the camera heights a booth's rings can have
FOCALS = (0.5, 6.0)  # focal lengths in photo widths: from a wide phone lens to a long telephoto


def turntable_cameras(masks, photos_per_turn, focal_px=None, progress=None):
    """A ``TurntableFit`` for the silhouettes ``masks`` (boolean, in photo order, one ring after
    another) of a turntable turned by ``photos_per_turn`` equal steps per ring; ``focal_px`` from
    EXIF when known. ``progress(fraction)`` returning False cancels (EStopError)."""
    from scipy.optimize import minimize

    count = len(masks)
    per_turn = photos_per_turn or count
    if per_turn < 3 or count % per_turn:
        raise EStopError(f"{count} photos do not make whole turns of {per_turn}: give the photos per turn "
                         "(the same for every camera height), or use Free capture.")
    rings = count // per_turn
    height, width = masks[0].shape
    score = _Coherence(masks)
    report = progress or (lambda fraction: True)

    def check(fraction):
        if report(fraction) is False:
            raise EStopError("Reconstruction cancelled.")

    # the first ring: elevation, turn direction and (without EXIF) focal length, coarse to fine
    first = range(per_turn)
    focals = [focal_px] if focal_px else list(width * np.geomspace(0.7, 4.0, 9))

    def first_ring(elevation, focal, direction):
        return ring_of_cameras(per_turn, elevation, 1.0, 0.0, 0.0, direction, focal, width, height)

    # a coarser hull ranks the grid of trials in a fifth of the time; the fit's own picks among the best
    coarse = _Coherence(masks, voxels=20, samples=36)
    trials = sorted(((coarse(first_ring(e, f, s), first), e, f, s)
                     for s in (1, -1) for f in focals for e in range(0, 81, 8)), reverse=True)
    check(0.25)
    _, e0, f0, direction = max((score(first_ring(e, f, s), first), e, f, s) for _, e, f, s in trials[:8])
    check(0.3)

    # outside what a booth can be the silhouettes may still agree, vacuously: a lens of a few pixels'
    # focal length sees everything from everywhere (photos in the wrong order fitted one that way)
    def plausible(elevation, focal=None, distance=1.0, height=0.0):
        return (ELEVATIONS[0] <= elevation <= ELEVATIONS[1] and 1 / 3 <= distance <= 3 and abs(height) <= 1
                and (focal is None or FOCALS[0] <= focal / width <= FOCALS[1]))

    def cost_first(x):
        if not plausible(x[0], f0 * np.exp(x[1])):
            return 0.0
        return -score(first_ring(x[0], f0 * np.exp(x[1]), direction), first)

    found = minimize(cost_first, [e0, 0.0], method="Nelder-Mead",
                     options={"initial_simplex": [[e0, 0.0], [e0 + 4, 0.0], [e0, 0.15 if not focal_px else 0.0]],
                              "maxiter": 40, "xatol": 0.2, "fatol": 1e-4})
    e0, focal = float(found.x[0]), f0 * float(np.exp(found.x[1])) if not focal_px else focal_px
    cameras = first_ring(e0, focal, direction)
    rings_found = []
    for r in range(1, rings):  # each further ring against the rings before it
        check(0.3 + 0.7 * r / rings)
        views = range((r + 1) * per_turn)

        def ring_r(x):
            return ring_of_cameras(per_turn, x[0], np.exp(x[1]), x[2], x[3], direction, focal, width, height)

        def cost(x):
            return -score(cameras + ring_r(x), views) if plausible(x[0], distance=np.exp(x[1]), height=x[2]) else 0.0

        starts = [[e, 0.0, 0.0, a] for e in range(0, 81, 10) for a in (0.0, np.pi / per_turn)]
        best = min(starts, key=cost)
        found = minimize(cost, best, method="Nelder-Mead",
                         options={"initial_simplex": [best] + [list(np.add(best, step)) for step in
                                                               np.diag([5.0, 0.1, 0.05, 0.1])],
                                  "maxiter": 120, "xatol": 1e-3, "fatol": 1e-4})
        cameras += ring_r(found.x)
        rings_found.append(found.x)
    check(0.95)
    coherence = score(cameras, range(count), hits=True)
    elevations = [e0] + [float(x[0]) for x in rings_found]
    polished = _tangency_polish(masks, per_turn, direction, [e0] + [v for x in rings_found for v in x], focal,
                                fit_focal=not focal_px)
    if polished is not None:
        # the tangency reads only the outlines' convex corners, the coherence every silhouette
        # pixel: a polish that leaves more of them unexplained is not kept
        again = score(polished[0], range(count), hits=True)
        if again >= coherence - 0.02:
            cameras, elevations, focal, coherence = polished[0], polished[1], polished[2], again
    check(1.0)
    return TurntableFit(cameras, coherence, elevations, float(focal), direction)


def _outline_corners(mask):
    """The corners of the convex hull of a silhouette's outline (midpoints of its pixel edges, in
    K's coordinates) and which of them lie on the photo's border (the figure runs out of frame)."""
    from scipy.spatial import ConvexHull

    m = np.pad(mask, 1)
    h, w = mask.shape
    rows, cols = np.nonzero(m[:, 1:] != m[:, :-1])
    across = np.stack([cols.astype(np.float64), rows - 0.5], axis=1)
    rows, cols = np.nonzero(m[1:, :] != m[:-1, :])
    down = np.stack([cols - 0.5, rows.astype(np.float64)], axis=1)
    points = np.concatenate([across, down])
    if len(points) < 3 or np.linalg.matrix_rank(points - points.mean(axis=0)) < 2:
        return points, np.ones(len(points), dtype=bool)
    points = points[ConvexHull(points).vertices]
    border = (points[:, 0] <= 0) | (points[:, 1] <= 0) | (points[:, 0] >= w) | (points[:, 1] >= h)
    return points, border


def _frontier_angles(cameras, outlines, pairs):
    """For each pair of photos: the two planes through both camera centres that touch each photo's
    outline (its angles about the baseline, lowest and highest), per side of the pair; the angular
    span of the outline; whether a touching corner lies on the photo's border; and how far from the
    baseline the touching rays run (sine), which scales an angle into image distance."""
    from .reconstruct import _centre, pixel_rays

    centres = np.array([_centre(c) for c in cameras])
    b = centres[pairs[:, 1]] - centres[pairs[:, 0]]
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    axis = np.array([c["R"][2] for c in cameras])[pairs[:, 0]]  # angles count from the first camera's view
    w1 = axis - (axis * b).sum(axis=1, keepdims=True) * b
    w1 /= np.linalg.norm(w1, axis=1, keepdims=True)
    w2 = np.cross(b, w1)
    low, high, span, sine = (np.zeros((len(pairs), 2)) for _ in range(4))
    edge = np.zeros((len(pairs), 2), dtype=bool)
    for k, cam in enumerate(cameras):
        points, border = outlines[k]
        rays = pixel_rays(cam, points[:, 0], points[:, 1])
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        for side in (0, 1):
            sel = np.nonzero(pairs[:, side] == k)[0]
            if not len(sel):
                continue
            theta = np.arctan2(rays @ w2[sel].T, rays @ w1[sel].T)  # [corner, pair]
            lo, hi, at = theta.argmin(axis=0), theta.argmax(axis=0), np.arange(len(sel))
            low[sel, side], high[sel, side] = theta[lo, at], theta[hi, at]
            span[sel, side] = high[sel, side] - low[sel, side]
            edge[sel, side] = border[lo] | border[hi]
            sine[sel, side] = np.minimum(np.linalg.norm(np.cross(rays[lo], b[sel]), axis=1),
                                         np.linalg.norm(np.cross(rays[hi], b[sel]), axis=1))
    return low, high, span, edge, sine


def _tangency_polish(masks, per_turn, direction, rings, focal, fit_focal):
    """The ring fit refined by epipolar tangency: of two photos, the two planes through both camera
    centres that just touch the figure touch both silhouettes (at frontier points), so the extreme
    outline corners about the baseline must agree between the photos. ``rings``: the first ring's
    elevation, then elevation, log distance, aim height and start per further ring; ``focal``:
    the focal length in pixels, fitted too when ``fit_focal`` (no EXIF). The coherence's coarse
    hull left the focal length 1-5 % off on six booth figures (24 photos, no EXIF), and the
    turntable hull up to 1.8 times the calibrated one's Chamfer; the outlines' corners hold the
    focal length within 1 %, the hull within 3 % of the calibrated one.

    Returns ``(cameras, elevations, focal)``, or None when too few pairs see the figure clear of
    the baseline and the photo's border."""
    from scipy.optimize import least_squares

    height, width = masks[0].shape
    n_rings = 1 + (len(rings) - 1) // 4

    def cameras_of(x):
        f = focal * np.exp(x[-1]) if fit_focal else focal
        cams = ring_of_cameras(per_turn, x[0], 1.0, 0.0, 0.0, direction, f, width, height)
        for r in range(n_rings - 1):
            e, log_d, aim, start = x[1 + 4 * r: 5 + 4 * r]
            cams += ring_of_cameras(per_turn, e, np.exp(log_d), aim, start, direction, f, width, height)
        return cams

    outlines = [_outline_corners(m) for m in masks]
    x0 = np.array(list(rings) + ([0.0] if fit_focal else []), dtype=np.float64)
    pairs = np.array([(i, j) for i in range(len(masks)) for j in range(i + 1, len(masks))])
    _, _, span, edge, _ = _frontier_angles(cameras_of(x0), outlines, pairs)
    # a baseline through the figure (photos half a turn apart) has no touching planes
    pairs = pairs[(span.max(axis=1) < 0.8 * np.pi) & ~edge.any(axis=1)]
    if len(pairs) < 2 * len(x0):
        return None

    def residuals(x):  # in pixels, about
        cams = cameras_of(x)
        low, high, _, _, sine = _frontier_angles(cams, outlines, pairs)
        weight = cams[0]["K"][0, 0] * sine.min(axis=1)
        return np.concatenate([(low[:, 0] - low[:, 1]) * weight, (high[:, 0] - high[:, 1]) * weight])

    # a polish, not a search: near the coarse fit, inside what a booth can be (off it, shuffled
    # photos' outlines agree vacuously at a focal length of nothing)
    reach = np.array([8.0] + [8.0, 0.2, 0.1, 0.2] * (n_rings - 1) + ([0.2] if fit_focal else []))
    low, high = x0 - reach, x0 + reach
    elevation = [0] + [1 + 4 * r for r in range(n_rings - 1)]
    low[elevation], high[elevation] = np.clip(low[elevation], *ELEVATIONS), np.clip(high[elevation], *ELEVATIONS)
    if fit_focal:
        low[-1], high[-1] = np.clip([low[-1], high[-1]], *np.log(np.multiply(FOCALS, width) / focal))
    if np.any(x0 <= low) or np.any(x0 >= high):
        return None
    x = least_squares(residuals, x0, bounds=(low, high), loss="soft_l1", f_scale=1.0, diff_step=1e-4,
                      max_nfev=100).x
    cams = cameras_of(x)
    return cams, [float(x[0])] + [float(e) for e in x[1::4][:n_rings - 1]], float(cams[0]["K"][0, 0])


def same_booth_cameras(booth_cameras, booth_paths, paths, booth_name="the booth's key pose"):
    """Cameras for ``paths`` from an earlier capture in the same booth: the k-th photo gets the
    camera of the booth's k-th photo (``booth_paths``, in photo order; ``booth_cameras`` are dicts
    with the ``path`` of their photo). A booth's cameras stand still and its turntable turns by the
    same steps for every key pose, so one calibration serves them all, and the key poses come out
    in one frame: their place, size and heading agree, as a shot over fixed film frames needs.

    Returns ``(cameras, used_paths)``: the photos whose booth photo has a camera, each with it.
    """
    if len(paths) != len(booth_paths):
        raise EStopError(f"This key pose has {len(paths)} photos and {booth_name}, whose booth cameras it reuses, "
                         f"{len(booth_paths)}: photos of one booth come in the same number and order. Take the "
                         "photos again the same way, or clear 'Same Booth As' to solve this pose's own cameras.")
    by_path = {os.path.normcase(os.path.normpath(c["path"])): c for c in booth_cameras}
    cameras, used = [], []
    for booth_path, path in zip(booth_paths, paths):
        camera = by_path.get(os.path.normcase(os.path.normpath(booth_path)))
        if camera is not None:
            cameras.append(dict(camera, path=path))
            used.append(path)
    if len(cameras) < 3:
        raise EStopError(f"{booth_name} has cameras for {len(cameras)} of its photos: reconstruct it first "
                         "(Turntable mode), then this pose can reuse its booth cameras.")
    return cameras, used
