"""The zips `make extension` writes: one per Blender line and platform, each with its line's wheels only."""

import pathlib
import sys
import tomllib
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from build_extension import LINES, wheel_runs_on  # noqa: E402

PLATFORMS = ("linux_x64", "windows_x64", "macos_arm64")
BUNDLED = ("scipy", "libigl", "pycolmap", "pymeshlab")
UPLOAD_LIMIT_MB = 200  # the target; the Blender Extensions platform takes up to 300 MB


def test_a_wheel_runs_on_its_own_python_and_stable_abi_wheels_on_later_ones():
    assert wheel_runs_on("wheels/scipy-1.17.1-cp311-cp311-win_amd64.whl", (3, 11))
    assert not wheel_runs_on("wheels/scipy-1.17.1-cp311-cp311-win_amd64.whl", (3, 13))
    assert wheel_runs_on("wheels/libigl-2.6.3-cp312-abi3-win_amd64.whl", (3, 13))
    assert not wheel_runs_on("wheels/libigl-2.6.3-cp312-abi3-win_amd64.whl", (3, 11))


@pytest.mark.parametrize("line", LINES, ids=[line.name for line in LINES])
@pytest.mark.parametrize("platform", PLATFORMS)
def test_each_zip_holds_one_blender_lines_wheels(line, platform):
    version = tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    path = ROOT / "dist" / f"estopmotion-{version}-{line.name}-{platform}.zip"
    if not path.exists():
        pytest.fail(f"No {path.name}: run `make extension` (make test does) first.")
    with zipfile.ZipFile(path) as archive:
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
        wheels = [name for name in archive.namelist() if name.endswith(".whl")]
    assert manifest["blender_version_min"] == line.version_min
    assert manifest.get("blender_version_max") == line.version_max
    generated = manifest["build"]["generated"]  # what blender_ext wrote for this platform's zip
    assert generated["platforms"] == [platform.replace("_", "-")]
    assert sorted(generated["wheels"]) == sorted("./" + name for name in wheels)
    assert all(wheel_runs_on(name, line.python) for name in wheels), wheels
    # each bundled library exactly once: the line's Python, this platform
    assert sorted(pathlib.Path(name).name.split("-")[0] for name in wheels) == sorted(BUNDLED)
    assert path.stat().st_size <= UPLOAD_LIMIT_MB * 1e6, f"{path.name}: {path.stat().st_size / 1e6:.0f} MB"
