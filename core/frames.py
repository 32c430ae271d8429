"""The artist's original frames (plates) on disk."""

import os
import re
import struct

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


def image_size(path):
    """(width, height) from a PNG's or JPEG's header, or None for other files."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    if head.startswith(b"\x89PNG\r\n\x1a\n") and len(head) >= 24:
        return struct.unpack(">II", head[16:24])
    if head.startswith(b"\xff\xd8"):
        offset = 2
        while offset + 9 <= len(head) and head[offset] == 0xFF:
            marker, length = head[offset + 1], struct.unpack(">H", head[offset + 2:offset + 4])[0]
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # a start-of-frame segment
                height, width = struct.unpack(">HH", head[offset + 5:offset + 9])
                return width, height
            offset += 2 + length
    return None


def odd_sized(files):
    """The files of a sequence whose size differs from the first file's: [(name, (w, h))]."""
    sizes = [image_size(f) for f in files]
    return [(os.path.basename(f), s) for f, s in zip(files, sizes) if s is not None and s != sizes[0]]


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
