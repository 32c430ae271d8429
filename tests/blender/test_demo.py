"""`make demo` end to end, with fewer in-betweens."""

import pathlib
import subprocess
import sys

import bpy
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_demo_writes_blend_with_keyed_inbetweens_and_contact_sheet(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py"), "--output", str(tmp_path), "--steps", "2"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "demo.blend"))
    blob = bpy.data.objects["Blob"]
    assert [b.name for b in blob.data.shape_keys.key_blocks] == ["Basis", "EStop 0.333", "EStop 0.667", "EStop target"]
    assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (1, 4)
    sheet = bpy.data.images.load(str(tmp_path / "demo.png"))
    assert tuple(sheet.size) == (4 * 320, 240)  # four poses in one row of the contact sheet
    pixels = np.empty(sheet.size[0] * sheet.size[1] * 4, dtype=np.float32)
    sheet.pixels.foreach_get(pixels)
    tiles = pixels.reshape(240, 4, 320, 4)[..., :3]
    # every pose is on its tile, and the first and last differ (the tentacle moved)
    background = tiles[0, 0, 0]
    assert all((np.abs(tiles[:, i] - background).sum(axis=-1) > 0.1).mean() > 0.01 for i in range(4))
    assert np.abs(tiles[:, 0] - tiles[:, 3]).mean() > 0.005
