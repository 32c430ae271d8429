"""Landmark pairs between two meshes: checks, and their JSON file form."""

import json
from dataclasses import asdict, dataclass

import numpy as np

from .errors import EStopError

FORMAT = "estopmotion-landmarks"


@dataclass
class LandmarkPair:
    source_index: int
    target_index: int
    name: str = ""


def landmark_warnings(pairs, source_vertices, target_vertex_count):
    """What the artist should fix or know before registering, as sentences (empty: all good)."""
    V = np.asarray(source_vertices, dtype=np.float64)
    warnings = []
    out = [i + 1 for i, p in enumerate(pairs)
           if not (0 <= p.source_index < len(V) and 0 <= p.target_index < target_vertex_count)]
    if out:
        warnings.append(f"Landmark(s) {', '.join(map(str, out))} point at vertices that do not exist: pick them again.")
    inside = [p for p in pairs if 0 <= p.source_index < len(V)]
    if len(pairs) < 3:
        warnings.append(f"{len(pairs)} landmark pair(s): add at least 3 (10-15 spread over the body is best).")
    elif len(pairs) == 3:
        warnings.append("3 landmark pairs, the fewest that work: they fix the start only roughly, "
                        "add more (10-15 spread over the body is best).")
    elif len(inside) >= 4:  # three points always lie in a plane
        P = V[[p.source_index for p in inside]]
        spread = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
        if spread[0] == 0 or spread[2] / spread[0] < 0.05:
            warnings.append("The landmarks lie nearly in one plane, which flattens the result: add some off that plane.")
    return warnings


def save_landmarks(path, pairs, source_name="", target_name=""):
    data = {"format": FORMAT, "version": 1, "source": source_name, "target": target_name,
            "pairs": [asdict(p) for p in pairs]}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2)


def load_landmarks(path):
    """Returns ``(pairs, source_name, target_name)``."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as error:
        raise EStopError(f"Cannot read landmarks from '{path}': {error.strerror}.") from error
    except json.JSONDecodeError as error:
        raise EStopError(f"'{path}' is not a landmark file (invalid JSON at line {error.lineno}).") from error
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise EStopError(f"'{path}' is not an E-StopMotion landmark file.")
    entries = data.get("pairs")
    if not isinstance(entries, list):
        raise EStopError(f"'{path}' has no list of landmark pairs.")
    pairs = []
    for number, entry in enumerate(entries, start=1):
        try:
            source, target = _vertex_index(entry["source_index"]), _vertex_index(entry["target_index"])
        except (KeyError, TypeError, ValueError, OverflowError):
            raise EStopError(f"'{path}': landmark {number} ({_short(entry)}) needs two vertex indices, whole "
                             "numbers from 0: fix or remove it.") from None
        pairs.append(LandmarkPair(source, target, str(entry.get("name", ""))))
    return pairs, str(data.get("source", "")), str(data.get("target", ""))


MAX_VERTEX_INDEX = 2 ** 31 - 1  # what Blender's int properties hold


def _vertex_index(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise ValueError(value)
    if not 0 <= value <= MAX_VERTEX_INDEX:
        raise ValueError(value)
    return int(value)


def _short(entry):
    text = json.dumps(entry)
    return text if len(text) <= 60 else text[:57] + "..."


def farthest_points(V, count, start=0):
    """``count`` vertex indices spread over ``V`` by farthest-point order from vertex ``start``:
    the extremities (head, hands, feet, ears) come first, as an artist would pick landmarks."""
    V = np.asarray(V, dtype=np.float64)
    chosen = [int(start)]
    distance = np.linalg.norm(V - V[chosen[0]], axis=1)
    for _ in range(count - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(V - V[chosen[-1]], axis=1))
    return np.array(chosen)
