"""A procedurally built plasticine-like character in two key poses.

A blob body with a tapering tentacle, as one closed surface of revolution
(genus 0, watertight). The second pose curls the tentacle in a plane by a given
angle, with curvature growing towards the tip. Used by the demo, the tests and
the benchmarks, and handy for artists who want to try the tool on something.
"""

import numpy as np


def tentacle_character(curl_degrees=200.0, body_radius=0.55, tentacle_radius=0.16,
                       tentacle_length=3.2, rings=96, segments=32):
    """Returns ``(rest_vertices, curled_vertices, faces)`` sharing one connectivity.

    The axis runs along +x: a body of ``body_radius`` around the origin, then
    the tentacle, tapering to a rounded tip. The curl bends everything beyond
    the body about the z axis, so the tentacle's tip turns ``curl_degrees``
    relative to the body.
    """
    body_end = body_radius * 0.9
    s_end = body_end + tentacle_length
    s_start = -body_radius
    # Denser rings where the profile changes fast (the poles).
    u = np.linspace(0.0, 1.0, rings)
    s = s_start + (s_end - s_start) * (0.5 - 0.5 * np.cos(np.pi * u))
    radius = _profile(s, body_radius, tentacle_radius, body_end, s_end, s_start)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    inner = slice(1, rings - 1)  # first and last rings are the poles
    ring_s = s[inner]
    ring_r = radius[inner]
    y = ring_r[:, None] * np.cos(phi)[None, :]
    z = ring_r[:, None] * np.sin(phi)[None, :]
    x = np.broadcast_to(ring_s[:, None], y.shape)
    rest = np.concatenate([[[s[0], 0, 0]], np.stack([x, y, z], axis=2).reshape(-1, 3), [[s[-1], 0, 0]]])

    n_rings = rings - 2
    idx = 1 + np.arange(n_rings * segments).reshape(n_rings, segments)
    nxt = np.roll(idx, -1, axis=1)
    quads_a = np.stack([idx[:-1], idx[1:], nxt[1:]], axis=2).reshape(-1, 3)
    quads_b = np.stack([idx[:-1], nxt[1:], nxt[:-1]], axis=2).reshape(-1, 3)
    last = len(rest) - 1
    cap0 = np.stack([np.zeros(segments, dtype=np.int64), idx[0], nxt[0]], axis=1)
    cap1 = np.stack([np.full(segments, last), nxt[-1], idx[-1]], axis=1)
    faces = np.concatenate([cap0, quads_a, quads_b, cap1]).astype(np.int64)
    _orient_outward(rest, faces)
    curled = curl(rest, np.radians(curl_degrees), bend_start=body_end, bend_end=s_end)
    return rest, curled, faces


def curl(vertices, total_angle, bend_start, bend_end, sharpness=1.6):
    """Bends the part beyond ``bend_start`` about z; the tangent turns by angle(s) = total * u**sharpness."""
    V = np.asarray(vertices, dtype=np.float64)
    samples = np.linspace(bend_start, bend_end, 4096)
    u = (samples - bend_start) / (bend_end - bend_start)
    heading = total_angle * u**sharpness
    ds = np.diff(samples)
    cx = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(heading[1:]) + np.cos(heading[:-1])) * ds)]) + bend_start
    cy = np.concatenate([[0.0], np.cumsum(0.5 * (np.sin(heading[1:]) + np.sin(heading[:-1])) * ds)])
    out = V.copy()
    bent = V[:, 0] > bend_start
    s = np.minimum(V[bent, 0], bend_end)
    beyond = V[bent, 0] - s  # the pole just past the end continues straight
    h = np.interp(s, samples, heading)
    px, py = np.interp(s, samples, cx), np.interp(s, samples, cy)
    tx, ty = np.cos(h), np.sin(h)
    offset = V[bent, 1]
    out[bent, 0] = px + beyond * tx - offset * ty
    out[bent, 1] = py + beyond * ty + offset * tx
    return out


def _profile(s, body_radius, tentacle_radius, body_end, s_end, s_start):
    """Radius along the axis: round body, smooth neck, tapering tentacle, round tip."""
    body = np.sqrt(np.clip(body_radius**2 - s**2, 0.0, None))
    along = np.clip((s - body_end * 0.6) / (s_end - body_end * 0.6), 0.0, 1.0)
    tentacle = tentacle_radius * (1.0 - 0.55 * along)
    tip = tentacle_radius * 0.45
    tip_zone = s > s_end - tip
    tentacle = np.where(tip_zone, np.sqrt(np.clip(tip**2 - (s - (s_end - tip))**2, 0.0, None)), tentacle)
    tentacle = np.where(s < 0, 0.0, tentacle)
    blend = 0.08
    # Smooth maximum of the two profiles, so the neck has no crease.
    r = blend * np.logaddexp(body / blend, tentacle / blend) - blend * np.log(2.0) * (np.minimum(body, tentacle) > 0)
    r = np.maximum(r, np.maximum(body, tentacle))
    r[0] = r[-1] = 0.0
    return r


def _orient_outward(V, F):
    e = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum()
    if e < 0:
        F[:, [1, 2]] = F[:, [2, 1]]


def clay_character(resolution=128, seed=3):
    """A painted clay figure with hollows no silhouette shows: an open mouth, eye sockets and a
    belly pocket. Returns ``(vertices, faces, colours)``; z is up, the face looks along -y.

    Built as a signed distance field (smooth unions of ellipsoids, hollows subtracted) and
    meshed by marching cubes; the colours are multi-octave value noise over a clay palette, so
    photographs of it have the texture stereo matching needs.
    """
    import igl

    lo, hi = np.array([-0.75, -0.7, -0.8]), np.array([0.75, 0.7, 1.15])
    axes = [np.linspace(lo[k], hi[k], resolution) for k in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")  # x fastest, as igl wants
    P = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)

    def ellipsoid(centre, radii):
        q = (P - centre) / radii
        return (np.linalg.norm(q, axis=1) - 1.0) * np.min(radii)

    def smooth_union(a, b, k=0.08):
        h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
        return b * (1 - h) + a * h - k * h * (1 - h)

    d = ellipsoid([0, 0, -0.1], [0.5, 0.42, 0.58])
    d = smooth_union(d, ellipsoid([0, 0, 0.62], [0.36, 0.34, 0.34]))
    for side in (-1, 1):
        d = smooth_union(d, ellipsoid([side * 0.3, 0.02, 0.95], [0.13, 0.08, 0.14]), 0.05)  # ears
        d = smooth_union(d, ellipsoid([side * 0.5, -0.05, -0.05], [0.12, 0.12, 0.3]), 0.06)  # arms
        d = np.maximum(d, -ellipsoid([side * 0.13, -0.32, 0.72], [0.07, 0.08, 0.06]))       # eye sockets
    d = np.maximum(d, -ellipsoid([0, -0.34, 0.5], [0.15, 0.17, 0.06]))                     # open mouth
    d = np.maximum(d, -ellipsoid([0.16, -0.42, -0.2], [0.1, 0.1, 0.07]))                   # belly pocket
    V, F, _ = igl.marching_cubes(d, P, resolution, resolution, resolution, 0.0)
    F = F.astype(np.int64)
    _orient_outward(V, F)
    return V, F, clay_colours(V, seed)


def clay_colours(V, seed=3):
    """Painted-clay colours for points ``V`` (N, 3): value noise over a few octaves, in [0, 1]."""
    from scipy.ndimage import map_coordinates

    rng = np.random.default_rng(seed)
    lo, hi = V.min(axis=0), V.max(axis=0)
    noise = np.zeros(len(V))
    for octave, cells in enumerate((6, 14, 32, 64)):
        grid = rng.random((cells + 1,) * 3)
        q = (V - lo) / (hi - lo + 1e-12) * cells
        noise += map_coordinates(grid, q.T, order=1, mode="nearest") * (1.0, 0.8, 0.7, 0.6)[octave]
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    # linear RGB: terracotta, ochre, cream and a blue glaze
    palette = np.array([[0.30, 0.05, 0.02], [0.65, 0.30, 0.07], [0.90, 0.75, 0.40], [0.04, 0.08, 0.35]])
    position = noise * (len(palette) - 1)
    k = np.minimum(position.astype(int), len(palette) - 2)
    w = (position - k)[:, None]
    return palette[k] * (1 - w) + palette[k + 1] * w


# --- a family of clay figures standing on the ground --------------------------------------------

def _sdf_ellipsoid(P, centre, radii):
    radii = np.asarray(radii, dtype=np.float64)
    return (np.linalg.norm((P - centre) / radii, axis=1) - 1.0) * radii.min()


def _sdf_capsule(P, a, b, ra, rb):
    """A limb from ``a`` (radius ``ra``) to ``b`` (radius ``rb``), round at both ends."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ab = b - a
    h = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - a - h[:, None] * ab, axis=1) - (ra + (rb - ra) * h)


def _smooth_union(d, e, k=0.08):
    h = np.clip(0.5 + 0.5 * (e - d) / k, 0.0, 1.0)
    return e * (1 - h) + d * h - k * h * (1 - h)


BUILDS = ("biped", "arm_on_body", "quadruped", "long_ears", "tailed", "stocky")
SURFACES = ("plain", "painted", "dark_paint")
# the reconstruction benchmark's family: mostly plain clay, one painted, one with dark paint
CLAY_FAMILY = (("biped", "plain"), ("arm_on_body", "plain"), ("quadruped", "plain"),
               ("long_ears", "painted"), ("tailed", "dark_paint"), ("stocky", "plain"))


def _figure_parts(build, rng):
    """Solid parts (("e", centre, radii) ellipsoids and ("c", a, b, ra, rb) limbs), hollows
    (ellipsoids carved out: mouth, eye sockets, a pocket) and where dark paint goes, for one
    build; ``rng`` varies the proportions. z is up, the face looks along -y, the feet on z = 0."""
    j = lambda scale=0.1: 1.0 + scale * (rng.random() - 0.5) * 2  # noqa: E731  (a jitter of +-scale)
    parts, hollows = [], []
    if build == "quadruped":
        length, height = 0.62 * j(), 0.62 * j()
        parts.append(("e", (0, 0, height), (0.3 * j(), length, 0.26 * j())))
        for x in (-0.17, 0.17):
            for y in (-0.62 * length, 0.62 * length):
                spread = 0.04 * j(1.0)
                parts.append(("c", (x, y, height - 0.05), (x * 1.15 + spread, y * 1.05, 0.075), 0.1, 0.075))
        head = np.array([0, -length - 0.12, height + 0.3 * j()])
        hr = 0.24 * j()
        parts.append(("c", (0, -0.7 * length, height + 0.1), head + (0, 0.05, -0.05), 0.15, 0.12))
        parts.append(("e", head, (hr, 1.1 * hr, 0.9 * hr)))
        for x in (-1, 1):
            parts.append(("e", head + (x * 0.6 * hr, 0.3 * hr, 0.85 * hr), (0.06, 0.05, 0.13 * j())))
        tail = [np.array([0, length * 0.95, height + 0.05])]
        for k in range(3):
            tail.append(tail[-1] + (0.06 * (rng.random() - 0.5), 0.16, 0.1 + 0.05 * k))
        for a, b in zip(tail, tail[1:]):
            parts.append(("c", a, b, 0.06, 0.05))
        face = head + (0, -1.05 * hr, 0)
        body_front = np.array([0.29, 0.0, height])  # the pocket sits in the flank
        pocket_axes = (0.06, 0.12, 0.09)
    else:
        stocky, tailed = build == "stocky", build == "tailed"
        hip = (0.32 if stocky else 0.55 if not tailed else 0.0) * j()
        body_c = np.array([0, 0, hip + (0.3 if stocky else 0.32) * j()])
        body_r = np.array([0.42 if stocky else 0.36, 0.34 if stocky else 0.3, 0.36 if stocky else 0.4]) * j()
        if tailed:  # a seated blob: its belly rests on the ground
            body_c = np.array([0, 0, 0.45 * j()])
            body_r = np.array([0.45, 0.4, 0.46]) * j()
        parts.append(("e", body_c, body_r))
        top = body_c[2] + body_r[2]
        hr = (0.42 if stocky else 0.28) * j()
        head = np.array([0, -0.02, top + 0.75 * hr])
        parts.append(("e", head, (hr, 0.95 * hr, 0.92 * hr)))
        if not tailed:
            for x in (-1, 1):  # legs and flat feet
                foot = np.array([x * 0.19 * j(), -0.06, 0.06])
                parts.append(("c", (x * 0.17, 0, hip + 0.05), foot + (0, 0.04, 0.05), 0.13, 0.11))
                parts.append(("e", foot, (0.13, 0.2 * j(), 0.06)))
        shoulder_z = top - 0.12
        for x in (-1, 1):
            shoulder = np.array([x * 0.82 * body_r[0], 0, shoulder_z])
            if build == "arm_on_body" and x > 0:  # hanging down, pressed against the side
                hand = np.array([x * (body_r[0] + 0.06), -0.1, body_c[2] - 0.1])
            else:
                angle = np.radians(35 + 25 * rng.random())
                reach = 0.45 * j()
                hand = shoulder + reach * np.array([x * np.cos(angle), -0.15, -np.sin(angle)])
            parts.append(("c", shoulder, hand, 0.09, 0.075))
            parts.append(("e", hand, (0.085, 0.085, 0.085)))
        ear = 0.55 if build == "long_ears" else 0.16
        for x in (-1, 1):
            base = head + (x * 0.55 * hr, 0.05, 0.7 * hr)
            parts.append(("c", base, base + (x * 0.12 * ear, 0.02, ear * j()), 0.07, 0.055))
        if tailed:  # a tail that lies on the ground and curls up
            tail = [np.array([0, body_r[1] * 0.9, 0.12])]
            for k in range(5):
                angle = np.pi / 2 + k * 0.55
                tail.append(tail[-1] + 0.17 * np.array([0.7 * np.cos(angle), 0.75, 0.25 * k]))
            for a, b in zip(tail, tail[1:]):
                parts.append(("c", a, b, 0.09, 0.07))
        face = head + (0, -0.95 * hr, 0)
        body_front = body_c + (0.3 * body_r[0], -body_r[1], -0.2 * body_r[2])
        pocket_axes = (0.1, 0.08, 0.07)
    hollows.append((face + (0, 0.01, -0.35 * hr), (0.45 * hr, 0.45 * hr, 0.14 * hr)))  # open mouth
    for x in (-1, 1):  # eye sockets
        hollows.append((face + (x * 0.38 * hr, 0.12 * hr, 0.3 * hr), (0.2 * hr, 0.22 * hr, 0.17 * hr)))
    hollows.append((body_front, pocket_axes))  # a pocket in the belly or the flank
    dark = [(face + (0, 0.1 * hr, 0.3 * hr), 0.6 * hr)]  # dark paint: round the eyes ...
    dark += [(np.array([x, -0.06, 0.05]), 0.17) for x in (-0.19, 0.19)]  # ... and the feet (boots)
    return parts, hollows, dark


def clay_figure(build="biped", surface="plain", seed=0, resolution=144, hollows=True):
    """One of a family of clay figures standing on the ground plane (z = 0), each with hollows
    no silhouette shows (an open mouth, eye sockets and a pocket): ``build`` from BUILDS,
    ``surface`` from SURFACES (one clay colour with faint value noise, painted with a multi-
    colour noise, or plain with dark paint round the eyes and on the feet), ``seed`` varies the
    proportions and the colours; ``hollows=False``: the same figure with them filled (what a
    surface that misses them at best is). Returns ``(vertices, faces, colours)`` (linear RGB in
    [0, 1])."""
    import igl

    if build not in BUILDS or surface not in SURFACES:
        raise ValueError(f"build must be one of {BUILDS}, surface one of {SURFACES}")
    rng = np.random.default_rng([seed, BUILDS.index(build)])
    parts, carved, dark = _figure_parts(build, rng)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for part in parts:
        points = [np.asarray(part[1]), np.asarray(part[2])] if part[0] == "c" else [np.asarray(part[1])]
        reach = max(part[3], part[4]) if part[0] == "c" else max(part[2])
        for p in points:
            lo, hi = np.minimum(lo, p - reach), np.maximum(hi, p + reach)
    lo, hi = lo - 0.1, hi + 0.1
    lo[2] = -0.1
    spacing = (hi - lo).max() / resolution
    axes = [np.arange(lo[k], hi[k] + spacing, spacing) for k in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")  # x fastest, as igl wants
    P = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    d = None
    for part in parts:
        e = _sdf_ellipsoid(P, *part[1:]) if part[0] == "e" else _sdf_capsule(P, *part[1:])
        d = e if d is None else _smooth_union(d, e, 0.07)
    for centre, radii in carved if hollows else ():
        d = np.maximum(d, -_sdf_ellipsoid(P, centre, radii))
    d = np.maximum(d, -P[:, 2])  # flat soles: what stands on the ground is cut by it
    V, F, _ = igl.marching_cubes(d, P, len(axes[0]), len(axes[1]), len(axes[2]), 0.0)
    F = F.astype(np.int64)
    V[:, 2] -= V[:, 2].min()
    _orient_outward(V, F)
    return V, F, _figure_colours(V, surface, dark, rng)


CLAY_COLOURS = np.array([[0.45, 0.12, 0.05], [0.08, 0.25, 0.07], [0.07, 0.12, 0.40], [0.55, 0.40, 0.12],
                         [0.35, 0.33, 0.30], [0.50, 0.20, 0.25]])  # linear RGB: terracotta, green, blue, ochre, grey, rose


def _figure_colours(V, surface, dark, rng):
    if surface == "painted":
        return clay_colours(V, int(rng.integers(1 << 16)))
    base = CLAY_COLOURS[rng.integers(len(CLAY_COLOURS))]
    lo, hi = V.min(axis=0), V.max(axis=0)
    from scipy.ndimage import map_coordinates
    grid = rng.random((17, 17, 17))
    noise = map_coordinates(grid, ((V - lo) / (hi - lo + 1e-12) * 16).T, order=3, mode="nearest")
    colours = base * (1.0 + 0.08 * (noise - 0.5))[:, None]  # faint: fingerprints and smoothing
    if surface == "dark_paint":
        for centre, radius in dark:
            near = np.linalg.norm(V - centre, axis=1) < radius
            colours[near] = (0.015, 0.012, 0.01)
    return np.clip(colours, 0.0, 1.0)



def figure_poses(build="biped", surface="plain", seed=0, poses=({},), resolution=96):
    """Key poses of one clay figure (``clay_figure``) sharing its connectivity, skinned by part: a
    vertex follows a posed part by its soft membership of that part against every other part.
    Each pose is a dict: ``arm`` turns the right arm that many degrees up about its shoulder,
    ``head`` turns the head (and ears) that many degrees about the vertical through the neck,
    ``leg`` (figures with legs) lifts the right leg that many degrees forward about its hip,
    ``lie`` lays the whole figure that many degrees back about the x axis (after the rest).
    Returns ``(list of vertices per pose, faces, colours)``; ``{}`` is the figure as modelled."""
    from .arap import rotation_matrices

    V, F, colours = clay_figure(build, surface, seed, resolution)
    parts, _, _ = _figure_parts(build, np.random.default_rng([seed, BUILDS.index(build)]))
    distance = np.stack([_sdf_ellipsoid(V, *p[1:]) if p[0] == "e" else _sdf_capsule(V, *p[1:]) for p in parts])
    closeness = np.exp(-(distance - distance.min(axis=0)) / 0.02)  # a soft choice of the nearest part
    closeness /= closeness.sum(axis=0)
    arm = next(i for i, p in enumerate(parts[:-1]) if p[0] == "c" and p[1][0] > 0 and parts[i + 1][0] == "e"
               and np.allclose(parts[i + 1][1], p[2]) and np.allclose(parts[i + 1][2], 0.085))
    head = 1  # after the body: the head, then the ears are the parts whose base sits on it
    ears = [i for i, p in enumerate(parts) if p[0] == "c" and np.linalg.norm(np.asarray(p[1]) - parts[head][1])
            < 1.2 * max(parts[head][2])]
    # (parts, pivot, axis): the arm turns about -y (it comes up), the head about the vertical
    groups = {"arm": ([arm, arm + 1], np.asarray(parts[arm][1], dtype=np.float64), (0.0, -1.0, 0.0)),
              "head": ([head, *ears], np.asarray(parts[head][1], dtype=np.float64) - (0, 0, parts[head][2][2]),
                       (0.0, 0.0, 1.0))}
    legs = [i for i, p in enumerate(parts[:-1]) if p[0] == "c" and p[1][0] > 0 and parts[i + 1][0] == "e"
            and np.allclose(parts[i + 1][2][0], 0.13)]  # the right leg: a limb ending in a flat foot
    if legs:
        groups["leg"] = ([legs[0], legs[0] + 1], np.asarray(parts[legs[0]][1], dtype=np.float64), (-1.0, 0.0, 0.0))
    posed = []
    for pose in poses:
        X = V.copy()
        for name, degrees in pose.items():
            if name == "lie":
                continue
            if name not in groups:
                raise ValueError(f"a {build} has no {name} to pose")
            members, pivot, axis = groups[name]
            weight = closeness[members].sum(axis=0)
            weight[weight < 1e-6] = 0.0  # the far body does not move at all
            turned = (V - pivot) @ rotation_matrices([np.radians(degrees) * np.asarray(axis)])[0].T + pivot
            X += weight[:, None] * (turned - V)
        if "lie" in pose:
            X = X @ rotation_matrices([np.radians(pose["lie"]) * np.array([1.0, 0.0, 0.0])])[0].T
        posed.append(X)
    return posed, F, colours


def arm_raised(build="biped", seed=0, degrees=70.0, resolution=96):
    """A key-pose pair of one clay figure in which only its right arm moves, ``degrees`` up about
    the shoulder (``figure_poses``). Returns ``(rest vertices, posed vertices, faces)``."""
    (V0, V1), F, _ = figure_poses(build, "plain", seed, ({}, {"arm": degrees}), resolution)
    return V0, V1, F
