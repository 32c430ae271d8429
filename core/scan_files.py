"""Scan files (OBJ, PLY, STL, glTF) read into checked arrays.

A scan from another tool is read here, not by pymeshlab's loader: that loader crashes the process
on a face that points at a missing vertex. Whatever comes out has finite coordinates and face
indices in range, or the artist hears which line, face or accessor is wrong.
"""

import base64
import json
import os
import struct

import numpy as np

from .errors import EStopError

FORMATS = (".obj", ".ply", ".stl", ".gltf", ".glb")


def read_scan(path):
    """``(V, F, colours or None)`` of a scan file: triangles (polygons fanned), colours in [0, 1]."""
    path = os.fspath(path)
    extension = os.path.splitext(path)[1].lower()
    if extension not in FORMATS:
        raise EStopError(f"'{os.path.basename(path)}' is not a scan format E-StopMotion reads: "
                         f"export it as {', '.join(e[1:].upper() for e in FORMATS[:-1])} or GLB.")
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as error:
        raise EStopError(f"Cannot read the scan '{path}': {error.strerror}.") from None
    name = os.path.basename(path)
    reader = {".obj": _obj, ".ply": _ply, ".stl": _stl, ".gltf": _gltf, ".glb": _gltf}[extension]
    try:
        V, F, colours = reader(data, path)
    except StopIteration:
        raise EStopError(f"'{name}' ends early (a truncated file?): export the scan again.") from None
    except (ValueError, IndexError, KeyError, TypeError, struct.error, UnicodeDecodeError) as error:
        raise EStopError(f"'{name}' is not a readable {extension[1:].upper()} file ({_short(error)}): "
                         "export the scan again.") from None
    return _checked(name, V, F, colours)


def _short(error):
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 120 else text[:117] + "..."


def _checked(name, V, F, colours):
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        raise EStopError(f"The scan '{name}' has no faces (a point cloud?): export the meshed scan.")
    bad = (F < 0) | (F >= len(V))
    if bad.any():
        face = int(np.flatnonzero(bad.any(axis=1))[0])
        raise EStopError(f"The scan '{name}' is broken: face {face + 1} points at vertex {int(F[face][bad[face]][0]) + 1} "
                         f"of {len(V):,}. Export the scan again.")
    if not np.isfinite(V).all():
        count = int((~np.isfinite(V).all(axis=1)).sum())
        raise EStopError(f"The scan '{name}' has {count:,} vertices that are not finite numbers (NaN or inf): "
                         "export the scan again.")
    if colours is not None:
        colours = np.clip(np.nan_to_num(np.asarray(colours, dtype=np.float64)[:, :3]), 0.0, 1.0)
        if len(colours) != len(V) or np.allclose(colours, colours[0]):
            colours = None  # no colours, or one colour for all (many exporters write grey)
    return V, F, colours


def _fan(polygons):
    """Triangles of polygons given as index lists (a fan from each first corner)."""
    triangles = [(p[0], p[i], p[i + 1]) for p in polygons for i in range(1, len(p) - 1)]
    return np.array(triangles, dtype=np.int64).reshape(-1, 3)


# --- OBJ -----------------------------------------------------------------------------------------

def _obj(data, path):
    if b"\x00" in data:
        raise ValueError("binary content, not a text OBJ")
    vertices, colours, polygons = [], [], []
    for number, line in enumerate(data.decode("latin-1").splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            if fields[0] == "v":
                values = [float(v) for v in fields[1:]]
                if len(values) < 3:
                    raise ValueError
                vertices.append(values[:3])
                colours.append(values[3:6] if len(values) >= 6 else None)
            elif fields[0] == "f":
                corners = [int(corner.split("/")[0]) for corner in fields[1:]]
                if len(corners) < 3 or 0 in corners:
                    raise ValueError
                # OBJ counts from 1; a negative index counts back from the vertices read so far
                polygons.append([c - 1 if c > 0 else len(vertices) + c for c in corners])
        except ValueError:
            raise ValueError(f"line {number}: '{line.strip()[:40]}'") from None
    has_colours = vertices and all(c is not None for c in colours)
    return vertices, _fan(polygons), colours if has_colours else None


# --- PLY -----------------------------------------------------------------------------------------

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _ply_header(data):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError("no PLY header")
    body = data.index(b"\n", end) + 1
    elements, fmt = [], None
    for line in data[:end].decode("ascii").splitlines()[1:]:
        fields = line.split()
        if not fields or fields[0] in ("comment", "obj_info"):
            continue
        if fields[0] == "format":
            fmt = fields[1]
        elif fields[0] == "element":
            elements.append((fields[1], int(fields[2]), []))
        elif fields[0] == "property":
            if fields[1] == "list":
                # (name, item type, count type) for lists, (name, type, None) for scalars
                elements[-1][2].append((fields[4], _PLY_TYPES[fields[3]], _PLY_TYPES[fields[2]]))
            else:
                elements[-1][2].append((fields[2], _PLY_TYPES[fields[1]], None))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"unknown format {fmt!r}")
    return fmt, elements, body


def _ply(data, path):
    fmt, elements, offset = _ply_header(data)
    order = "<" if fmt == "binary_little_endian" else ">"
    tokens = iter(data[offset:].split()) if fmt == "ascii" else None
    read = {}
    for name, count, props in elements:
        if count < 0:
            raise ValueError(f"{count} {name} elements")
        if tokens is not None:
            read[name] = _ply_ascii_element(tokens, count, props)
        elif all(list_type is None for _, _, list_type in props):
            dtype = np.dtype([(p, order + t) for p, t, _ in props])
            if offset + count * dtype.itemsize > len(data):
                raise ValueError(f"the file ends inside its {name} elements")
            table = np.frombuffer(data, dtype, count, offset)
            read[name] = {p: table[p] for p, _, _ in props}
            offset += count * dtype.itemsize
        else:
            read[name], offset = _ply_binary_lists(data, offset, count, props, order)
    vertex = read.get("vertex", {})
    V = np.stack([np.asarray(vertex[axis], dtype=np.float64) for axis in "xyz"], axis=1)
    faces = read.get("face", {})
    lists = faces.get("vertex_indices", faces.get("vertex_index", []))
    colours = None
    if all(c in vertex for c in ("red", "green", "blue")):
        colours = np.stack([np.asarray(vertex[c], dtype=np.float64) for c in ("red", "green", "blue")], axis=1)
        if np.asarray(vertex["red"]).dtype.kind in "iu":
            colours = colours / 255.0
    return V, _fan(lists), colours


def _ply_ascii_element(tokens, count, props):
    columns = {p: [] for p, _, _ in props}
    for _ in range(count):
        for prop, kind, list_type in props:
            if list_type is None:
                columns[prop].append(float(next(tokens)))
            else:
                n = int(next(tokens))
                columns[prop].append([int(next(tokens)) for _ in range(n)])
    return {prop: values if list_type is not None else np.array(values).astype(kind)  # the declared type
            for (prop, kind, list_type), values in zip(props, columns.values())}


def _ply_binary_lists(data, offset, count, props, order):
    """An element with list properties (faces): a fast path when every list has the same length."""
    if len(props) == 1 and count:
        prop, list_type, item_type = props[0][0], props[0][2], props[0][1]
        n = int(np.frombuffer(data, order + list_type, 1, offset)[0])
        dtype = np.dtype([("n", order + list_type), ("items", order + item_type, (n,))])
        if offset + count * dtype.itemsize <= len(data):
            table = np.frombuffer(data, dtype, count, offset)
            if (table["n"] == n).all():
                return {prop: table["items"].astype(np.int64)}, offset + count * dtype.itemsize
    columns = {p: [] for p, _, _ in props}
    for _ in range(count):
        for prop, kind, list_type in props:
            if list_type is None:
                value = np.frombuffer(data, order + kind, 1, offset)[0]
                offset += np.dtype(kind).itemsize
                columns[prop].append(value)
            else:
                n = int(np.frombuffer(data, order + list_type, 1, offset)[0])
                offset += np.dtype(list_type).itemsize
                columns[prop].append(np.frombuffer(data, order + kind, n, offset).astype(np.int64))
                offset += n * np.dtype(kind).itemsize
    return columns, offset


# --- STL -----------------------------------------------------------------------------------------

def _stl(data, path):
    if len(data) >= 84 and len(data) == 84 + 50 * struct.unpack_from("<I", data, 80)[0]:
        count = struct.unpack_from("<I", data, 80)[0]
        table = np.frombuffer(data, np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")]),
                              count, 84)
        corners = table["corners"].reshape(-1, 3).astype(np.float64)
    else:
        if b"\x00" in data or not data.lstrip().startswith(b"solid"):
            raise ValueError("neither a binary nor a text STL")
        corners = np.array([line.split()[1:4] for line in data.decode("latin-1").splitlines()
                            if line.strip().startswith("vertex")], dtype=np.float64).reshape(-1, 3)
        if len(corners) % 3:
            raise ValueError("a facet without three vertices")
    # STL repeats each corner per facet: shared corners become one vertex, so the scan is connected
    V, index = np.unique(corners, axis=0, return_inverse=True)
    return V, index.reshape(-1, 3), None


# --- glTF ----------------------------------------------------------------------------------------

_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "i2", 5123: "u2", 5125: "u4", 5126: "f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _gltf(data, path):
    binary = None
    if data[:4] == b"glTF":
        length = struct.unpack_from("<I", data, 8)[0]
        chunk, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON" or length > len(data):
            raise ValueError("a truncated GLB")
        document = json.loads(data[20:20 + chunk])
        rest = 20 + chunk
        if rest + 8 <= len(data):
            size, kind = struct.unpack_from("<I4s", data, rest)
            if kind == b"BIN\x00":
                binary = data[rest + 8:rest + 8 + size]
    else:
        document = json.loads(data.decode("utf-8"))
    buffers = [_gltf_buffer(b, binary, path) for b in document.get("buffers", [])]
    vertices, triangles, colours = [], [], []
    for node, matrix in _gltf_nodes(document):
        if "mesh" not in node:
            continue
        for primitive in document["meshes"][node["mesh"]]["primitives"]:
            if primitive.get("mode", 4) != 4:
                continue  # points and lines are no surface
            attributes = primitive["attributes"]
            P = _gltf_accessor(document, buffers, attributes["POSITION"]).astype(np.float64)
            P = P @ matrix[:3, :3].T + matrix[:3, 3]
            if "indices" in primitive:
                I = _gltf_accessor(document, buffers, primitive["indices"]).astype(np.int64).reshape(-1, 3)
            else:
                I = np.arange(len(P) - len(P) % 3).reshape(-1, 3)
            C = _gltf_accessor(document, buffers, attributes["COLOR_0"])[:, :3] if "COLOR_0" in attributes else None
            triangles.append(I + sum(len(v) for v in vertices))
            vertices.append(P)
            colours.append(C)
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), None
    has_colours = all(c is not None for c in colours)
    return np.concatenate(vertices), np.concatenate(triangles), np.concatenate(colours) if has_colours else None


def _gltf_buffer(buffer, binary, path):
    uri = buffer.get("uri")
    if uri is None:
        if binary is None:
            raise ValueError("a buffer without data")
        return binary
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    with open(os.path.join(os.path.dirname(path), uri), "rb") as f:
        return f.read()


def _gltf_nodes(document):
    """(node, its 4x4 world matrix) for every node of the default scene (or of all root nodes)."""
    nodes = document.get("nodes", [])
    scenes = document.get("scenes", [])
    if scenes:
        roots = scenes[document.get("scene", 0)].get("nodes", [])
    else:
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    stack, seen = [(i, np.eye(4)) for i in roots], set()
    while stack:
        index, parent = stack.pop()
        if index in seen:
            raise ValueError("a node hierarchy with a cycle")
        seen.add(index)
        node = nodes[index]
        matrix = parent @ _gltf_local(node)
        yield node, matrix
        stack.extend((child, matrix) for child in node.get("children", []))


def _gltf_local(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3] = R * np.asarray(node.get("scale", (1.0, 1.0, 1.0)))
    M[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return M


def _gltf_accessor(document, buffers, index):
    accessor = document["accessors"][index]
    if "sparse" in accessor:
        raise ValueError("sparse accessors")
    kind, width, count = np.dtype("<" + _COMPONENTS[accessor["componentType"]]), _WIDTH[accessor["type"]], accessor["count"]
    view = document["bufferViews"][accessor["bufferView"]]
    data = buffers[view["buffer"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    stride = view.get("byteStride", kind.itemsize * width)
    if count and start + stride * (count - 1) + kind.itemsize * width > min(len(data), view.get("byteOffset", 0) + view["byteLength"]):
        raise ValueError(f"accessor {index} runs past its buffer")
    rows = np.lib.stride_tricks.as_strided(np.frombuffer(data, np.uint8, offset=start, count=len(data) - start) if count else np.zeros(0, np.uint8),
                                           shape=(count, kind.itemsize * width), strides=(stride, 1))
    values = np.ascontiguousarray(rows).view(kind).reshape(count, width)
    if accessor.get("normalized") and kind.kind in "iu":
        values = values / np.iinfo(kind).max
    return values
