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

from .meshcheck import bounding_box_diagonal


def area_and_volume(vertices, faces):
    """Surface area and signed enclosed volume (meaningful for closed, outward-oriented surfaces)."""
    area, volume = areas_and_volumes([vertices], faces)
    return float(area[0]), float(volume[0])


def areas_and_volumes(poses, faces):
    """Surface areas and signed enclosed volumes of several poses of one mesh: two (K,) arrays.

    Both by libigl per pose (the volume is centroid's surface integral, sum of a . (b x c) / 6):
    0.33 s for 26 poses at 213k faces, against 0.56 s for numpy's gathers and cross products."""
    F = np.asarray(faces, dtype=np.int64)
    area, volume = np.zeros(len(poses)), np.zeros(len(poses))
    if len(F) == 0:
        return area, volume
    for k, X in enumerate(poses):
        X = np.ascontiguousarray(X, dtype=np.float64)
        area[k] = 0.5 * igl.doublearea(X, F).sum()
        volume[k] = igl.centroid(X, F)[1]
    return area, volume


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

    areas, volumes = areas_and_volumes([source_vertices, target_vertices, *frames], F)
    (a0, a1), (v0, v1) = areas[:2], volumes[:2]
    area = areas[2:] / ((1.0 - ts) * a0 + ts * a1) - 1.0
    volume = volumes[2:] / ((1.0 - ts) * v0 + ts * v1) - 1.0 if closed else None
    edge = None
    if edge_lengths:
        def lengths(X):
            X = np.asarray(X, dtype=np.float64)
            return np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)

        l0, l1, edge = lengths(source_vertices), lengths(target_vertices), []
        for t, X in zip(ts, frames):
            reference = (1.0 - t) * l0 + t * l1
            ok = reference > 0
            edge.append(float(np.mean(np.abs(lengths(X)[ok] / reference[ok] - 1.0))) if ok.any() else 0.0)
        edge = np.array(edge)
    return DistortionReport(ts, area, volume, edge)


def still_part_drift(frames, ts, source_vertices, target_vertices, still=0.001):
    """The largest drift, as a fraction of the diagonal, of the vertices that move less than
    ``still`` of the diagonal between the key poses, from where they are in the linear
    interpolation (their place, give or take that little move), over all in-betweens.
    None when no vertex is that still."""
    V0, V1 = np.asarray(source_vertices, dtype=np.float64), np.asarray(target_vertices, dtype=np.float64)
    diagonal = max(bounding_box_diagonal(V0), bounding_box_diagonal(V1))
    keep = np.linalg.norm(V1 - V0, axis=1) < still * diagonal
    if not keep.any():
        return None
    drift = [np.linalg.norm(X[keep] - ((1 - t) * V0[keep] + t * V1[keep]), axis=1).max() for X, t in zip(frames, ts)]
    return float(max(drift)) / diagonal


def heat_colours(values, high):
    """RGBA rows of a heat map (libigl's jet): 0 blue, ``high`` and beyond red."""
    x = np.clip(np.asarray(values, dtype=np.float64) / max(high, 1e-300), 0.0, 1.0)
    return np.hstack([igl.colormap(igl.JET, x, False), np.ones((len(x), 1))])


def surface_samples(vertices, faces, count, seed=0):
    """``count`` points spread uniformly over the surface (by area)."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    area = igl.doublearea(V, F)
    face = rng.choice(len(F), count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    a, b, c = V[F[face, 0]], V[F[face, 1]], V[F[face, 2]]
    return (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c


@dataclass(frozen=True)
class SurfaceComparison:
    chamfer: float      # mean of the two mean nearest-sample distances
    precision: float    # share of the result's samples within ``threshold`` of the truth
    recall: float       # share of the truth's samples within ``threshold`` of the result
    f_score: float
    threshold: float
    junk: float = 0.0   # share of the result's area near the ground but 3 ``threshold`` or more off the figure


def compare_surfaces(vertices, faces, true_vertices, true_faces, threshold, samples=250_000, seed=0, above=None,
                     ground_band=None):
    """Chamfer distance and F-score of a reconstruction against the true surface, from
    ``samples`` area-uniform points on each (so the truth against itself is not exactly 0).
    ``above``: only the parts of both above the height z = ``above`` count (a figure standing on
    the ground: the ground and the soles are not the figure's shape). ``junk`` (with
    ``ground_band``): the share of the result's area below z = ``ground_band`` and 3 ``threshold``
    or more off the figure: the turntable and the shadows on it, taken for figure."""
    from scipy.spatial import cKDTree

    mine = surface_samples(vertices, faces, samples, seed)
    truth = surface_samples(true_vertices, true_faces, samples, seed + 1)
    to_truth = cKDTree(truth).query(mine, workers=-1)[0]
    junk = float(((to_truth > 3 * threshold) & (mine[:, 2] < ground_band)).mean()) if ground_band is not None else 0.0
    if above is not None:
        to_truth = to_truth[mine[:, 2] > above]
        mine, truth = mine[mine[:, 2] > above], truth[truth[:, 2] > above]
    to_mine = cKDTree(mine).query(truth, workers=-1)[0]
    precision, recall = float((to_truth < threshold).mean()), float((to_mine < threshold).mean())
    f = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return SurfaceComparison(0.5 * (to_truth.mean() + to_mine.mean()), precision, recall, f, threshold, junk)


def mesh_mask(vertices, faces, camera):
    """Pixels a mesh covers in a camera (dict K, R, t, width, height; x_cam = R X + t): its
    triangles filled."""
    mask = np.zeros((int(camera["height"]), int(camera["width"])), dtype=bool)
    for _, row, col, _ in covered_pixels(vertices, faces, camera):
        mask[row, col] = True
    return mask


def covered_pixels(vertices, faces, camera, chunk=1 << 22):
    """The pixels whose centres each triangle covers in a camera, for all triangles at once (each
    tested within its own box, at most ``chunk`` box pixels per pass): yields ``(face, row, col,
    weights)`` arrays, one entry per covered pixel, ``weights`` its barycentric coordinates in the
    face (N, 3), to interpolate a depth."""
    V, F = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    h, w = int(camera["height"]), int(camera["width"])
    Xc = V @ np.asarray(camera["R"]).T + np.asarray(camera["t"])
    uvw = Xc @ np.asarray(camera["K"]).T
    u, v = uvw[:, 0] / uvw[:, 2], uvw[:, 1] / uvw[:, 2]
    pu, pv = u[F], v[F]
    with np.errstate(invalid="ignore"):  # a vertex at the camera's centre: its box is empty
        x0 = np.maximum(np.ceil(pu.min(axis=1) - 0.5), 0)
        x1 = np.minimum(np.floor(pu.max(axis=1) - 0.5), w - 1)
        y0 = np.maximum(np.ceil(pv.min(axis=1) - 0.5), 0)
        y1 = np.minimum(np.floor(pv.max(axis=1) - 0.5), h - 1)
        d = (pv[:, 1] - pv[:, 2]) * (pu[:, 0] - pu[:, 2]) + (pu[:, 2] - pu[:, 1]) * (pv[:, 0] - pv[:, 2])
        keep = np.flatnonzero((x1 >= x0) & (y1 >= y0) & (np.abs(d) >= 1e-12))
    x0, y0 = x0[keep].astype(np.int64), y0[keep].astype(np.int64)
    width = x1[keep].astype(np.int64) - x0 + 1
    boxes = width * (y1[keep].astype(np.int64) - y0 + 1)
    pu, pv, d = pu[keep], pv[keep], d[keep]
    ends = np.cumsum(boxes)
    first = 0
    while first < len(keep):
        last = max(int(np.searchsorted(ends, ends[first] - boxes[first] + chunk, side="right")), first + 1)
        n = boxes[first:last]
        face = np.repeat(np.arange(first, last), n)
        row, col = np.divmod(np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n), width[face])
        col, row = x0[face] + col, y0[face] + row
        X, Y = col + 0.5, row + 0.5  # pixel centres
        a, b = pu[face], pv[face]
        l0 = ((b[:, 1] - b[:, 2]) * (X - a[:, 2]) + (a[:, 2] - a[:, 1]) * (Y - b[:, 2])) / d[face]
        l1 = ((b[:, 2] - b[:, 0]) * (X - a[:, 2]) + (a[:, 0] - a[:, 2]) * (Y - b[:, 2])) / d[face]
        inside = (l0 >= 0) & (l1 >= 0) & (l0 + l1 <= 1)
        l0, l1 = l0[inside], l1[inside]
        yield keep[face[inside]], row[inside], col[inside], np.stack([l0, l1, 1 - l0 - l1], axis=1)
        first = last


def mask_iou(a, b):
    return float((a & b).sum() / max((a | b).sum(), 1))


def middlebury_silhouette(image, camera, box):
    """Ground-truth silhouette of a Middlebury multi-view photo: the dataset's own threshold (any
    channel above 0.19 on the black backdrop), closed over its dark shadows (dilated and eroded by
    10 px: its recipe erodes only 7 and so grows the outline by 3 px on purpose, for conservative
    hulls), kept inside the projection of the dataset's tight bounding box (``box``: (2, 3)
    corners), which drops the black drape that catches light in some views."""
    from scipy import ndimage

    def disk(r):
        y, x = np.mgrid[-r:r + 1, -r:r + 1]
        return x * x + y * y <= r * r

    mask = np.asarray(image).max(axis=2) / 255.0 > 0.19
    mask = ndimage.binary_erosion(ndimage.binary_dilation(mask, disk(10)), disk(10), border_value=1)
    lo, hi = np.asarray(box, dtype=np.float64)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    # the box's faces as triangles (corner index bits: x 4, y 2, z 1)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return mask & mesh_mask(corners, np.array(faces), camera)


def middlebury_box(readme):
    """The tight bounding box a Middlebury set's README.txt gives: (2, 3) corners."""
    import re

    text = open(readme).read()
    numbers = re.findall(r"\(([-\d.eE]+) ([-\d.eE]+) ([-\d.eE]+)\)", text[text.lower().index("bounding box"):])
    return np.array(numbers[:2], dtype=np.float64)


def middlebury_view_ious(vertices, faces, cameras, box):
    """Per Middlebury view (a camera dict with K, R, t and its photo's path): the IoU of the
    mesh's silhouette with the photo's (``middlebury_silhouette``)."""
    from .photos import read_photo

    ious = []
    for camera in cameras:
        image = read_photo(camera["path"])
        camera = dict(camera, width=image.shape[1], height=image.shape[0])
        ious.append(mask_iou(mesh_mask(vertices, faces, camera), middlebury_silhouette(image, camera, box)))
    return np.array(ious)


def face_area_change(frames, ts, source_vertices, target_vertices, faces):
    """Mean over the in-betweens of sum |A_f(t) - A_f,ref(t)| / sum A_f,ref(t), per triangle f, with
    A_f,ref the linear blend of the key poses' areas: what the total's signed sum can hide."""
    F = np.asarray(faces, dtype=np.int64)
    double_area = lambda V: igl.doublearea(np.asarray(V, dtype=np.float64), F)  # noqa: E731
    A0, A1 = double_area(source_vertices), double_area(target_vertices)
    changes = []
    for t, X in zip(ts, frames):
        reference = (1 - t) * A0 + t * A1
        changes.append(np.abs(double_area(X) - reference).sum() / reference.sum())
    return float(np.mean(changes))
