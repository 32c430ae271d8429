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
