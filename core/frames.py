"""The artist's original frames (plates) on disk."""

import os
import re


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
