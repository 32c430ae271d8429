"""Downloads the wheels that blender_manifest.toml lists, file for file, into ./wheels.

The manifest is the one list of bundled wheels: each file name says its
package, version, Python tag and platform, which is what pip needs to fetch
exactly that file for another platform than this one.
"""

import pathlib
import subprocess
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def wanted_wheels():
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    return [ROOT / w for w in manifest.get("wheels", [])]


def fetch(path):
    name, version, python_tag, abi_tag, platform_tags = path.name[: -len(".whl")].split("-")
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
               "--dest", str(path.parent), "--implementation", "cp",
               "--python-version", python_tag[2:3] + "." + python_tag[3:], "--abi", abi_tag,
               f"{name}=={version}"]
    for tag in platform_tags.split("."):
        command += ["--platform", tag]
    subprocess.run(command, check=True)
    if not path.exists():
        sys.exit(f"pip fetched another file than {path.name}: update blender_manifest.toml")


def main():
    for path in wanted_wheels():
        path.parent.mkdir(exist_ok=True)
        if not path.exists():
            print("fetching", path.name, flush=True)
            fetch(path)
    known = {p.name for p in wanted_wheels()}
    for stray in (ROOT / "wheels").glob("*.whl"):
        if stray.name not in known:
            stray.unlink()  # an old version would be bundled by nothing but still confuse a reader


if __name__ == "__main__":
    main()
