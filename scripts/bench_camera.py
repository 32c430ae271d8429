"""Camera solver accuracy (``make bench-camera``): medians over random cameras around
the built-in character, clicks with 0.5 px noise, beside the targets of issue 5."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from camera_cases import median_errors  # noqa: E402

CASES = [("known focal length, 8 points", 8, True, (None, 0.15, 0.003)),
         ("unknown focal length, 12 points", 12, False, (0.006, 0.2, 0.005))]

for label, count, known, (focal_max, rotation_max, position_max) in CASES:
    focal, rotation, position = median_errors(count, known, cameras=300)
    met = rotation <= rotation_max and position <= position_max and (focal_max is None or focal <= focal_max)
    focal_text = "" if known else f"focal {100 * focal:.3f} % (<= {100 * focal_max:.1f}), "
    print(f"{label:32s} {focal_text}rotation {rotation:.3f} deg (<= {rotation_max}), "
          f"position {100 * position:.3f} % of the distance (<= {100 * position_max:.1f}) -> "
          f"{'met' if met else 'MISSED'}")
