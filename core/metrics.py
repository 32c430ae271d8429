"""Distortion measures of an interpolation, as in the paper's Tables 1 and 2.

For each in-between at time t the reference is the linear blend of the two
key poses' measures, A_ref = (1 - t) A(source) + t A(target); the distortion is
the relative change (A(t) - A_ref) / A_ref. The same is done for the signed
enclosed volume (closed meshes only) and, per edge, for the edge lengths.
"""

from dataclasses import dataclass

import igl
import numpy as np
import scipy.sparse as sp

from .elementwise import chunks, cross_rows


def area_and_volume(vertices, faces):
    """Surface area and signed enclosed volume (meaningful for closed, outward-oriented surfaces)."""
    XT = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64).T)
    F = np.asarray(faces, dtype=np.int64)
    area = volume = 0.0
    for part in chunks(len(F)):
        # One gather of the corners serves both; (b-a) x (c-a) = b x c + c x a + a x b.
        a, b, c = (XT[:, F[part, k]] for k in range(3))
        bc = cross_rows(b, c)
        area += 0.5 * np.sqrt(((bc + cross_rows(c, a) + cross_rows(a, b)) ** 2).sum(axis=0)).sum()
        volume += (a * bc).sum() / 6.0
    return float(area), float(volume)


def vertex_areas(vertices, faces):
    """Barycentric vertex areas: a third of each incident triangle's area (0 for loose vertices)."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) == 0:
        return np.zeros(len(V))
    return np.bincount(F.ravel(), weights=np.repeat(igl.doublearea(V, F) / 6.0, 3), minlength=len(V))


def surface_area(vertices, faces):
    return area_and_volume(vertices, faces)[0]


def enclosed_volume(vertices, faces):
    """Signed volume enclosed by a closed, consistently oriented surface (positive for outward normals)."""
    return area_and_volume(vertices, faces)[1]


def is_closed(faces):
    """True when every edge is shared by exactly two faces that traverse it in opposite directions."""
    F = np.asarray(faces, dtype=np.int64)
    if len(F) == 0:
        return False
    n = int(F.max()) + 1
    tails, heads = F.ravel(), F[:, [1, 2, 0]].ravel()
    directed = sp.coo_matrix((np.ones(len(tails)), (tails, heads)), shape=(n, n)).tocsr()
    if directed.nnz != len(tails):
        return False  # an edge traversed twice the same way: non-manifold or misoriented
    return (directed - directed.T).count_nonzero() == 0


@dataclass
class DistortionReport:
    """Per-step relative changes and their summaries; ``volume`` is None for open meshes."""

    ts: np.ndarray
    area: np.ndarray
    volume: np.ndarray | None
    edge_length: np.ndarray | None  # mean over edges of |relative length change|, per step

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


def distortion_report(frames, ts, source_vertices, target_vertices, faces, edge_lengths=True):
    """Area, volume and (optionally) edge-length distortion of ``frames`` (poses at times ``ts``)."""
    F = np.asarray(faces, dtype=np.int64)
    ts = np.asarray(ts, dtype=np.float64)
    closed = is_closed(F)
    E = igl.edges(F) if edge_lengths else None

    def measures(X):
        X = np.asarray(X, dtype=np.float64)
        area, volume = area_and_volume(X, F)
        lengths = np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1) if edge_lengths else None
        return area, volume if closed else np.nan, lengths

    (a0, v0, l0), (a1, v1, l1) = measures(source_vertices), measures(target_vertices)
    area, volume, edge = [], [], []
    for t, X in zip(ts, frames):
        a, v, lengths = measures(X)
        area.append(a / ((1.0 - t) * a0 + t * a1) - 1.0)
        volume.append(v / ((1.0 - t) * v0 + t * v1) - 1.0)
        if edge_lengths:
            reference = (1.0 - t) * l0 + t * l1
            ok = reference > 0
            edge.append(float(np.mean(np.abs(lengths[ok] / reference[ok] - 1.0))) if ok.any() else 0.0)
    return DistortionReport(ts, np.array(area), np.array(volume) if closed else None,
                            np.array(edge) if edge_lengths else None)


def heat_colours(values, high):
    """RGBA rows of a heat map (libigl's jet): 0 blue, ``high`` and beyond red."""
    x = np.clip(np.asarray(values, dtype=np.float64) / max(high, 1e-300), 0.0, 1.0)
    return np.hstack([igl.colormap(igl.JET, x, False), np.ones((len(x), 1))])
