"""Builds dist/estopmotion-<version>-<line>-<platform>.zip: one zip per Blender line and platform.

Blender 4.5 runs Python 3.11 and Blender 5.x Python 3.13, and a Blender only installs the wheels
for its own Python, so each zip holds one line's wheels (half the download). The root
blender_manifest.toml is the one source of truth: it lists every bundled wheel, and each line's
manifest is generated from it here, with that line's wheels and Blender version range. Every zip
is built and validated by Blender's own blender_ext.py.
"""

import argparse
import dataclasses
import glob
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from fetch_wheels import main as fetch_wheels  # noqa: E402

PACKAGES = ("core", "estopmotion_addon", "operators", "panels")
FILES = ("__init__.py", "README.md")


@dataclasses.dataclass(frozen=True)
class BlenderLine:
    name: str  # in the zip's file name
    python: tuple  # the Python this Blender line ships
    version_min: str
    version_max: str | None  # the first Blender version it does not support


LINES = (
    BlenderLine("blender4.5", (3, 11), "4.5.0", "5.0.0"),
    BlenderLine("blender5", (3, 13), "5.0.0", None),
)


def wheel_runs_on(wheel, python):
    """Whether a wheel file (by its name's tags) installs on CPython ``python`` (major, minor)."""
    python_tag, abi_tag = pathlib.Path(wheel).name.split("-")[-3:-1]
    major, minor = int(python_tag[2]), int(python_tag[3:])
    if abi_tag == "abi3":  # the stable ABI: this Python version or any later one
        return (major, minor) <= python
    return (major, minor) == python


def line_manifest(text, line):
    """The root manifest's text with the line's Blender versions and wheels only."""
    wheels = [w for w in tomllib.loads(text)["wheels"] if wheel_runs_on(w, line.python)]
    versions = f'blender_version_min = "{line.version_min}"\n'
    if line.version_max:
        versions += f'blender_version_max = "{line.version_max}"\n'
    text, found = re.subn(r'^blender_version_min = ".*"\n', versions, text, count=1, flags=re.M)
    assert found, "blender_manifest.toml has no blender_version_min"
    listed = "".join(f'  "{w}",\n' for w in wheels)
    text, found = re.subn(r"^wheels = \[\n.*?^\]\n", f"wheels = [\n{listed}]\n", text, count=1,
                          flags=re.M | re.S)
    assert found, "blender_manifest.toml has no wheels list"
    return text, wheels


def stage(line, folder):
    """A source tree for one line: the extension's code, its manifest and its wheels (hard links)."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, folder / package, ignore=shutil.ignore_patterns("__pycache__"))
    for name in FILES:
        shutil.copy2(ROOT / name, folder / name)
    text, wheels = line_manifest((ROOT / "blender_manifest.toml").read_text(), line)
    (folder / "blender_manifest.toml").write_text(text)
    (folder / "wheels").mkdir()
    for wheel in wheels:
        source, copy = ROOT / wheel, folder / wheel
        try:
            os.link(source, copy)
        except OSError:
            shutil.copy2(source, copy)


def blender_ext():
    found = glob.glob(str(pathlib.Path(sys.prefix) / "lib/python3.*/site-packages/bpy/*/scripts/addons_core"
                          "/bl_pkg/cli/blender_ext.py"))
    if not found:
        sys.exit("blender_ext.py not found: run this with the bpy 5.2 environment's Python (make extension).")
    return [sys.executable, found[0]]


def build(output):
    version = tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    output.mkdir(exist_ok=True)
    for old in output.glob("estopmotion-*.zip"):
        old.unlink()
    built = []
    for line in LINES:
        folder = ROOT / "build" / line.name
        stage(line, folder)
        made = output / line.name
        shutil.rmtree(made, ignore_errors=True)
        made.mkdir(parents=True)
        subprocess.run([*blender_ext(), "build", "--source-dir", str(folder), "--output-dir", str(made),
                        "--split-platforms"], check=True, stdout=subprocess.DEVNULL)
        for zip_path in sorted(made.glob(f"estopmotion-{version}-*.zip")):
            platform = zip_path.name[len(f"estopmotion-{version}-"):-len(".zip")]
            final = output / f"estopmotion-{version}-{line.name}-{platform}.zip"
            zip_path.rename(final)
            subprocess.run([*blender_ext(), "validate", str(final)], check=True, stdout=subprocess.DEVNULL)
            built.append(final)
        made.rmdir()
        shutil.rmtree(folder)
    return built


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=pathlib.Path, default=ROOT / "dist")
    args = parser.parse_args()
    fetch_wheels()
    for zip_path in build(args.output):
        print(f"{zip_path.name:52s} {zip_path.stat().st_size / 1e6:6.1f} MB, validated")


if __name__ == "__main__":
    main()
