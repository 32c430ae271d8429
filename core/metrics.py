"""Distortion measures of an interpolation, as in the paper's Tables 1 and 2.

For each in-between at time t the reference is the linear blend of the two
key poses' measures, A_ref = (1 - t) A(source) + t A(target); the distortion is
the relative change (A(t) - A_ref) / A_ref. The same is done for the signed
enclosed volume (closed meshes only) and, per edge, for the edge lengths.
"""

from dataclasses import dataclass

import igl
import numpy as np


def surface_area(vertices, faces):
    return float(igl.doublearea(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)).sum() / 2)


def enclosed_volume(vertices, faces):
    """Signed volume enclosed by a closed, consistently oriented surface (positive for outward normals)."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0)


def is_closed(faces):
    """True when every edge is shared by exactly two faces that traverse it in opposite directions."""
    F = np.asarray(faces, dtype=np.int64)
    if len(F) == 0:
        return False
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    forward = np.unique(directed, axis=0)
    if len(forward) != len(directed):
        return False  # an edge traversed twice the same way: open, non-manifold or misoriented
    backward = np.unique(directed[:, ::-1], axis=0)
    return bool(np.array_equal(forward, backward))


def relative_changes(measure, frames, ts, source_vertices, target_vertices):
    """(m(frame) - m_ref) / m_ref per frame, m_ref = (1 - t) m(source) + t m(target)."""
    m0, m1 = measure(source_vertices), measure(target_vertices)
    ts = np.asarray(ts, dtype=np.float64)
    reference = (1.0 - ts) * m0 + ts * m1
    values = np.array([measure(X) for X in frames])
    return (values - reference) / reference


@dataclass
class DistortionReport:
    """Per-step relative changes and their summaries; ``volume`` is None for open meshes."""

    ts: np.ndarray
    area: np.ndarray
    volume: np.ndarray | None
    edge_length: np.ndarray  # mean over edges of |relative length change|, per step

    @staticmethod
    def _stats(values):
        if values is None or len(values) == 0:
            return None
        return {"mean": float(np.mean(values)), "std": float(np.std(values)),
                "mean_abs": float(np.mean(np.abs(values))), "max_abs": float(np.max(np.abs(values)))}

    @property
    def area_stats(self):
        return self._stats(self.area)

    @property
    def volume_stats(self):
        return self._stats(self.volume)

    @property
    def edge_stats(self):
        return self._stats(self.edge_length)


def distortion_report(frames, ts, source_vertices, target_vertices, faces):
    """Area, volume and edge-length distortion of ``frames`` (poses at times ``ts``)."""
    F = np.asarray(faces, dtype=np.int64)
    V0 = np.asarray(source_vertices, dtype=np.float64)
    V1 = np.asarray(target_vertices, dtype=np.float64)
    area = relative_changes(lambda X: surface_area(X, F), frames, ts, V0, V1)
    volume = None
    if is_closed(F):
        volume = relative_changes(lambda X: enclosed_volume(X, F), frames, ts, V0, V1)
    E = igl.edges(F)
    length = lambda X: np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)
    l0, l1 = length(V0), length(V1)
    edge = []
    for t, X in zip(np.asarray(ts, dtype=np.float64), frames):
        reference = (1.0 - t) * l0 + t * l1
        ok = reference > 0
        edge.append(float(np.mean(np.abs(length(X)[ok] - reference[ok]) / reference[ok])) if ok.any() else 0.0)
    return DistortionReport(np.asarray(ts, dtype=np.float64), area, volume, np.array(edge))
