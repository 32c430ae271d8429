"""Validation of mesh arrays shared by the core algorithms."""

import numpy as np

from .errors import EStopError


def as_vertices(vertices, what="mesh"):
    V = np.asarray(vertices, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise EStopError(f"The {what} vertices must be an (N, 3) array, got shape {V.shape}.")
    if V.shape[0] == 0:
        raise EStopError(f"The {what} has no vertices: add geometry to it first.")
    if not np.isfinite(V).all():
        raise EStopError(f"The {what} has vertices at infinite or NaN positions: fix or delete them first.")
    return V


def as_faces(faces, vertex_count, what="mesh"):
    F = np.asarray(faces)
    if F.size == 0:
        raise EStopError(f"The {what} has no faces: the method needs a surface, not loose vertices.")
    if F.ndim != 2 or F.shape[1] != 3 or not np.issubdtype(F.dtype, np.integer):
        raise EStopError(f"The {what} faces must be an (M, 3) integer array of triangles, got {F.dtype} {F.shape}.")
    F = F.astype(np.int64)
    if F.min() < 0 or F.max() >= vertex_count:
        raise EStopError(
            f"The {what} faces refer to vertex {F.max() if F.max() >= vertex_count else F.min()}, "
            f"but it has {vertex_count:,} vertices."
        )
    return F


def bounding_box_diagonal(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def same_triangles(faces_a, faces_b):
    """Whether two triangle lists hold the same triangles in whatever face order, each with the
    same orientation (its corners may start anywhere in their cycle)."""
    A, B = (_lowest_corner_first(np.asarray(F, dtype=np.int64).reshape(-1, 3)) for F in (faces_a, faces_b))
    if A.shape != B.shape:
        return False
    return np.array_equal(A[np.lexsort(A.T[::-1])], B[np.lexsort(B.T[::-1])])


def _lowest_corner_first(F):
    start = np.argmin(F, axis=1)[:, None]
    return np.take_along_axis(F, (start + np.arange(3)) % 3, axis=1)
