"""Non-rigid registration of one scan onto another (non-rigid ICP with landmarks).

After the paper (section 4.1, Amberg et al. 2007): a global similarity from the
landmarks, then a deformation of the source onto the target driven by closest
points and landmarks, under a regularisation that is lowered step by step.

Beyond the paper, whose stated failure is a limb that rotates a lot (affine
transforms per vertex cannot follow large rotations):
- the deformation lives in a skinning subspace: a few dozen affine handles,
  blended over the surface by biharmonic weights (x = sum_k w_k(p) A_k [p; 1]).
  Affine handles take the stretch near bending joints, which a rigid prior
  fights, while the few degrees of freedom keep vertices from sliding along the
  target, which per-vertex transforms and closest points leave undetermined;
- the regulariser is ARAP with one rotation per vertex (per few vertices on big
  meshes), evaluated in the subspace (Jacobson et al. 2012, "Fast automatic
  skinning transformations"), so every step solves a small dense system, not a
  mesh-sized one, and over-relaxed steps make up for ICP's slow creep;
- before any closest point is trusted the landmarks alone pull the subspace as
  rigidly as possible, so large rotations are taken first;
- far-apart poses (a figure that crouches, lies down, turns its head) put a limb
  nearer to the wrong part of the target than to its own, and closest points then
  map it there. The first correspondences are therefore matched on where a point
  lies relative to the landmarks, measured along the surface (its geodesic
  distances to them barely change as limbs bend), beside its position; the
  geodesic share halves at every stiffness, and closest points alone finish;
- that start still ends in the wrong basin when a pose is far from the source (a
  head turned past 90 degrees, a limb laid along the body): the stiff steps hold
  the rest shape while closest points pull. A second start fits the handles straight
  to the geodesic places (each vertex to the target point placed alike, robustly
  weighted), then runs the soft steps only. Of the two fits the one the final
  projection leaves nearer the target is kept: a part in the wrong basin stays off;
- correspondences go both ways, so parts cannot slide off and leave some of the
  target uncovered: source samples to the closest point on the target surface,
  target samples to the nearest source vertex, both point-to-plane, on a fixed
  number of samples (the cost hardly grows with the mesh) and refreshed every
  few steps (they change slowly).
A final projection puts every vertex that is already close, facing the same way, on the
target surface. Each landmark's region is then checked (its landmark's residual, its area
change, its distance to the target before the projection, how far its vertices ended from
their geodesic places, how far the two starts' fits ended apart there), and the doubtful
ones are named in the warnings, because a fit with a limb on the wrong limb looks registered.
"""

import time
from dataclasses import dataclass, field

import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from .errors import EStopError
from .meshcheck import as_faces, as_vertices, bounding_box_diagonal
from .metrics import surface_area, vertex_areas

# Each data term weighs the whole surface as this much (per vertex: its share of the area).
# Both energies are then squared lengths, so the balance with the stiffness holds at any
# scale and resolution.
SURFACE_WEIGHT = 1e4
# The matches on position and geodesic place search 19 dimensions, where a k-d tree is slow: one
# within 1.5x of the nearest distance serves as well (the same fits to 0.01 %, 13 % less time).
JOINT_EPS = 0.5


@dataclass
class NricpOptions:
    """Settings of ``register_nricp``; the defaults suit scans of one character in two poses."""

    stiffness: tuple = (75.0, 30.0, 12.0, 6.0, 3.0, 1.5, 0.75, 0.375)  # ARAP weight per step
    iterations: int = 5  # local/global ARAP steps per stiffness, at most
    tolerance: float = 2e-4  # a step ends when no sample moves more than this (x target diagonal)
    handles: int = 24  # affine handles of the skinning subspace; more follow detail, fewer slide less
    samples: int = 1000  # correspondences per iteration, each way
    rotation_groups: int = 3000  # ARAP rotations: one per vertex up to this many vertices, else per group of them
    # Landmarks pull hard while the fit is stiff, so a limb far from its place gets there before
    # closest points can map it elsewhere, and are dropped for the fine fit, so a click a little
    # off its point does not dent the surface (measured with clicks up to 2 % of the size off).
    landmark_weight: float = 250.0  # per landmark, in the data term's units (the surface weighs 1e4)
    landmark_until: float = 6.0  # landmarks are dropped below this stiffness
    prewarp_iterations: int = 5  # landmark-only steps before the first closest point
    prewarp_stiffness: float = 0.75
    symmetric_weight: float = 1.0  # target-to-source term; 0 turns it off
    max_normal_angle: float = 90.0  # degrees; correspondences whose normals differ more are ignored
    outlier_distance: float = 0.1  # correspondences farther than this (x target diagonal) are ignored
    refresh_every: int = 3  # correspondences, normals and their weights are updated every this many steps
    relaxation: float = 1.9  # over-relaxed global steps: ICP creeps along the surface, this speeds it up
    project: bool = True
    project_within: float = 0.02  # the final projection moves vertices this close (x target diagonal)
    geodesic_weight: float = 1.0  # share of the landmarks' geodesic distances in the first matches; 0: off
    geodesic_steps: int = 3  # stiffness steps that match on them, the share halving at each
    # The second start (for poses far apart): the handles fitted to the geodesic places, then the
    # steps from this stiffness down, with the landmarks on and this geodesic share; 0: one start only.
    descriptor_start: float = 6.0
    descriptor_share: float = 0.25


@dataclass
class StiffnessStep:
    stiffness: float
    iterations: int
    mean_distance: float  # mean distance of the sampled source vertices to the target's tangent planes
    seconds: float


@dataclass
class NricpResult:
    vertices: np.ndarray  # (N, 3): the source moved onto the target, with the source's connectivity
    distances: np.ndarray  # (N,) distance of each result vertex to the target surface
    target_distances: np.ndarray  # (M,) distance of each target vertex to the result surface
    history: list = field(default_factory=list)  # one StiffnessStep per stiffness
    similarity: tuple = None  # (scale, R, t) of the initial alignment: x -> scale * R @ x + t
    warnings: list = field(default_factory=list)  # things the artist should know (holes, loose vertices...)
    regions: list = field(default_factory=list)  # a RegionCheck per landmark: how the fit went around it
    doubt: np.ndarray = None  # (N,) per vertex, its worst check relative to its threshold: above 1 is doubtful

    @property
    def rmse(self):
        """RMS distance of the result to the target surface."""
        return float(np.sqrt(np.mean(self.distances ** 2)))

    @property
    def hausdorff(self):
        """Two-sided Hausdorff distance between the result and the target."""
        return float(max(self.distances.max(), self.target_distances.max()))


def register_nricp(source_vertices, source_faces, target_vertices, target_faces, landmarks=(), options=None,
                   progress=None, landmark_names=None):
    """Deforms the source mesh onto the target and returns an ``NricpResult``.

    ``landmarks``: ``(source_vertex_index, target_vertex_index)`` pairs. With 3 or
    more the initial alignment is their Procrustes fit; with fewer, centroids,
    principal axes and rigid ICP, which only works for similar-looking poses.
    ``progress(fraction, message)`` is called as the work goes on; when it
    returns False the registration stops with an EStopError. ``landmark_names`` name
    the regions that the warnings of a doubtful fit talk about.
    """
    opts = options or NricpOptions()
    Vs = as_vertices(source_vertices, "source")
    Fs = as_faces(source_faces, len(Vs), "source")
    Vt = as_vertices(target_vertices, "target")
    Ft = as_faces(target_faces, len(Vt), "target")
    pairs = _landmark_pairs(landmarks, len(Vs), len(Vt))
    names = list(landmark_names) if landmark_names is not None else None
    diagonal = bounding_box_diagonal(Vt)
    if diagonal == 0 or bounding_box_diagonal(Vs) == 0:
        raise EStopError("A mesh has no extent (all its vertices coincide): pick real key-pose meshes.")
    target = _Target(Vt, Ft)
    warnings = _mesh_warnings(Fs, target, pairs)

    scale, R, t = _similarity(Vs, Fs, target, pairs, diagonal)
    P = scale * Vs @ R.T + t
    X = P.copy()  # loose vertices (in no face) stay where the similarity puts them
    inner = np.unique(Fs)
    index = np.full(len(P), -1)
    index[inner] = np.arange(len(inner))
    active = pairs[index[pairs[:, 0]] >= 0]
    report = progress or (lambda fraction, message: True)
    if report(0.0, "Registering: handles and their weights") is False:
        raise EStopError("Registration cancelled.")
    space = _SkinningSpace(P[inner], index[Fs], opts)
    landmarks_inner = np.stack([index[active[:, 0]], active[:, 1]], axis=1)
    # each source vertex's geodesic place relative to the landmarks: the fit's first matches and the checks' regions
    places = target_places = None
    if len(landmarks_inner) >= 3:
        places = _geodesic_descriptors(P[inner], index[Fs], landmarks_inner[:, 0])
        target_places = _geodesic_descriptors(Vt, Ft, landmarks_inner[:, 1])
    # The starts end in different basins, and closest points cannot tell the wrong one; what
    # the final projection could not put on the target mostly can (a limb off its place).
    fits = _fit(space, target, landmarks_inner, places, target_places, opts, diagonal, report)
    projections = [_Projection(fitted, index[Fs], target, opts.project_within * diagonal) for fitted, _ in fits]
    kept = int(np.argmin([projection.leftover for projection in projections]))
    (fitted, history), projection = fits[kept], projections[kept]
    X[inner] = fitted
    # where the starts ended apart, one of them at least is wrong, whichever was kept
    apart = np.linalg.norm(fits[0][0] - fits[1][0], axis=1) / diagonal if len(fits) > 1 else None

    regions, doubt = _fit_checks(P[inner], fitted, index[Fs], target, projection.face, projection.closest,
                                 landmarks_inner, places, target_places, [names[i] for i in np.flatnonzero(index[pairs[:, 0]] >= 0)]
                                 if names else None, diagonal, apart)
    warnings += _doubt_warnings(regions)
    vertex_doubt = np.zeros(len(X))
    vertex_doubt[inner] = doubt
    d2 = np.zeros(len(X))
    d2[inner] = projection.d2
    loose = np.setdiff1d(np.arange(len(X)), inner)
    if len(loose):
        d2[loose] = target.tree.squared_distance(Vt, Ft, X[loose])[0]
    if opts.project:
        # Only what is already close, facing the same way, moves onto the target: a vertex
        # far off or on the wrong side would be dragged onto whatever surface is nearest.
        X[inner] = projection.projected
        d2[inner[projection.moves]] = 0.0  # now on the target surface
        target_distances = projection.back
    else:
        target_distances = np.sqrt(igl.point_mesh_squared_distance(Vt, X, Fs)[0])
    return NricpResult(X, np.sqrt(d2), target_distances, history, (scale, R, t), warnings, regions, vertex_doubt)


class _Projection:
    """A fit (vertices ``X`` of faces ``F``) and the final projection of it onto the target: only
    vertices closer than ``within``, facing the same way, move (a vertex far off or on the wrong
    side would be dragged onto whatever surface is nearest)."""

    def __init__(self, X, F, target, within):
        self.d2, self.face, self.closest = target.tree.squared_distance(target.V, target.F, X)
        normals = np.nan_to_num(igl.per_vertex_normals(X, F))
        self.moves = (self.d2 < within ** 2) & (np.einsum("ij,ij->i", normals, target.face_normals[self.face]) > 0)
        self.projected = np.where(self.moves[:, None], self.closest, X)
        self.back = np.sqrt(igl.point_mesh_squared_distance(target.V, self.projected, F)[0])  # target to the fit
        # the distance it leaves between the fit and the target, both ways
        self.leftover = float(np.sqrt(np.where(self.moves, 0.0, self.d2)).mean() + self.back.mean())


class _SkinningSpace:
    """x = M theta: biharmonic-weighted affine handles, with ARAP energy terms reduced to it.

    ``theta`` is (4K, 3): the K handles' 3x4 affine maps stacked by rows (x, y, z part of
    the linear map, then the translation), so identity handles give the rest shape back.
    """

    def __init__(self, P, F, opts):
        n = len(P)
        self.F, self.n = F, n
        L = igl.cotmatrix(P, F).tocoo()
        off = L.row != L.col
        i, j = L.row[off], L.col[off]
        # Clamped cotangent weights: obtuse or degenerate triangles would give negative or infinite ones.
        w = np.nan_to_num(L.data[off], nan=0.0, posinf=0.0, neginf=0.0)
        w = np.maximum(w, 1e-3 * max(np.abs(w).mean(), 1e-12))
        W = sp.csr_matrix((w, (i, j)), shape=(n, n))
        laplacian = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        self.area = _area_shares(P, F)

        handles = _handles(P, laplacian, opts.handles)
        weights = _biharmonic_weights(laplacian, self.area, handles)
        self.M = np.concatenate([weights * P[:, [0]], weights * P[:, [1]], weights * P[:, [2]], weights], axis=1)
        k = len(handles)
        self.identity = np.zeros((4 * k, 3))
        for axis in range(3):
            self.identity[axis * k:(axis + 1) * k, axis] = 1.0
        # The ARAP energy sum_ij w_ij |(x_i - x_j) - R_g(i) (p_i - p_j)|^2 is
        # theta' (M' 2L M) theta - 2 theta' G R + const, with the rotations R stacked by rows,
        # and each group's covariance is linear in theta too: S = theta' G. Both are precomputed.
        self.quadratic = self.M.T @ (2.0 * (laplacian @ self.M))
        group = _rotation_groups(P, opts.rotation_groups)
        self.groups = int(group.max()) + 1
        # Row b * groups + g of G': sum over the edges (i, j) leaving group g of w_ij e_ij[b] (M_i - M_j).
        edges = P[i] - P[j]
        rows = (np.arange(3)[:, None] * self.groups + group[i][None, :]).ravel()
        weighted = (w[None, :] * edges.T).ravel()
        stack = sp.csr_matrix((np.r_[weighted, -weighted], (np.r_[rows, rows], np.r_[np.tile(i, 3), np.tile(j, 3)])),
                              shape=(3 * self.groups, n))
        self.G = np.ascontiguousarray((stack @ self.M).T, dtype=np.float32)  # read twice per iteration

    def rotation_term(self, theta):
        """The local step: the best rotations for theta, as the linear term they give."""
        # S[a, b, g] = sum over group g's edges of w (x_i - x_j)_a e_b
        S = (theta.T.astype(np.float32) @ self.G).reshape(3, 3, self.groups)
        # igl takes the covariances interleaved by rows (row a * groups + g holds S[a, :, g]) and returns
        # the rotations' transposes side by side: R[a, b] of group g at [b, 3 g + a], which reshaped
        # is row b * groups + g, column a, as G needs.
        R = igl.fit_rotations(S.transpose(0, 2, 1).reshape(-1, 3), True)
        return (self.G @ R.reshape(-1, 3).astype(np.float32)).astype(np.float64)


def _area_shares(V, F):
    """Each vertex's share of the surface area (equal shares on a surface of no area)."""
    area = vertex_areas(V, F)
    return area / area.sum() if area.sum() > 0 else np.full(len(V), 1.0 / len(V))


def _handles(P, laplacian, count):
    """Farthest-point handles, starting with one on every connected piece (so every weight is determined)."""
    _, piece = connected_components(laplacian, directed=False)
    chosen = list(np.unique(piece, return_index=True)[1])
    distance = np.min([np.linalg.norm(P - P[c], axis=1) for c in chosen], axis=0)
    while len(chosen) < count and distance.max() > 0:
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(P - P[chosen[-1]], axis=1))
    return np.array(chosen)


def _biharmonic_weights(laplacian, area, handles):
    """Biharmonic interpolation of the identity at the handles: smooth weights that sum to 1."""
    n, k = laplacian.shape[0], len(handles)
    mass = np.maximum(area, 1e-8 * area.max())
    Q = (laplacian.T @ sp.diags(1.0 / mass) @ laplacian).tocsc()
    return igl.min_quad_with_fixed(Q, np.zeros((n, k)), handles.astype(np.int64), np.eye(k),
                                   sp.csc_matrix((0, n)), np.zeros((0, k)), True)


def _rotation_groups(P, count):
    """One group per vertex on meshes up to ``count`` vertices, else voxel cells of about that number."""
    if len(P) <= count:
        return np.arange(len(P))
    extent = P.max(axis=0) - P.min(axis=0)
    cell = (np.prod(np.maximum(extent, 1e-12)) / count) ** (1 / 3)
    for _ in range(20):  # surfaces fill few of a box's cells: shrink until there are enough
        cells = np.floor((P - P.min(axis=0)) / cell).astype(np.int64)
        key = (cells[:, 0] * (cells[:, 1].max() + 1) + cells[:, 1]) * (cells[:, 2].max() + 1) + cells[:, 2]
        _, group = np.unique(key, return_inverse=True)
        if group.max() + 1 >= 0.5 * count:
            break
        cell *= 0.7
    return group.ravel()


def _fit(space, target, landmarks, places, target_places, opts, diagonal, report):
    """The non-rigid ICP proper, in the skinning subspace: for each stiffness, alternate
    correspondences with the local (rotations) and global (handles) ARAP steps.

    Returns a ``(vertices, history)`` fit per start (see below)."""
    M, n = space.M, space.n
    Vt = target.V
    geodesic = places is not None and opts.geodesic_weight > 0 and opts.geodesic_steps > 0
    if geodesic:
        # Position and geodesic place in one search space, each in units of its mesh's size.
        # On their principal axes: the distances to the landmarks are strongly correlated, and a
        # k-d tree splits along the axes, so it searches the rotated ones faster (about 1.4x on the
        # lion). A rotation keeps every distance, so the matches are the same.
        spread = target_places - target_places.mean(axis=0)
        axes = np.linalg.eigh(spread.T @ spread)[1]
        Gs, Gt = places @ axes, target_places @ axes
        size = np.sqrt(surface_area(Vt, target.F))
    samples = np.arange(0, n, max(1, n // opts.samples))
    Ms = M[samples]
    sample_weight = SURFACE_WEIGHT * space.area[samples] * (n / len(samples))
    t_samples = np.arange(0, len(Vt), max(1, len(Vt) // opts.samples))
    target_weight = (SURFACE_WEIGHT * opts.symmetric_weight * target.area[t_samples]
                     * (len(Vt) / len(t_samples)))
    target_points = Vt[t_samples]
    cos_limit = np.cos(np.radians(opts.max_normal_angle))
    too_far = (opts.outlier_distance * diagonal) ** 2
    # The landmarks' pull: the same quadratic and linear terms in every solve that has them.
    Ml = M[landmarks[:, 0]]
    pinned = (opts.landmark_weight * Ml.T @ Ml, opts.landmark_weight * Ml.T @ Vt[landmarks[:, 1]])
    theta = space.identity.copy()

    def landmark_terms(H, g):
        H += pinned[0]
        g += pinned[1]

    if len(landmarks):
        for _ in range(opts.prewarp_iterations):
            H = opts.prewarp_stiffness * space.quadratic
            g = opts.prewarp_stiffness * space.rotation_term(theta)
            landmark_terms(H, g)
            theta = _solve(H, g, theta)

    def icp(theta, schedule, progress):
        """The stiffness steps of ``schedule``: (stiffness, geodesic share, landmarks on) each."""
        history = []
        for step, (stiffness, share, pull) in enumerate(schedule):
            if report(progress(step), f"Registering: stiffness {stiffness:g}") is False:
                raise EStopError("Registration cancelled.")
            start = time.perf_counter()
            if share:
                target_joint = cKDTree(np.concatenate([Vt / size, share * Gt], axis=1))  # the same all step
            for iteration in range(1, opts.iterations + 1):
                if (iteration - 1) % opts.refresh_every == 0:
                    # Correspondences, normals and weights change slowly: between refreshes only the
                    # points move along the planes, so the data term's matrix is kept.
                    X = M @ theta
                    normals = igl.per_vertex_normals(X, space.F)
                    if share:
                        # Source samples to the target vertex nearest in position and geodesic place.
                        j = target_joint.query(np.concatenate([X[samples] / size, share * Gs[samples]], axis=1),
                                               eps=JOINT_EPS)[1]
                        closest, n_t = Vt[j], target.vertex_normals[j]
                        ok = ~target.boundary_vertex[j]
                    else:
                        # Source samples to the target: the closest point on its surface, and that face's plane.
                        d2, face, closest = target.tree.squared_distance(Vt, target.F, X[samples])
                        n_t = target.face_normals[face]
                        ok = (d2 < too_far) & ~target.boundary_face[face] \
                            & (np.einsum("ij,ij->i", normals[samples], n_t) > cos_limit)
                    weighted_s = (Ms * (ok * sample_weight)[:, None]).T
                    data = weighted_s @ Ms
                    # Target samples to the source's tangent plane at the nearest source vertex.
                    if opts.symmetric_weight > 0:
                        if share:
                            joint = cKDTree(np.concatenate([X / size, share * Gs], axis=1))
                            nearest = joint.query(np.concatenate([target_points / size, share * Gt[t_samples]], axis=1),
                                                  eps=JOINT_EPS)[1]
                        else:
                            nearest = cKDTree(X, balanced_tree=False, compact_nodes=False).query(target_points)[1]
                        Mn, n_s = M[nearest], normals[nearest]
                        ok_back = (np.einsum("ij,ij->i", n_s, target.vertex_normals[t_samples]) > cos_limit) \
                            & (((X[nearest] - target_points) ** 2).sum(axis=1) < too_far)
                        weighted_n = (Mn * (ok_back * target_weight)[:, None]).T
                        data = data + weighted_n @ Mn
                H = stiffness * space.quadratic + data
                g = stiffness * space.rotation_term(theta)
                Xs = Ms @ theta
                offset = np.einsum("ij,ij->i", n_t, Xs - closest)
                g += weighted_s @ (Xs - n_t * offset[:, None])
                mean_distance = float(np.abs(offset[ok]).mean()) if ok.any() else float("nan")
                if opts.symmetric_weight > 0:
                    Xn = Mn @ theta
                    g += weighted_n @ (Xn - n_s * np.einsum("ij,ij->i", n_s, Xn - target_points)[:, None])
                if pull:
                    landmark_terms(H, g)
                theta_new = _solve(H, g, theta)
                moved = np.abs(Ms @ (theta_new - theta)).max()
                theta = theta + opts.relaxation * (theta_new - theta)
                if moved < opts.tolerance * diagonal:
                    break
            history.append(StiffnessStep(stiffness, iteration, mean_distance, time.perf_counter() - start))
        return theta, history

    # Two starts, one fit each: the landmarks alone, then stiff steps matched on position and
    # geodesic place (the paper's way, made for poses not far apart); and, for poses far apart,
    # the handles fitted straight to the vertices' geodesic places, then the soft steps.
    stiff = [(k, opts.geodesic_weight * 0.5 ** step if geodesic and step < opts.geodesic_steps else 0.0,
              bool(len(landmarks)) and k >= opts.landmark_until) for step, k in enumerate(opts.stiffness)]
    soft = [k for k in opts.stiffness if k <= opts.descriptor_start] if geodesic else []
    starts = [(theta, stiff)]
    if soft:
        starts.append((None, [(k, opts.descriptor_share * 0.5 ** step if step < opts.geodesic_steps else 0.0, True)
                              for step, k in enumerate(soft)]))
    total = sum(len(schedule) for _, schedule in starts) + 1
    fits, done = [], 0
    for start_theta, schedule in starts:
        if start_theta is None:
            start_theta = _descriptor_fit(space, target, pinned, Gs, Gt, samples, t_samples)
        fitted, history = icp(start_theta, schedule, lambda step: (done + step) / total)
        done += len(schedule)
        fits.append((M @ fitted, history))
    return fits


def _solve(H, g, theta):
    # A small pull towards the current handles keeps the system definite when little data is left.
    ridge = 1e-9 * np.trace(H) / len(H) + 1e-12
    return np.linalg.solve(H + ridge * np.eye(len(H)), g + ridge * theta)


def _descriptor_fit(space, target, pinned, Gs, Gt, samples, t_samples, stiffnesses=(10.0, 3.0, 1.0), iterations=10):
    """Handles fitted, as rigidly as possible, to where the vertices' geodesic places say they go.

    Each source sample goes to the target vertex with the nearest place and each target sample
    to the source vertex's, weighted by area. Places err where a pose stretches the surface or a
    limb touches the body, so matches far off the fit count less (Cauchy weights, re-fitted
    every few steps), and the stiffness is lowered as the fit settles. ``pinned``: the
    landmarks' quadratic and linear terms.
    """
    M, Vt = space.M, target.V
    Ms = M[samples]
    there = Vt[cKDTree(Gt).query(Gs[samples])[1]]
    back = M[cKDTree(Gs).query(Gt[t_samples])[1]]
    points = Vt[t_samples]
    area_s = SURFACE_WEIGHT * space.area[samples] * (len(M) / len(samples))
    area_t = SURFACE_WEIGHT * target.area[t_samples] * (len(Vt) / len(t_samples))
    w_s, w_t = area_s, area_t
    theta = space.identity.copy()
    for k, stiffness in enumerate(stiffnesses):
        for iteration in range(iterations):
            # the weights change every few steps after the first stiffness, and the data terms with them
            if iteration % 3 == 0 and (k > 0 or iteration == 0):
                if k > 0:
                    r_s = np.linalg.norm(Ms @ theta - there, axis=1)
                    r_t = np.linalg.norm(back @ theta - points, axis=1)
                    scale = max(np.median(np.r_[r_s, r_t]), 1e-12)
                    w_s, w_t = area_s / (1 + (r_s / scale) ** 2), area_t / (1 + (r_t / scale) ** 2)
                data_H = Ms.T @ (Ms * w_s[:, None]) + back.T @ (back * w_t[:, None]) + pinned[0]
                data_g = Ms.T @ (there * w_s[:, None]) + back.T @ (points * w_t[:, None]) + pinned[1]
            theta = _solve(stiffness * space.quadratic + data_H, stiffness * space.rotation_term(theta) + data_g, theta)
    return theta


# A region (the vertices nearest a landmark along the surface) is doubtful when, before
# the final projection hides it, its landmark ended this far from its target point, its
# triangles changed area this much on average (|log| of the ratio: 0.5 is 1.65x), or it
# stayed this far from the target surface. Sizes are fractions of the target's diagonal.
# A landmark is the one point whose place is known: ending 2 % off it is an error of 2 %.
DOUBT_RESIDUAL = 0.02
DOUBT_STRETCH = 0.5
DOUBT_DISTANCE = 0.005
# ... or its vertices ended this far (|log| of the ratio: 0.4 is 1.5x) from their distances to the
# landmarks nearest them. Between poses of one figure they keep those within about 1.2x (a limb's
# surface stretches at its joints); a region that slid towards another part does not.
DOUBT_PLACE = 0.4
# ... or the two starts' fits ended this far apart there: one of them, at least, is half of it off.
DOUBT_UNSETTLED = 0.02
PLACE_LANDMARKS = 3


@dataclass
class RegionCheck:
    """The fit around one landmark, as measured without the truth (see DOUBT_*)."""

    landmark: int  # index into the landmark pairs
    name: str  # what the artist called it, or "landmark k"
    vertices: int
    residual: float  # landmark to its target point, x diagonal
    stretch: float  # mean |log area ratio| of its triangles against the source
    distance: float  # mean distance to the target before the projection, x diagonal
    folded: float  # share of its triangles facing against the target surface
    place: float  # mean |log ratio| of its vertices' distances to their nearest landmarks, target against source
    unsettled: float  # mean distance between this fit and the other start's, x diagonal

    @property
    def doubtful(self):
        return self.severity > 1

    @property
    def severity(self):
        return max(self.residual / DOUBT_RESIDUAL, self.stretch / DOUBT_STRETCH, self.distance / DOUBT_DISTANCE,
                   self.place / DOUBT_PLACE, self.unsettled / DOUBT_UNSETTLED)


def _fit_checks(P, X, F, target, face, closest, pairs, places, target_places, names, diagonal, apart=None):
    """Per region and per vertex, what says a fit failed: measured before the final projection.
    ``apart``: per vertex, how far the two starts' fits ended apart (x diagonal), or None.

    Returns ``(regions, doubt)``: a RegionCheck per landmark (none without 3 landmarks)
    and per vertex its worst measure relative to its threshold (1: at the threshold).
    """
    stretch = np.abs(np.log(np.clip(_ratio(igl.doublearea(X, F), igl.doublearea(P, F)), 1e-6, 1e6)))
    facing = np.einsum("ij,ij->i", np.nan_to_num(igl.per_face_normals(X, F, np.array([0.0, 0.0, 1.0]))),
                       target.face_normals[face[F[:, 0]]])
    distance = np.sqrt(((X - closest) ** 2).sum(axis=1)) / diagonal
    vertex_stretch = np.zeros(len(X))
    np.maximum.at(vertex_stretch, F.ravel(), np.repeat(stretch, 3))
    doubt = np.maximum(vertex_stretch / DOUBT_STRETCH, distance / DOUBT_DISTANCE)
    if places is None:
        return [], doubt
    region = np.argmin(places, axis=1)
    face_region = region[F[:, 0]]
    residual = np.linalg.norm(X[pairs[:, 0]] - target.V[pairs[:, 1]], axis=1) / diagonal
    # Where each vertex ended, relative to the landmarks nearest it on the source: its distances
    # to them along the target's surface against the source's (the places are logs of them).
    nearest = np.argsort(places, axis=1)[:, :PLACE_LANDMARKS]
    ended = target_places[cKDTree(target.V).query(X)[1]]
    place = np.abs(np.take_along_axis(ended, nearest, 1) - np.take_along_axis(places, nearest, 1)).max(axis=1)
    members = np.maximum(np.bincount(region, minlength=len(pairs)), 1)
    region_place = np.bincount(region, place, len(pairs)) / members
    region_apart = np.zeros(len(pairs)) if apart is None else np.bincount(region, apart, len(pairs)) / members
    checks = []
    for k in range(len(pairs)):
        mine, faces = region == k, face_region == k
        if not mine.any():
            continue
        name = names[k] if names is not None and k < len(names) and names[k] else f"landmark {k + 1}"
        checks.append(RegionCheck(k, name, int(mine.sum()), float(residual[k]),
                                  float(stretch[faces].mean()) if faces.any() else 0.0,
                                  float(distance[mine].mean()), float((facing[faces] < 0).mean()) if faces.any() else 0.0,
                                  float(region_place[k]), float(region_apart[k])))
    doubt = np.maximum.reduce([doubt, residual[region] / DOUBT_RESIDUAL, region_place[region] / DOUBT_PLACE])
    # the map shows where the fits ended apart vertex by vertex; the region's mean names it
    return checks, doubt if apart is None else np.maximum(doubt, apart / DOUBT_UNSETTLED)


def _ratio(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / np.where(b > 0, b, 1.0), 1.0)


def _doubt_warnings(checks):
    """Sentences naming the doubtful regions, worst first, and what to do about each."""
    doubtful = sorted((c for c in checks if c.doubtful), key=lambda c: -c.severity)
    out = []
    for c in doubtful[:3]:
        why = []
        if c.residual > DOUBT_RESIDUAL:
            why.append(f"the landmark ended {100 * c.residual:.1f} % of the size from its point on the target")
        if c.stretch > DOUBT_STRETCH:
            why.append(f"its surface is stretched or squashed {np.exp(c.stretch):.1f}x on average")
        if c.distance > DOUBT_DISTANCE:
            why.append(f"it stayed {100 * c.distance:.1f} % of the size off the target")
        if c.place > DOUBT_PLACE:
            why.append(f"it ended {np.exp(c.place):.1f}x nearer to or farther from the landmarks around it "
                       "than on the source (it may have slid onto another part)")
        if c.unsettled > DOUBT_UNSETTLED:
            why.append(f"two fits from different starts ended {100 * c.unsettled:.1f} % of the size apart there "
                       "(it could lie either way)")
        out.append(f"The registration looks wrong around {c.name}: " + "; ".join(why) +
                   f". Check that {c.name} marks the same place on both meshes, or add a landmark near it.")
    if len(doubtful) > 3:
        out.append(f"{len(doubtful) - 3} more region(s) look wrong: see the heat map (red is doubtful).")
    return out


def _geodesic_descriptors(V, F, marks):
    """Each vertex's place relative to the landmarks: log of its distances to them along the edges.

    In units of the mesh's size, so a scan's scale does not count; the log makes a
    distance's error count relative to the distance, so the landmarks near a vertex
    place it. Unreachable landmarks (another piece of the mesh) count as far.
    """
    edges = _undirected_edges(F, len(V))[0]
    edges = edges[edges[:, 0] != edges[:, 1]]  # index-degenerate faces (igl.edges misreads them)
    length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    length = np.maximum(length, 1e-12 * length.max(initial=1.0))  # welded copies stay joined
    graph = sp.coo_matrix((length, (edges[:, 0], edges[:, 1])), shape=(len(V), len(V))).tocsr()
    D = dijkstra(graph, directed=False, indices=np.asarray(marks)).T
    reached = np.isfinite(D)
    D = np.where(reached, D, 2.0 * D[reached].max(initial=1.0))
    return np.log(D / max(np.sqrt(surface_area(V, F)), 1e-300) + 0.01)


def _landmark_pairs(landmarks, n_source, n_target):
    pairs = np.asarray(list(landmarks), dtype=np.int64).reshape(-1, 2)
    bad = (pairs[:, 0] < 0) | (pairs[:, 0] >= n_source) | (pairs[:, 1] < 0) | (pairs[:, 1] >= n_target)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise EStopError(
            f"Landmark {i + 1} ({pairs[i, 0]} -> {pairs[i, 1]}) is out of range: the source has "
            f"{n_source:,} vertices and the target {n_target:,}. Pick the landmarks again."
        )
    for side, name in ((0, "source"), (1, "target")):
        values, counts = np.unique(pairs[:, side], return_counts=True)
        if (counts > 1).any():
            vertex = values[counts > 1][0]
            numbers = np.flatnonzero(pairs[:, side] == vertex) + 1
            raise EStopError(f"Landmarks {', '.join(map(str, numbers))} {'both' if len(numbers) == 2 else 'all'} use "
                             f"{name} vertex {vertex}: each pair "
                             "needs its own vertices. Remove the repeats or pick them again.")
    return pairs


def _mesh_warnings(Fs, target, pairs):
    warnings = []
    boundary = target.boundary_edges
    if boundary:
        warnings.append(f"The target has holes ({boundary:,} boundary edges): nothing is pulled into them.")
    if target.non_manifold_edges:
        warnings.append("The target has non-manifold edges: clean it for a better fit.")
    loose = np.setdiff1d(pairs[:, 0], Fs.ravel())
    if len(loose):
        warnings.append(f"{len(loose)} landmark(s) sit on loose source vertices (in no face) and are ignored.")
    return warnings


class _Target:
    """The fixed target surface: its search trees, normals and areas, built once."""

    def __init__(self, V, F):
        self.V, self.F = V, F
        self.tree = igl.AABB()
        self.tree.init(V, F)
        self.face_normals = np.nan_to_num(igl.per_face_normals(V, F, np.array([0.0, 0.0, 1.0])))
        self.vertex_normals = np.nan_to_num(igl.per_vertex_normals(V, F))
        self.area = _area_shares(V, F)
        # Each undirected edge with the number of faces on it: 1 on a hole's rim, 3 or more where non-manifold.
        _, first, count = _undirected_edges(F, len(V))
        self.boundary_edges = int((count == 1).sum())
        self.non_manifold_edges = int((count > 2).sum())
        # nothing is pulled onto the rim of a hole: faces with a boundary edge get no correspondences
        self.boundary_face = np.zeros(len(F), dtype=bool)
        self.boundary_face[first[count == 1] // 3] = True
        self.boundary_vertex = np.zeros(len(V), dtype=bool)
        self.boundary_vertex[F[self.boundary_face].ravel()] = True


def _similarity(Vs, Fs, target, pairs, diagonal):
    """x -> s R x + t: Procrustes on 3+ landmarks, else centroids, principal axes and rigid ICP.

    The scale is the surfaces' area ratio, not the landmarks' best fit: landmarks of
    poses far apart are not related by a similarity, and their fit shrinks the source
    (to 0.42 of the right scale on a lion lying down). Where holes could hide more
    than 2 % of either surface, the area ratio is off by them, and the landmarks' fit
    gives the scale as before.
    """
    if len(pairs) >= 3:
        A, B = Vs[pairs[:, 0]], target.V[pairs[:, 1]]
        spread = min(bounding_box_diagonal(A) / bounding_box_diagonal(Vs), bounding_box_diagonal(B) / diagonal)
        if not spread > 1e-6:  # distinct vertices at one place (welded copies): no pose to fit
            raise EStopError("The landmarks sit at one point on a mesh (different vertices in the same place): "
                             "spread them over the body.")
        source_area, target_area = surface_area(Vs, Fs), surface_area(target.V, target.F)
        s = np.sqrt(target_area / source_area) if source_area > 0 and target_area > 0 else np.nan
        if not np.isfinite(s) or max(_hole_share(Vs, Fs, source_area), _hole_share(target.V, target.F, target_area)) > 0.02:
            s = igl.procrustes(A, B, True, False)[0]
        _, R, t = igl.procrustes(s * A, B, False, False)
        if not (np.isfinite(s) and s > 0 and np.isfinite(R).all() and np.isfinite(t).all()):
            raise EStopError(f"The landmarks give no valid alignment (scale {s:.3g}): check that each pair "
                             "marks the same place on both meshes.")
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


def _hole_share(V, F, area):
    """At most how much of the surface its holes could hide: a disc with all their rims' length."""
    edges, _, count = _undirected_edges(F, len(V))
    rim = np.linalg.norm(V[edges[count == 1, 0]] - V[edges[count == 1, 1]], axis=1).sum()
    return rim ** 2 / (4 * np.pi * area) if area > 0 else np.inf


def _undirected_edges(F, n):
    """Each undirected edge once, (E, 2) sorted; the first of its half-edges (face = that // 3);
    and how many faces share it (1 on a hole's rim, 3 or more where non-manifold)."""
    halves = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, first, count = np.unique(halves[:, 0] * n + halves[:, 1], return_index=True, return_counts=True)
    return halves[first], first, count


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
