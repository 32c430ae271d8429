import json

import numpy as np
import pytest

from core.errors import EStopError
from core.landmarks import LandmarkPair, landmark_warnings, load_landmarks, save_landmarks


def test_round_trip(tmp_path):
    pairs = [LandmarkPair(3, 7, "nose"), LandmarkPair(10, 2, "")]
    save_landmarks(tmp_path / "l.json", pairs, "Rest", "Pose")
    assert load_landmarks(tmp_path / "l.json") == (pairs, "Rest", "Pose")


def test_bad_files_say_what_is_wrong(tmp_path):
    with pytest.raises(EStopError, match="Cannot read"):
        load_landmarks(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(EStopError, match="invalid JSON"):
        load_landmarks(tmp_path / "x.json")
    (tmp_path / "y.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(EStopError, match="not an E-StopMotion landmark file"):
        load_landmarks(tmp_path / "y.json")
    (tmp_path / "z.json").write_text(json.dumps({"format": "estopmotion-landmarks", "pairs": [{"source_index": 1}]}))
    with pytest.raises(EStopError, match="landmark 1 .* needs two vertex indices"):
        load_landmarks(tmp_path / "z.json")


def test_warnings():
    rng = np.random.default_rng(0)
    V = rng.normal(size=(50, 3))
    spread = [LandmarkPair(i, i) for i in range(0, 50, 5)]
    assert landmark_warnings(spread, V, 50) == []
    assert "add at least 3" in landmark_warnings(spread[:2], V, 50)[0]
    assert "do not exist" in landmark_warnings(spread + [LandmarkPair(99, 1)], V, 50)[0]
    flat = V.copy()
    flat[:, 2] = 0.0
    assert "one plane" in landmark_warnings(spread, flat, 50)[0]
