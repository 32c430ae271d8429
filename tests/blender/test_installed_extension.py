"""The built zip, installed the way Blender installs extensions, in a sandboxed user folder."""

import os
import pathlib
import sys
import sysconfig

import pytest

from scene_helpers import child_result

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUNDLED = ("scipy", "igl", "libigl", "pycolmap", "pymeshlab")


BLENDER_LINE = "blender4.5" if sys.version_info[:2] == (3, 11) else "blender5"


def built_zip(line=BLENDER_LINE):
    """This Blender line's Linux zip (Blender 4.5 runs Python 3.11, 5.x Python 3.13)."""
    zips = sorted((ROOT / "dist").glob(f"estopmotion-*-{line}-linux_x64.zip"))
    if not zips:
        pytest.fail(f"No dist/estopmotion-*-{line}-linux_x64.zip: run `make extension` (make test does) first.")
    return zips[-1]


def site_packages_without_bundled(folder):
    """This environment's packages minus the ones the zip bundles, so they can only come from its wheels."""
    folder.mkdir()
    for entry in pathlib.Path(sysconfig.get_paths()["purelib"]).iterdir():
        if not entry.name.lower().startswith(BUNDLED):
            (folder / entry.name).symlink_to(entry)
    return folder


def test_zip_installs_enables_and_runs(tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"),
               PYTHONPATH=str(site_packages_without_bundled(tmp_path / "site")))
    result = child_result(
        [sys.executable, "-S", str(ROOT / "tests" / "blender" / "installed_check.py"), str(built_zip()),
         str(built_zip("blender5" if BLENDER_LINE == "blender4.5" else "blender4.5"))], timeout=300, env=env)
    print(f"{built_zip().name}: installed in {result['install_seconds']:.1f} s")
    assert not result["other_line_installed"], "Blender installed the other line's zip"
    assert result["install"] == ["FINISHED"] and result["enabled"]
    assert result["operator_module"] == "bl_ext.user_default.estopmotion.operators.interpolate"
    assert result["package_file"].startswith(str(tmp_path / "user"))
    assert result["package_file"].endswith("user_default/estopmotion/__init__.py")  # where the refusal was checked
    assert result["status"] == ["FINISHED"] and result["registered"] == ["FINISHED"]
    assert result["keys"] == ["Basis", "EStop 0.250", "EStop 0.500", "EStop 0.750", "EStop target", "EStop registered"]
    assert result["camera_rms"] < 1e-6
    assert result["cleaned"] == ["FINISHED"] and result["cleaned_faces"] == 300
    assert result["colmap_binary"] == ""  # the preferences exist under the installed package's name
    # scipy, libigl and pycolmap came from the zip's wheels, for this Python.
    for module in ("scipy", "igl", "pycolmap", "pymeshlab"):
        assert result[module].startswith(str(tmp_path / "user" / "extensions" / ".local")), result[module]
