"""Random cameras looking at the built-in character, for the camera-solver tests and benchmark."""

import numpy as np

from core.arap import rotation_matrices
from core.landmarks import farthest_points
from core.procedural import tentacle_character

WIDTH, HEIGHT = 1280, 960


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """R, t of a computer-vision camera at ``eye`` looking at ``target`` (+z forward, y down)."""
    forward = np.asarray(target, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    return R, -R @ eye


def random_case(rng, count, noise_px=0.5):
    """(clicked pixels with noise, mesh points, K, R, t) for a random camera around the character."""
    V, _, _ = tentacle_character(120.0, body_radius=1.0, tentacle_radius=0.35, tentacle_length=2.5, rings=40, segments=16)
    centre = V.mean(axis=0)
    # A camera whose view the character fills, as in a stop-motion frame: 50-75 degrees across.
    f = rng.uniform(800, 1300)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    R, t = look_at(centre + direction * rng.uniform(4.5, 6.0) * f / 1000, centre + rng.normal(scale=0.2, size=3))
    roll = rotation_matrices([[0.0, 0.0, rng.uniform(-0.3, 0.3)]])[0]
    R, t = roll @ R, roll @ t
    K = np.array([[f, 0, WIDTH / 2], [0, f, HEIGHT / 2], [0, 0, 1.0]])
    x = V @ R.T + t
    uv = (x @ K.T)[:, :2] / x[:, 2:3]
    visible = np.flatnonzero((uv[:, 0] > 0) & (uv[:, 0] < WIDTH) & (uv[:, 1] > 0) & (uv[:, 1] < HEIGHT))
    # An artist clicks points spread over the figure: farthest-point order from a random start.
    first = int(rng.choice(visible))
    chosen = visible[farthest_points(V[visible], count, start=np.searchsorted(visible, first))]
    return uv[chosen] + rng.normal(scale=noise_px, size=(count, 2)), V[chosen], K, R, t


def pose_errors(solution, K, R, t):
    """(focal error as a fraction, rotation error in degrees, position error as a fraction of the distance)."""
    dR = solution.R @ R.T
    angle = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))
    centre = -R.T @ t
    return (abs(solution.focal_px - K[0, 0]) / K[0, 0], angle,
            np.linalg.norm(solution.center - centre) / np.linalg.norm(centre))


def median_errors(count, known_focal, cameras=60, seed=0):
    """Median (focal, rotation, position) errors of ``solve_camera`` over random cameras."""
    from core.camera import solve_camera

    rng = np.random.default_rng(seed)
    errors = []
    for _ in range(cameras):
        x, X, K, R, t = random_case(rng, count)
        solution = solve_camera(x, X, (WIDTH, HEIGHT), K[0, 0] if known_focal else None)
        errors.append(pose_errors(solution, K, R, t))
    return np.median(np.array(errors), axis=0)
