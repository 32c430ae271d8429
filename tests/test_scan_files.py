"""Scan files read into checked arrays, and fuzzed: a broken file is a message, never a crash."""

import base64
import json
import struct

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.errors import EStopError
from core.procedural import clay_character
from core.scan_files import read_scan


@pytest.fixture(scope="module")
def figure():
    V, F, colours = clay_character(resolution=24)
    return V, F, colours


def same_surface(V, F, Vr, Fr, tol=1e-5):
    """The same vertices (in any order) and the same triangles through them."""
    distance, index = cKDTree(Vr).query(V)
    assert distance.max() < tol and len(Fr) == len(F)
    key = lambda T: {tuple(sorted(t)) for t in T.tolist()}
    return key(index[F]) == key(Fr)


@pytest.mark.parametrize("name, options", [("scan.ply", {"binary": True}), ("scan_ascii.ply", {"binary": False}),
                                           ("scan.obj", {}), ("scan.stl", {})])
def test_scans_written_by_meshlab_read_back_exactly(tmp_path, figure, name, options):
    import pymeshlab

    V, F, colours = figure
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32),
                               v_color_matrix=np.concatenate([colours, np.ones((len(V), 1))], axis=1)))
    ms.save_current_mesh(str(tmp_path / name), **options)
    Vr, Fr, Cr = read_scan(tmp_path / name)
    assert same_surface(V, F, Vr, Fr)
    if name.endswith(".ply"):
        assert np.abs(Cr - colours).max() < 1 / 255 + 1e-6


def test_a_gltf_with_a_node_transform_and_colours(tmp_path, figure):
    V, F, colours = figure
    blob = V.astype("<f4").tobytes() + F.astype("<u4").tobytes() + colours.astype("<f4").tobytes()
    n, m = len(V), len(F)
    document = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"children": [1], "translation": [1.0, 2.0, 3.0]}, {"mesh": 0, "scale": [2.0, 2.0, 2.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 2}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 12 * n},
                        {"buffer": 0, "byteOffset": 12 * n, "byteLength": 12 * m},
                        {"buffer": 0, "byteOffset": 12 * n + 12 * m, "byteLength": 12 * n}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3"},
                      {"bufferView": 1, "componentType": 5125, "count": 3 * m, "type": "SCALAR"},
                      {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC3"}],
    }
    glb_json = json.dumps(document).encode()
    glb_json += b" " * (-len(glb_json) % 4)
    glb = (struct.pack("<4sII", b"glTF", 2, 28 + len(glb_json) + len(blob)) + struct.pack("<I4s", len(glb_json), b"JSON")
           + glb_json + struct.pack("<I4s", len(blob), b"BIN\x00") + blob)
    (tmp_path / "scan.glb").write_bytes(glb)
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    (tmp_path / "scan.gltf").write_text(json.dumps(document))
    for name in ("scan.glb", "scan.gltf"):
        Vr, Fr, Cr = read_scan(tmp_path / name)
        assert np.abs(Vr - (2.0 * V + [1.0, 2.0, 3.0])).max() < 1e-5 and np.array_equal(Fr, F)
        assert np.abs(Cr - colours).max() < 1e-6


OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
BROKEN = {
    "face_past_the_end.obj": (OBJ + "f 1 2 9\n", "face 5 points at vertex 9 of 4"),
    "negative_past_the_start.obj": (OBJ + "f -1 -2 -7\n", "face 5 points at vertex"),
    "nan.obj": (OBJ.replace("v 1 0 0", "v nan 0 0"), "1 vertices that are not finite"),
    "inf.obj": (OBJ.replace("v 1 0 0", "v 1e999 0 0"), "not finite"),
    "words.obj": (OBJ.replace("v 1 0 0", "v one 0 0"), "line 2"),
    "points_only.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "has no faces"),
    "empty.obj": ("", "has no faces"),
    "junk.obj": (bytes(range(256)) * 8, "binary content"),
    "junk.ply": (bytes(range(256)) * 8, "no PLY header"),
    "truncated.ply": ("ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
                      "property float y\nproperty float z\nend_header\n" + "\0" * 64, "ends inside"),
    "truncated_ascii.ply": ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                            "0 0 0\n1 0 0\n", "ends early"),
    "bad_index.ply": ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                      "0 0 0\n1 0 0\n0 1 0\n3 0 1 2000000000\n", "face 1 points at vertex 2000000001 of 3"),
    "unknown_type.ply": ("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n0\n", "not a readable"),
    "junk.stl": (bytes(range(256)) * 8, "neither a binary nor a text STL"),
    "truncated.glb": (b"glTF" + struct.pack("<II", 2, 4000) + b"\0" * 40, "not a readable GLB"),
    "junk.gltf": ("{\"meshes\": [", "not a readable GLTF"),
    "scan.fbx": ("", "not a scan format"),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_a_broken_scan_file_is_a_message(tmp_path, name):
    content, message = BROKEN[name]
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(EStopError, match=message):
        read_scan(path)


def test_random_damage_to_scan_files_is_a_message_or_a_mesh(tmp_path, figure):
    """Fuzz: bytes flipped, cut or repeated in every format; each read ends in arrays or an EStopError."""
    import pymeshlab

    V, F, _ = figure
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    rng = np.random.default_rng(0)
    for name, options in (("a.ply", {"binary": True}), ("b.ply", {"binary": False}), ("c.obj", {}), ("d.stl", {})):
        ms.save_current_mesh(str(tmp_path / name), **options)
        good = (tmp_path / name).read_bytes()
        for trial in range(40):
            data = bytearray(good)
            cut = int(rng.integers(len(data)))
            if trial % 3 == 0:
                data = data[:cut]
            elif trial % 3 == 1:
                for i in rng.integers(len(data), size=8):
                    data[i] = int(rng.integers(256))
            else:
                data = data[:cut] + data[cut // 2:]
            path = tmp_path / f"damaged_{name}"
            path.write_bytes(bytes(data))
            try:
                Vr, Fr, _ = read_scan(path)
            except EStopError as error:
                assert "\n" not in str(error)
                continue
            assert np.isfinite(Vr).all() and Fr.min() >= 0 and Fr.max() < len(Vr)
