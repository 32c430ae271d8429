"""Stop-motion timing: which pose shows on which frame, and the hand-made "boil"."""

import numpy as np
import scipy.sparse as sp

from .errors import EStopError


def stepped_keyframes(pose_count, frame_start, frame_step, holds=None):
    """Keyframes that show exactly one pose per frame.

    Each pose is held ``frame_step`` frames (1: on ones, 2: on twos), or
    ``holds[j]`` frames where that is given (not None). Pose 0 is the rest
    shape (all shape-key values 0) and needs no keys; for every later pose ``j``
    this returns its key's ``[(frame, value), ...]``, meant for CONSTANT
    interpolation: 0 while the previous pose shows, 1 on its own frames, 0 again
    when the next starts (the last pose is held). Returns ``(keys, last_frame)``
    where ``keys[j - 1]`` belongs to pose ``j``.
    """
    if pose_count < 2:
        raise EStopError("Stepped timing needs at least two poses.")
    lengths = [frame_step if holds is None or j >= len(holds) or holds[j] is None else holds[j]
               for j in range(pose_count)]
    if min(lengths) < 1:
        raise EStopError(f"Each pose must be held for at least one frame, not {min(lengths)}.")
    starts = frame_start + np.concatenate([[0], np.cumsum(lengths[:-1])]).astype(int)
    keys = []
    for j in range(1, pose_count):
        frames = [(int(starts[j - 1]), 0.0), (int(starts[j]), 1.0)]
        if j + 1 < pose_count:
            frames.append((int(starts[j + 1]), 0.0))
        keys.append(frames)
    return keys, int(starts[-1]) + lengths[-1] - 1


def boil_displacement(vertices, faces, amplitude, seed=0, smoothing=20):
    """A smooth random displacement field (N, 3) whose largest vector is ``amplitude`` long.

    Random per-vertex offsets, smoothed over the mesh so the surface swells and
    dents gently, like plasticine touched between frames, instead of getting noisy.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    field = rng.normal(size=V.shape)
    i, j = np.concatenate([F[:, 0], F[:, 1], F[:, 2]]), np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(len(V), len(V))).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    degree = np.maximum(np.asarray(A.sum(axis=1)).ravel(), 1.0)
    for _ in range(smoothing):
        field = 0.5 * field + 0.5 * (A @ field) / degree[:, None]
    longest = np.linalg.norm(field, axis=1).max()
    return field * (amplitude / longest if longest > 0 else 0.0)


def boil_values(frame_count, seed=0):
    """One seeded weight in [-1, 1] per frame for the boil shape key."""
    return np.random.default_rng(seed + 1).uniform(-1.0, 1.0, frame_count)
