"""Stop-motion timing: which pose shows on which frame."""

from .errors import EStopError


def stepped_keyframes(pose_count, frame_start, frame_step):
    """Keyframes that show exactly one pose per frame, each held ``frame_step`` frames.

    Pose 0 is the rest shape (all shape-key values 0) and needs no keys; for
    every later pose ``j`` this returns its key's ``[(frame, value), ...]``, to be
    used with CONSTANT interpolation: 0 while the previous pose shows, 1 on its
    own frames, 0 again when the next pose starts (the last pose is held).
    Returns ``(keys, last_frame)`` where ``keys[j - 1]`` belongs to pose ``j``.
    """
    if pose_count < 2:
        raise EStopError("Stepped timing needs at least two poses.")
    if frame_step < 1:
        raise EStopError(f"Each pose must be held for at least one frame, not {frame_step}.")
    starts = [frame_start + j * frame_step for j in range(pose_count)]
    keys = []
    for j in range(1, pose_count):
        frames = [(starts[j - 1], 0.0), (starts[j], 1.0)]
        if j + 1 < pose_count:
            frames.append((starts[j + 1], 0.0))
        keys.append(frames)
    return keys, starts[-1] + frame_step - 1
