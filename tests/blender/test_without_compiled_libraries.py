"""When pymeshlab and pycolmap cannot load, the extension still works where it does not need them."""

import pathlib
import sys

from scene_helpers import child_result

HERE = pathlib.Path(__file__).resolve().parent


def test_without_pymeshlab_and_pycolmap_the_rest_works_and_their_steps_say_why(tmp_path):
    result = child_result([sys.executable, str(HERE / "broken_libraries_check.py"), str(tmp_path)], timeout=300)
    for step in ("interpolate", "register", "align_camera_known_focal", "align_camera", "setup_compositing",
                 "export_glb"):
        assert result[step] == ["FINISHED"], (step, result[step])
    assert result["align_rms_px"] < 0.01 and result["glb_written"]
    for step, needs, library in (("clean_mesh", "Cleaning", "pymeshlab"), ("import_scan", "Cleaning", "pymeshlab"),
                                 ("import_photos", "Reading photos", "pycolmap"),
                                 ("reconstruct", "Reconstruction", "pycolmap")):
        message = result[step]
        assert message.startswith(f"Error: {needs} needs {library}, which could not be loaded"), (step, message)
        assert "GLIBC_2.35" in message and "\n" not in message, message
    for library in ("pymeshlab", "pycolmap"):
        assert any(text.startswith(f"{library} could not be loaded") for text in result["panel_labels"])
    assert sum("GLIBC_2.35" in text for text in result["panel_labels"]) == 2
