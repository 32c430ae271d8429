"""The artist's original frames (plates) on disk."""

import os
import re

import numpy as np


def sequence_files(path):
    """The numbered files that continue ``path`` (name_0001.png, name_0002.png, ...), itself first."""
    folder, name = os.path.split(path)
    match = re.search(r"(\d+)(\.[^.]+)$", name)
    if not match:
        return [path]
    stem, digits, ext = name[: match.start(1)], match.group(1), match.group(2)
    files, number = [], int(digits)
    while os.path.exists(candidate := os.path.join(folder, f"{stem}{number:0{len(digits)}d}{ext}")):
        files.append(candidate)
        number += 1
    return files or [path]


def plates_for_frames(pose_times, inbetweens="NEAREST"):
    """The plate (index of the key pose's photo) each frame shows, from the pose time it shows.

    Key poses sit at whole times (0 the first, 1 the second...) and show their own
    photo; an in-between shows the nearest key pose's (``"NEAREST"``) or, with
    ``"CLEAN"``, the clean plate (None).
    """
    plates = []
    for time in pose_times:
        nearest = int(np.floor(time + 0.5))
        if abs(time - nearest) < 1e-6 or inbetweens == "NEAREST":
            plates.append(nearest)
        else:
            plates.append(None)
    return plates
