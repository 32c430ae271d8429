"""As-rigid-as-possible interpolation between two poses of one mesh.

The paper's method (E-StopMotion, sections 4.2.1-4.2.2, after Alexa 2000 and
Baxter 2008): every triangle, with a fourth vertex along its unit normal, has an
affine map A = R S from source to target. R is interpolated by angle about its
axis, S linearly from the identity, and the vertices at time t are the
area-weighted least-squares fit to the interpolated maps. The normal equations
are the cotangent Laplacian, which does not depend on t: it is factored once
and each t costs one right-hand side and one back-substitution.

Beyond the paper, each triangle's rotation angle is taken on the branch
(angle + 2*pi*k) that agrees with its neighbours, so a limb that curls by more
than 180 degrees relative to the body follows the real curl instead of
unwinding the short way round.
"""

import numpy as np
import igl
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu

from .elementwise import chunks, cross_rows
from .errors import EStopError
from .meshcheck import as_faces, as_vertices, bounding_box_diagonal
from .ordering import nested_dissection_order

# Relative size below which a triangle counts as degenerate (its normal and
# affine map are numerically meaningless), measured against diagonal**2.
_DEGENERATE_AREA = 1e-14
# Weight of the uniform-Laplacian term that keeps the system positive definite
# where degenerate faces leave vertices unconstrained. It pulls only towards the
# linear interpolation, which is exact at both ends, so endpoints stay exact.
_REGULARISATION = 1e-8


def linear_interpolate(source_vertices, target_vertices, t):
    """Per-vertex straight-line interpolation, the baseline ARAP is compared with."""
    V0 = np.asarray(source_vertices, dtype=np.float64)
    V1 = np.asarray(target_vertices, dtype=np.float64)
    return (1.0 - t) * V0 + t * V1


class ArapInterpolator:
    """Interpolates as-rigidly-as-possible from ``source_vertices`` to ``target_vertices``.

    Both poses share ``faces``. Construction does all the per-pair work (affine
    maps, polar decompositions, consistent rotation branches, the factorisation);
    ``interpolator(t)`` then returns the ``(N, 3)`` vertices at ``t`` in [0, 1], and
    ``interpolator.many(ts)`` several poses with one batched solve.
    """

    def __init__(self, source_vertices, target_vertices, faces):
        V0 = as_vertices(source_vertices, "source")
        V1 = as_vertices(target_vertices, "target")
        if V0.shape != V1.shape:
            raise EStopError(
                f"Source and target must share connectivity ({V0.shape[0]:,} vs {V1.shape[0]:,} vertices): "
                "register them first."
            )
        F = as_faces(faces, V0.shape[0], "source")
        self.source_vertices = V0
        self.target_vertices = V1
        self.faces = F
        diagonal = max(bounding_box_diagonal(V0), bounding_box_diagonal(V1), np.finfo(float).tiny)

        # Vertices that coincide in both poses are one material point split by a
        # seam (UVs, sharp edges): solve them as one, or the pieces drift apart.
        _, keep, to_welded = igl.remove_duplicate_vertices(np.hstack([V0, V1]), 1e-9 * diagonal)
        Fw = to_welded[F]
        Fw = Fw[(Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 2] != Fw[:, 0])]
        n = len(keep)
        edges = igl.edges(Fw) if len(Fw) else np.zeros((0, 2), dtype=np.int64)
        adjacency = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        n_comp, component = csgraph.connected_components(adjacency, directed=False)

        # Translation: each connected component follows its linearly
        # interpolated area-weighted centroid. One vertex per component is held
        # only as a gauge during the solve; the centroid shift afterwards makes
        # the result independent of which vertex that was. Vertices in no face
        # have no shape to keep and move linearly.
        referenced = np.zeros(n, dtype=bool)
        referenced[Fw.ravel()] = True
        gauge = np.full(n_comp, -1)
        candidates = np.flatnonzero(referenced)[::-1]
        gauge[component[candidates]] = candidates
        known = np.union1d(np.flatnonzero(~referenced), gauge[gauge >= 0])
        unknown = np.setdiff1d(np.arange(n), known)

        # One internal numbering: the unknowns in nested-dissection order (the
        # factor needs no further permutation, and neighbours sit close in
        # memory), then the known vertices; faces sorted to follow.
        position = np.full(n, -1)
        position[unknown] = np.arange(len(unknown))
        inner = position[edges]
        inner = inner[(inner >= 0).all(axis=1)]
        V0w, V1w = V0[keep], V1[keep]
        order = np.concatenate([unknown[nested_dissection_order(V0w[unknown], inner)], known])
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        self._n_unknown = len(unknown)
        self._to_internal = rank[to_welded]
        Fw = rank[Fw]
        Fw = Fw[np.argsort(Fw.min(axis=1), kind="stable")]
        edges = rank[edges]
        W0, W1 = V0w[order], V1w[order]
        component = component[order]
        self._W0, self._W1 = W0, W1

        area0 = 0.5 * igl.doublearea(W0, Fw) if len(Fw) else np.zeros(0)
        solid = area0 > _DEGENERATE_AREA * diagonal**2
        Fs = Fw[solid]
        self._area = area0[solid]

        rotation_vectors, stretch = _face_rotations_and_stretches(W0, W1, Fs)
        self.rotation_vectors = _consistent_branches(rotation_vectors, Fs)
        self._angle = np.linalg.norm(self.rotation_vectors, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            self._axis = np.ascontiguousarray(
                np.where(self._angle[:, None] > 0, self.rotation_vectors / self._angle[:, None], 0.0).T
            )
        self._stretch_columns = np.ascontiguousarray(stretch.transpose(2, 1, 0))  # [d, coordinate, face]

        # Area-weighted Poisson system: L = G^T M G is the cotangent Laplacian.
        if len(Fs):
            G = igl.grad(W0, Fs)
            self._GtM = (G.T @ sp.diags(np.tile(self._area, 3))).tocsr()
            L = (self._GtM @ G).tocsc()
        else:
            self._GtM = sp.csr_matrix((n, 0))
            L = sp.csc_matrix((n, n))
        # L X_lin(t) = (1 - t) L W0 + t L W1: two products now instead of one per step.
        self._L_W0, self._L_W1 = L @ W0, L @ W1
        adjacency = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        adjacency = (adjacency + adjacency.T).tocsr()
        uniform = sp.diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency
        scale = L.diagonal().mean() if len(Fs) else 1.0
        m = self._n_unknown
        system = (L + _REGULARISATION * scale * uniform).tocsc()[:m, :m]
        # SPD, already in a fill-reducing order: a Cholesky factorisation in LU form.
        self._lu = splu(system, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True}) if m else None

        mass = _vertex_mass(W0, Fw, n) + _vertex_mass(W1, Fw, n)
        comp_mass = np.bincount(component, weights=mass, minlength=n_comp)
        self._mass = np.where(comp_mass[component] > 0, mass, 1.0)  # all-degenerate parts: plain mean
        self._component, self._n_comp = component, n_comp
        self._comp_mass = np.bincount(component, weights=self._mass, minlength=n_comp)

    def __call__(self, t):
        return self.many([t])[0]

    def many(self, ts):
        """Vertices at each t in ``ts``: an array of shape ``(len(ts), N, 3)``."""
        ts = np.asarray(ts, dtype=np.float64).ravel()
        if ts.size == 0:
            return np.empty((0,) + self.source_vertices.shape)
        if ts.min() < 0.0 or ts.max() > 1.0:
            raise EStopError(f"Interpolation times must lie in [0, 1], got {ts.min():g} to {ts.max():g}.")
        n, m = len(self._W0), self._n_unknown
        # Solve for the correction to the linear interpolation: its right-hand
        # side vanishes at t = 0 and t = 1, so the endpoints are exact.
        rhs = np.empty((m, 3 * len(ts)), order="F")
        for i, t in enumerate(ts):
            full = self._GtM @ self._interpolated_gradients(t)
            full -= (1.0 - t) * self._L_W0
            full -= t * self._L_W1
            rhs[:, 3 * i:3 * i + 3] = full[:m]
        solution = self._lu.solve(rhs) if m else rhs
        out = np.empty((len(ts),) + self.source_vertices.shape)
        X = np.empty((n, 3))
        for i, t in enumerate(ts):
            X[:m] = solution[:, 3 * i:3 * i + 3]
            X[m:] = 0.0
            shift = np.stack(
                [np.bincount(self._component, weights=self._mass * X[:, c], minlength=self._n_comp)
                 for c in range(3)], axis=1,
            ) / self._comp_mass[:, None]
            X -= shift[self._component]
            X += (1.0 - t) * self._W0
            X += t * self._W1
            out[i] = X[self._to_internal]
        return out

    def _interpolated_gradients(self, t):
        """Per-face target gradients of the x, y, z coordinate functions at t: (3 * faces, 3).

        Column d of A(t) = R(t) S(t) is R(t) applied to column d of
        S(t) = (1 - t) I + t S, by Rodrigues' formula on component-major arrays:
        a few dozen flat numpy operations instead of stacks of 3x3 products.
        """
        out = np.empty((3, len(self._angle), 3))  # [column d, face, coordinate]
        for part in chunks(len(self._angle)):
            angle = t * self._angle[part]
            c, s = np.cos(angle), np.sin(angle)
            omc = 1.0 - c
            kx, ky, kz = self._axis[:, part]
            for d in range(3):
                vx, vy, vz = t * self._stretch_columns[d][:, part]
                if d == 0:
                    vx = vx + (1.0 - t)
                elif d == 1:
                    vy = vy + (1.0 - t)
                else:
                    vz = vz + (1.0 - t)
                along = (kx * vx + ky * vy + kz * vz) * omc
                out[d, part, 0] = vx * c + (ky * vz - kz * vy) * s + kx * along
                out[d, part, 1] = vy * c + (kz * vx - kx * vz) * s + ky * along
                out[d, part, 2] = vz * c + (kx * vy - ky * vx) * s + kz * along
        # Column c: the gradient of coordinate c on every face, in igl.grad's
        # row order (all faces' d/dx, then d/dy, then d/dz).
        return out.reshape(-1, 3)


def _vertex_mass(V, F, n):
    """Barycentric vertex areas (a third of each incident triangle)."""
    if len(F) == 0:
        return np.zeros(n)
    area = 0.5 * igl.doublearea(V, F)
    return np.bincount(F.ravel(), weights=np.repeat(area / 3.0, 3), minlength=n)


def _edges_and_normals(V, F, fallback_normals=None):
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    normal = np.cross(e1, e2)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = normal / length
    if fallback_normals is not None:
        bad = ~np.isfinite(unit).all(axis=1)
        unit[bad] = fallback_normals[bad]
    return e1, e2, unit, length[:, 0]


def _face_rotations_and_stretches(V0, V1, F):
    """Polar decomposition A = R S (det R = +1) of each face's source-to-target map."""
    if len(F) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3, 3))
    e1, e2, n, double_area = _edges_and_normals(V0, F)
    # A collapsed target triangle has no normal of its own; borrowing the
    # source's keeps its map finite (it is flattened in-plane either way).
    f1, f2, m, _ = _edges_and_normals(V1, F, fallback_normals=n)
    # A [e1 e2 n] = [f1 f2 m]. With n the unit normal, the inverse of
    # [e1 e2 n] has rows (e2 x n, n x e1) / |e1 x e2| and n: no 3x3 solves.
    r1 = np.cross(e2, n) / double_area[:, None]
    r2 = np.cross(n, e1) / double_area[:, None]
    A = f1[:, :, None] * r1[:, None, :] + f2[:, :, None] * r2[:, None, :] + m[:, :, None] * n[:, None, :]
    R, S = polar_decomposition(A)
    return rotation_vectors(R), S


def polar_decomposition(A, iterations=30):
    """A = R S with det R = +1 and S symmetric, for a stack of 3x3 matrices.

    Scaled Newton iteration (Higham 1986), X <- (g X + X^-T / g) / 2, on
    component-major arrays (each column of every matrix is a (3, n) array), so
    every step is a flat numpy operation: several times faster than a stack of
    SVDs. Matrices it does not suit (reflections, near-singular maps, any that
    have not converged) go through the SVD with the sign fix.
    """
    A = np.asarray(A, dtype=np.float64)
    scale = np.sqrt((A * A).sum(axis=(1, 2)))
    newton = np.linalg.det(A) > 1e-6 * scale**3
    X = np.ascontiguousarray((A[newton] / scale[newton, None, None]).transpose(2, 1, 0))  # [column, row, matrix]
    converged = np.zeros(X.shape[2], dtype=bool)
    for part in chunks(X.shape[2]):
        cols = list(X[:, :, part])
        for _ in range(iterations):
            c0, c1, c2 = cols
            cof = [cross_rows(c1, c2), cross_rows(c2, c0), cross_rows(c0, c1)]  # columns of det * X^-T
            det = (c0 * cof[0]).sum(axis=0)
            inv_norm2 = sum((c * c).sum(axis=0) for c in cof) / det**2
            gamma = np.sqrt(np.sqrt(inv_norm2 / sum((c * c).sum(axis=0) for c in cols)))
            new = [0.5 * (gamma * c + k / (gamma * det)) for c, k in zip(cols, cof)]
            change = np.max([np.abs(n - c).max(axis=0) for n, c in zip(new, cols)], axis=0)
            cols = new
            if change.max() < 1e-13:
                break
        X[:, :, part] = cols
        converged[part] = change < 1e-13
    cols = list(X)
    R = np.empty_like(A)
    R[newton] = np.stack(cols, axis=2).transpose(1, 0, 2)
    svd = np.flatnonzero(~newton)
    svd = np.union1d(svd, np.flatnonzero(newton)[~converged])
    if len(svd):
        U, _, Vt = np.linalg.svd(A[svd])
        flip = np.linalg.det(U) * np.linalg.det(Vt) < 0
        U[flip, :, 2] *= -1.0
        R[svd] = U @ Vt
    S = np.einsum("fji,fjk->fik", R, A)
    return R, 0.5 * (S + S.transpose(0, 2, 1))


def rotation_vectors(R):
    """Axis * angle (angle in [0, pi]) of a stack of rotation matrices, via quaternions (Shepperd)."""
    R = np.asarray(R, dtype=np.float64)
    trace = np.trace(R, axis1=1, axis2=2)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    case = np.argmax(np.concatenate([trace[:, None], diag], axis=1), axis=1)
    q = np.empty((len(R), 4))  # w, x, y, z
    i = case == 0
    w = 0.5 * np.sqrt(np.maximum(1.0 + trace[i], 0.0))
    q[i] = np.stack([w, (R[i, 2, 1] - R[i, 1, 2]) / (4 * w), (R[i, 0, 2] - R[i, 2, 0]) / (4 * w),
                     (R[i, 1, 0] - R[i, 0, 1]) / (4 * w)], axis=1)
    for axis in range(3):
        i = case == axis + 1
        a, b, c = axis, (axis + 1) % 3, (axis + 2) % 3
        x = 0.5 * np.sqrt(np.maximum(1.0 + 2 * R[i, a, a] - trace[i], 0.0))
        q[i, 0] = (R[i, c, b] - R[i, b, c]) / (4 * x)
        q[i, 1 + a] = x
        q[i, 1 + b] = (R[i, a, b] + R[i, b, a]) / (4 * x)
        q[i, 1 + c] = (R[i, a, c] + R[i, c, a]) / (4 * x)
    q[q[:, 0] < 0] *= -1.0
    vec_norm = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(vec_norm, q[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(vec_norm > 1e-12, angle / vec_norm, 2.0)  # small angles: 2 * sin(a/2)/a -> 2
    return q[:, 1:] * scale[:, None]


def rotation_matrices(rotation_vectors):
    """Rodrigues' formula for a stack of axis * angle vectors (any angle, several turns included)."""
    r = np.asarray(rotation_vectors, dtype=np.float64)
    angle = np.linalg.norm(r, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle[:, None] > 1e-300, r / angle[:, None], 0.0)
    K = np.zeros((len(r), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    sin, cos = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + sin * K + (1.0 - cos) * (K @ K)


def _consistent_branches(rotation_vectors, faces):
    """Chooses each face's angle branch (angle + 2*pi*k about its axis) to agree with its neighbours.

    Breadth-first over the face graph of each connected part, starting from its
    least-rotated region: a face takes the branch nearest to the face it was
    reached from, which already has its final value. Whole layers of the search
    are processed at once, so this is a few hundred numpy steps, not a loop per face.
    """
    r = rotation_vectors.copy()
    m = len(r)
    if m < 2:
        return r
    angle = np.linalg.norm(r, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(angle[:, None] > 1e-12, r / angle[:, None], 0.0)
    adjacency = igl.facet_adjacency_matrix(faces).astype(np.float64).tocsr()
    adjacency.data[:] = 1.0
    n_parts, part = csgraph.connected_components(adjacency, directed=False)
    # Seed at the least-rotated region, not at one noisy face: smooth the angle once.
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    smoothed = (adjacency @ angle + angle) / (degree + 1.0)
    seeds = np.empty(n_parts, dtype=np.int64)
    by_angle = np.argsort(smoothed)[::-1]
    seeds[part[by_angle]] = by_angle  # the last write per part is its least-rotated face
    # One search from a virtual root (index m) joined to every seed.
    root_row = sp.csr_matrix((np.ones(n_parts), (np.zeros(n_parts, dtype=np.int64), seeds)), shape=(1, m))
    graph = sp.bmat([[adjacency, sp.csr_matrix((m, 1))], [root_row, sp.csr_matrix((1, 1))]], format="csr")
    visit, predecessor = csgraph.breadth_first_order(graph, m, directed=True, return_predecessors=True)
    visit = visit[1:]
    parent = predecessor[visit]
    # In breadth-first order the parents' visit positions never decrease, so
    # each layer is a contiguous run: the faces whose parent precedes it.
    position = np.empty(m + 1, dtype=np.int64)
    position[m] = -1
    position[visit] = np.arange(m)
    parent_position = position[parent]
    start = int(np.searchsorted(parent_position, 0))  # the seeds keep their principal branch
    while start < m:
        stop = int(np.searchsorted(parent_position, start))
        face, ref = visit[start:stop], r[parent[start:stop]]
        k = np.rint((np.einsum("ij,ij->i", axis[face], ref) - angle[face]) / (2 * np.pi))
        r[face] = axis[face] * (angle[face] + 2 * np.pi * k)[:, None]
        start = stop
    return r
