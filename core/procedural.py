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
