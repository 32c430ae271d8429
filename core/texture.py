"""A UV texture for a key-pose mesh, baked from its photos.

Per-vertex colours blur the painted detail of a figure across each triangle; a texture keeps it.
The layout is the simplest that cannot fail on any mesh: every triangle gets the half of a square
cell of its own (two per cell, a gutter around each), so nothing overlaps and no seams have to be
cut. Cleaned key poses have even triangles (isotropic remeshing), which is what such a layout wants.
Each texel's surface point takes its colour from the photo that sees it most squarely.
"""

from dataclasses import dataclass

import numpy as np

from .errors import EStopError
from .reconstruct import photo_colours

MAX_FACES = 60000


@dataclass
class PhotoTexture:
    image: np.ndarray  # (size, size, 3) float32 sRGB in [0, 1], row 0 at the top
    uv: np.ndarray     # (M, 3, 2) per face corner, in [0, 1], v up (Blender's UV convention)


def texture_layout(face_count, cell):
    """Per face: its cell (column, row), which half of it, and its corners' UV in cell units."""
    per_side = max(1, int(np.ceil(np.sqrt(face_count / 2.0))))
    index = np.arange(face_count)
    row, column = np.divmod(index // 2, per_side)
    upper = index % 2 == 1
    # the lower-left half has its right angle at (0, 0), the upper-right one at (1, 1)
    corners = np.where(upper[:, None, None], [[1.0, 1.0], [0.0, 1.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    # shrink each half towards its incentre so bilinear lookups never reach the other half
    inradius = (2 - np.sqrt(2)) / 2
    incentre = np.where(upper[:, None], 1 - inradius, inradius)[:, None, :]
    gap = 1.5 / cell  # texels between a triangle's edge and its neighbour's
    corners = incentre + (corners - incentre) * (1 - gap / inradius)
    return per_side, column, row, upper, corners


def bake_texture(V, F, cams, images, texels_per_cell=24):
    """A texture of the mesh (V, F) from the photos (cameras as in ``reconstruct``, images as
    RGB uint8 arrays), ``texels_per_cell`` texels along each pair of triangles' square."""
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    if len(F) == 0:
        raise EStopError("The mesh has no faces to texture.")
    if len(F) > MAX_FACES:
        raise EStopError(f"{len(F):,} faces are too many to texture (at most {MAX_FACES:,}): clean the mesh "
                         "first (Clean Up), then bake the texture.")
    cell = int(texels_per_cell)
    per_side, column, row, upper, corners = texture_layout(len(F), cell)
    size = per_side * cell
    # every texel centre of a cell in cell units, and the half it belongs to
    offsets = (np.arange(cell) + 0.5) / cell
    x, y = np.meshgrid(offsets, offsets)  # y grows upwards in UV
    x, y = x.ravel(), y.ravel()
    in_upper = x + y > 1.0
    # barycentric coordinates of the texel in either half (clamped: gutter texels take the edge's colour)
    lower_bary = np.stack([1 - x - y, x, y], axis=1)
    upper_bary = np.stack([x + y - 1, 1 - x, 1 - y], axis=1)
    texels = np.zeros((size, size, 3), dtype=np.float32)
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    points, normal_rows, rows, cols = [], [], [], []
    for half, bary, mine in ((False, lower_bary, ~in_upper), (True, upper_bary, in_upper)):
        faces = np.flatnonzero(upper == half)
        b = np.clip(bary[mine], 0.0, None)
        b /= b.sum(axis=1, keepdims=True)
        P = np.einsum("tk,fkd->ftd", b, V[F[faces]])  # (faces, texels, 3)
        points.append(P.reshape(-1, 3))
        normal_rows.append(np.repeat(normals[faces], mine.sum(), axis=0))
        tx = column[faces, None] * cell + (x[mine] * cell).astype(np.int64)[None, :]
        ty = row[faces, None] * cell + (y[mine] * cell).astype(np.int64)[None, :]
        cols.append(tx.ravel())
        rows.append(size - 1 - ty.ravel())  # image rows go down, v goes up
    colours = photo_colours(np.concatenate(points), np.concatenate(normal_rows), cams, images)
    texels[np.concatenate(rows), np.concatenate(cols)] = colours
    uv = (np.stack([column, row], axis=1)[:, None, :] + corners) / per_side
    return PhotoTexture(texels, uv)
