"""Non-rigid registration of one scan onto another (non-rigid ICP with landmarks).

After the paper (section 4.1, Amberg et al. 2007): a global similarity from the
landmarks, then a deformation of the source onto the target driven by closest
points and landmarks, under a regularisation that is lowered step by step.

Beyond the paper, whose stated failure is a limb that rotates a lot (affine
transforms per vertex cannot follow large rotations):
- the source is first warped as-rigidly-as-possible with the landmarks as
  handles, so large rotations are taken before any closest point is trusted;
- the regulariser is ARAP (rotations are free, only stretch costs);
- closest points are taken both ways, source to target and target to source,
  so parts cannot slide off and leave some of the target uncovered;
- the stiffness starts high enough that whole parts move nearly rigidly onto
  the target's shape before the fit turns local;
- coarse to fine: the whole schedule runs on a decimated copy (many cheap
  iterations), the full mesh follows it as-rigidly-as-possible, and only the
  low stiffnesses are repeated at full resolution.
A final projection puts every vertex on the target surface.
"""

import time
from dataclasses import dataclass, field

import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .errors import EStopError
from .meshcheck import as_faces, as_vertices, bounding_box_diagonal
from .metrics import surface_area, vertex_areas
from .ordering import nested_dissection_order


@dataclass
class NricpOptions:
    """Settings of ``register_nricp``; the defaults suit scans of one character in two poses."""

    stiffness: tuple = (50.0, 20.0, 8.0, 4.0, 2.0, 1.0, 0.5, 0.25)  # ARAP weight per step (data term = 1)
    iterations: int = 6  # correspondence updates (each one local/global ARAP step) per stiffness, at most
    tolerance: float = 2e-4  # a step ends when no vertex moves more than this (x target diagonal)
    landmark_weight: float = 10.0  # per landmark, relative to one vertex's data term
    landmark_until: float = 1.0  # landmarks are dropped below this stiffness
    symmetric_weight: float = 1.0  # target-to-source term; 0 turns it off
    max_normal_angle: float = 90.0  # degrees; correspondences whose normals differ more are ignored
    outlier_distance: float = 0.1  # correspondences farther than this (x target diagonal) are ignored
    coarse_faces: int = 3000  # fit a decimated copy first (0: off); the full mesh then follows it
    fine_from: float = 2.0  # stiffnesses up to this are repeated on the full mesh
    fine_iterations: int = 3
    handoff_iterations: int = 20  # ARAP iterations carrying the coarse fit over to the full mesh
    prewarp: bool = True
    project: bool = True


@dataclass
class StiffnessStep:
    stiffness: float
    iterations: int
    mean_distance: float  # mean distance of the source vertices to the target surface after the step
    seconds: float


@dataclass
class NricpResult:
    vertices: np.ndarray  # (N, 3): the source moved onto the target, with the source's connectivity
    distances: np.ndarray  # (N,) distance of each result vertex to the target surface
    target_distances: np.ndarray  # (M,) distance of each target vertex to the result surface
    history: list = field(default_factory=list)  # one StiffnessStep per stiffness
    similarity: tuple = None  # (scale, R, t) of the initial alignment: x -> scale * R @ x + t
    warnings: list = field(default_factory=list)  # things the artist should know (holes, loose vertices...)

    @property
    def rmse(self):
        """RMS distance of the result to the target surface."""
        return float(np.sqrt(np.mean(self.distances ** 2)))

    @property
    def hausdorff(self):
        """Two-sided Hausdorff distance between the result and the target."""
        return float(max(self.distances.max(), self.target_distances.max()))


def register_nricp(source_vertices, source_faces, target_vertices, target_faces, landmarks=(), options=None,
                   progress=None):
    """Deforms the source mesh onto the target and returns an ``NricpResult``.

    ``landmarks``: ``(source_vertex_index, target_vertex_index)`` pairs. With 3 or
    more the initial alignment is their Procrustes fit; with fewer, centroids,
    principal axes and rigid ICP, which only works for similar-looking poses.
    ``progress(fraction, message)`` is called as the work goes on; when it
    returns False the registration stops with an EStopError.
    """
    opts = options or NricpOptions()
    Vs = as_vertices(source_vertices, "source")
    Fs = as_faces(source_faces, len(Vs), "source")
    Vt = as_vertices(target_vertices, "target")
    Ft = as_faces(target_faces, len(Vt), "target")
    pairs = _landmark_pairs(landmarks, len(Vs), len(Vt))
    diagonal = bounding_box_diagonal(Vt)
    if diagonal == 0 or bounding_box_diagonal(Vs) == 0:
        raise EStopError("A mesh has no extent (all its vertices coincide): pick real key-pose meshes.")
    target = _Target(Vt, Ft)
    warnings = _mesh_warnings(Fs, Ft, pairs)

    scale, R, t = _similarity(Vs, Fs, target, pairs, diagonal)
    X = scale * Vs @ R.T + t
    reference = X
    regulariser = _ArapRegulariser(X, Fs)
    active = pairs[regulariser.referenced[pairs[:, 0]]]
    if opts.prewarp and len(active):
        X = _arap_warp(X, Fs, active[:, 0], Vt[active[:, 1]], regulariser.referenced)

    report = progress or (lambda fraction, message: True)
    history = []
    coarse = _coarse_mesh(X, Fs, opts.coarse_faces)
    if coarse is not None:
        keep, faces = coarse
        position = np.full(len(X), -1)
        position[keep] = np.arange(len(keep))
        nearest = keep[np.argmin(((X[active[:, 0], None, :] - X[keep][None]) ** 2).sum(axis=2), axis=1)] \
            if len(active) else np.zeros(0, dtype=np.int64)
        coarse_pairs = np.stack([position[nearest], active[:, 1]], axis=1) if len(active) else active
        stride = max(1, len(Vt) // (2 * len(keep)))
        Y = _fit(X[keep], faces, _ArapRegulariser(reference[keep], faces), target, coarse_pairs, opts.stiffness,
                 opts.iterations, opts, diagonal, lambda f, m: report(0.7 * f, m), history, stride)
        # Carry the coarse fit over: the full mesh follows it as-rigidly-as-possible.
        handles = np.concatenate([keep, active[:, 0]])
        goals = np.concatenate([Y, Vt[active[:, 1]]])
        X = _arap_warp(X, Fs, handles, goals, regulariser.referenced, iterations=opts.handoff_iterations)
        fine = tuple(k for k in opts.stiffness if k <= opts.fine_from)
        X = _fit(X, Fs, regulariser, target, active, fine, opts.fine_iterations, opts, diagonal,
                 lambda f, m: report(0.7 + 0.3 * f, m), history, 1)
    else:
        X = _fit(X, Fs, regulariser, target, active, opts.stiffness, opts.iterations, opts, diagonal, report,
                 history, 1)

    if opts.project:
        X = np.where(regulariser.referenced[:, None], target.tree.squared_distance(Vt, Ft, X)[2], X)
    distances = np.sqrt(target.tree.squared_distance(Vt, Ft, X)[0])
    target_distances = np.sqrt(igl.point_mesh_squared_distance(Vt, X, Fs)[0])
    return NricpResult(X, distances, target_distances, history, (scale, R, t), warnings)


def _fit(X, F, regulariser, target, active, stiffnesses, iterations, opts, diagonal, report, history, stride):
    """The non-rigid ICP proper: for each stiffness, alternate correspondences and ARAP steps."""
    Vt = target.V
    mass = regulariser.mass
    for step, stiffness in enumerate(stiffnesses):
        if report(step / (len(stiffnesses) + 1), f"Registering: stiffness {stiffness:g}") is False:
            raise EStopError("Registration cancelled.")
        start = time.perf_counter()
        with_landmarks = len(active) and stiffness >= opts.landmark_until
        for iteration in range(1, iterations + 1):
            # Correspondences, rotations (local step), then the positions (global step).
            w, closest = target.forward(X, F, opts, diagonal)
            system = regulariser.system(stiffness) + sp.diags(w * mass)
            data_rhs = (w * mass)[:, None] * closest
            if opts.symmetric_weight > 0:
                B, wt, points = target.backward(X, F, opts, diagonal, stride)
                BtW = B.T @ sp.diags(wt * opts.symmetric_weight)
                system = system + BtW @ B
                data_rhs += BtW @ points
            if with_landmarks:
                weight = np.bincount(active[:, 0], minlength=len(X)) * opts.landmark_weight * mass.mean()
                system = system + sp.diags(weight)
                np.add.at(data_rhs, active[:, 0], opts.landmark_weight * mass.mean() * Vt[active[:, 1]])
            X_new = regulariser.factor(system)(data_rhs + regulariser.rhs(X, stiffness))
            moved = np.abs(X_new - X).max()
            X = X_new
            if moved < opts.tolerance * diagonal:
                break
        distance = np.sqrt(target.tree.squared_distance(Vt, target.F, X)[0])
        history.append(StiffnessStep(stiffness, iteration, float(distance.mean()), time.perf_counter() - start))
    return X


def _coarse_mesh(X, F, faces):
    """A decimated copy whose vertices are source vertices: (their indices, its faces), or None."""
    if not faces or len(F) < 2 * faces:
        return None
    try:
        _, G, _, birth = igl.decimate(X, F.astype(np.int32), faces)
    except (RuntimeError, ValueError):  # libigl needs a manifold mesh
        return None
    return birth.astype(np.int64), G.astype(np.int64)


def _landmark_pairs(landmarks, n_source, n_target):
    pairs = np.asarray(list(landmarks), dtype=np.int64).reshape(-1, 2)
    bad = (pairs[:, 0] < 0) | (pairs[:, 0] >= n_source) | (pairs[:, 1] < 0) | (pairs[:, 1] >= n_target)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise EStopError(
            f"Landmark {i + 1} ({pairs[i, 0]} -> {pairs[i, 1]}) is out of range: the source has "
            f"{n_source:,} vertices and the target {n_target:,}. Pick the landmarks again."
        )
    return pairs


def _mesh_warnings(Fs, Ft, pairs):
    warnings = []
    boundary = len(igl.boundary_facets(Ft)[0])
    if boundary:
        warnings.append(f"The target has holes ({boundary:,} boundary edges): nothing is pulled into them.")
    if not igl.is_edge_manifold(Ft)[0]:
        warnings.append("The target has non-manifold edges: clean it for a better fit.")
    loose = np.setdiff1d(pairs[:, 0], Fs.ravel())
    if len(loose):
        warnings.append(f"{len(loose)} landmark(s) sit on loose source vertices (in no face) and are ignored.")
    return warnings


class _Target:
    """The fixed target surface: its search tree, normals and areas, built once."""

    def __init__(self, V, F):
        self.V, self.F = V, F
        self.tree = igl.AABB()
        self.tree.init(V, F)
        self.face_normals = igl.per_face_normals(V, F, np.array([0.0, 0.0, 1.0]))
        self.vertex_normals = igl.per_vertex_normals(V, F)
        self.mass = vertex_areas(V, F)
        boundary = np.zeros(len(V), dtype=bool)
        edges = igl.boundary_facets(F)[0]
        boundary[edges.ravel()] = True
        self.boundary_face = boundary[F].sum(axis=1) >= 2  # a face with a boundary edge (or two)

    def forward(self, X, F, opts, diagonal):
        """Weights (0 or 1) and closest target points for every source vertex."""
        d2, face, closest = self.tree.squared_distance(self.V, self.F, X)
        normals = igl.per_vertex_normals(X, F)
        ok = np.einsum("ij,ij->i", normals, self.face_normals[face]) > np.cos(np.radians(opts.max_normal_angle))
        ok &= d2 < (opts.outlier_distance * diagonal) ** 2
        ok &= ~self.boundary_face[face]
        return ok.astype(np.float64), closest

    def backward(self, X, F, opts, diagonal, stride=1):
        """Target vertices' (every ``stride``-th) closest points on the source, as barycentric rows, area-weighted."""
        P = self.V[::stride]
        d2, face, closest = igl.point_mesh_squared_distance(P, X, F)
        corners = F[face]
        bary = igl.barycentric_coordinates(closest, X[corners[:, 0]], X[corners[:, 1]], X[corners[:, 2]])
        normals = igl.per_face_normals(X, F, np.array([0.0, 0.0, 1.0]))[face]
        ok = np.einsum("ij,ij->i", normals, self.vertex_normals[::stride]) > np.cos(np.radians(opts.max_normal_angle))
        ok &= d2 < (opts.outlier_distance * diagonal) ** 2
        rows = np.repeat(np.arange(len(P)), 3)
        B = sp.csr_matrix((bary.ravel(), (rows, corners.ravel())), shape=(len(P), len(X)))
        return B, stride * ok * self.mass[::stride] / self.mass.mean(), P


def _similarity(Vs, Fs, target, pairs, diagonal):
    """x -> s R x + t: Procrustes on 3+ landmarks, else centroids, principal axes and rigid ICP."""
    if len(pairs) >= 3:
        s, R, t = igl.procrustes(Vs[pairs[:, 0]], target.V[pairs[:, 1]], True, False)
        return float(s), R.T, t  # igl fits s * X @ R + t on row vectors
    # Without landmarks the scale comes from the areas and only a rigid motion is fitted:
    # with a free scale, ICP can shrink anything onto any surface.
    scale = np.sqrt(surface_area(target.V, target.F) / surface_area(Vs, Fs))
    cs, ct = Vs.mean(axis=0), target.V.mean(axis=0)
    axes_s, axes_t = _principal_axes(Vs - cs), _principal_axes(target.V - ct)
    best = None
    for signs in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]):  # the proper flips of the axes
        R = axes_t @ np.diag(signs) @ axes_s.T
        R, t = _rigid_icp(scale * Vs, R, ct - scale * R @ cs, target)
        X = scale * Vs @ R.T + t
        there = np.sqrt(target.tree.squared_distance(target.V, target.F, X)[0]).mean()
        back = np.sqrt(igl.point_mesh_squared_distance(target.V, X, Fs)[0]).mean()
        d = 0.5 * (there + back)
        if best is None or d < best[0]:
            best = (d, R, t)
    if best[0] > 0.03 * diagonal:
        given = f"{len(pairs)} landmark" + ("" if len(pairs) == 1 else "s")
        raise EStopError(
            f"The meshes do not line up without landmarks ({given} given, mean distance after alignment "
            f"{100 * best[0] / diagonal:.1f} % of the target's size): add at least 3 landmark pairs, "
            "spread over the body (10-15 is best)."
        )
    return scale, best[1], best[2]


def _principal_axes(P):
    _, _, Vt = np.linalg.svd(P, full_matrices=False)
    axes = Vt.T
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes


def _rigid_icp(V, R, t, target, iterations=20):
    for _ in range(iterations):
        closest = target.tree.squared_distance(target.V, target.F, V @ R.T + t)[2]
        _, Rt, t = igl.procrustes(V, closest, False, False)
        R = Rt.T
    return R, t


def _arap_warp(X, F, handles, positions, referenced, iterations=20):
    """As-rigid-as-possible deformation of (X, F) moving vertices ``handles`` to ``positions``.

    Loose vertices (in no face) stay where they are; libigl's ARAP needs every vertex in a face.
    """
    index = np.full(len(X), -1)
    index[referenced] = np.arange(referenced.sum())
    handles, first = np.unique(index[handles], return_index=True)
    data = igl.ARAPData()
    data.max_iter = iterations
    inner = X[referenced]
    igl.arap_precomputation(inner, index[F], 3, handles.astype(np.int32), data)
    warped = X.copy()
    warped[referenced] = igl.arap_solve(positions[first], data, inner.copy())
    return warped


class _ArapRegulariser:
    """stiffness * sum_ij w_ij |(x_i - x_j) - R_i (p_i - p_j)|^2 over the reference shape p's edges."""

    def __init__(self, P, F):
        n = len(P)
        L = igl.cotmatrix(P, F).tocoo()
        off = L.row != L.col
        i, j = L.row[off], L.col[off]
        # Clamped cotangent weights: obtuse triangles would give negative ones.
        w = np.maximum(L.data[off], 1e-3 * np.abs(L.data[off]).mean())
        self.i, self.j, self.w, self.n = i, j, w, n
        W = sp.csr_matrix((w, (i, j)), shape=(n, n))
        self.laplacian = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        self.edge_vectors = P[i] - P[j]
        self.referenced = np.zeros(n, dtype=bool)
        self.referenced[F.ravel()] = True
        mass = vertex_areas(P, F)
        self.mass = mass / mass[self.referenced].mean()
        # Loose vertices have no neighbours: hold them where they are, weakly.
        self.anchor = np.where(self.referenced, 0.0, 1.0)
        self.P = P
        self.order = nested_dissection_order(P, np.stack([i, j], axis=1))

    def system(self, stiffness):
        # Each undirected edge appears twice, (i, j) and (j, i): hence the factor 2.
        return 2.0 * stiffness * self.laplacian + sp.diags(self.anchor)

    def rhs(self, X, stiffness):
        """The regulariser's right-hand side at the rotations that best fit X (the local step)."""
        d = X[self.i] - X[self.j]
        outer = (self.w[:, None, None] * d[:, :, None] * self.edge_vectors[:, None, :]).reshape(-1, 9)
        M = np.stack([np.bincount(self.i, weights=outer[:, k], minlength=self.n) for k in range(9)], axis=1)
        # Closest rotations to M = sum w d e^T (so that R e approximates d). igl takes
        # the matrices interleaved by rows and returns their transposes side by side.
        M = M.reshape(-1, 3, 3)
        R = igl.fit_rotations(M.transpose(1, 0, 2).reshape(-1, 3)).reshape(3, self.n, 3).transpose(1, 2, 0)
        Re = np.einsum("kab,kb->ka", R[self.i], self.edge_vectors) * self.w[:, None]
        rhs = np.stack([np.bincount(self.i, weights=Re[:, c], minlength=self.n)
                        - np.bincount(self.j, weights=Re[:, c], minlength=self.n) for c in range(3)], axis=1)
        return stiffness * rhs + self.anchor[:, None] * self.P

    def factor(self, system):
        """SuperLU on the nested-dissection order (SPD: diagonal pivots); returns the solve."""
        o = self.order
        lu = splu(system.tocsr()[o][:, o].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})

        def solve(rhs):
            X = np.empty_like(rhs)
            X[o] = lu.solve(np.asfortranarray(rhs[o]))
            return X

        return solve


def pick_vertex(ray_origin, ray_direction, vertices, faces):
    """The vertex nearest to where the ray first hits the mesh, or None when it misses.

    Returns ``(vertex_index, face_index, hit_point)``; for landmark picking in the viewport.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    origin = np.asarray(ray_origin, dtype=np.float64)
    direction = np.asarray(ray_direction, dtype=np.float64)
    hits = [h for h in igl.ray_mesh_intersect(origin, direction, V, F, False) if 0 <= h[0] < len(F) and h[1] >= 0]
    if not hits:
        return None
    face, t, u, v = min(hits, key=lambda h: h[1])
    corners = F[face]
    point = (1 - u - v) * V[corners[0]] + u * V[corners[1]] + v * V[corners[2]]
    nearest = corners[np.argmin(np.linalg.norm(V[corners] - point, axis=1))]
    return int(nearest), int(face), point
