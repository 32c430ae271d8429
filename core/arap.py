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
unwinding the short way round. What the key poses keep still (a body while
one arm moves) is held in place, and the area the held fit falls short of is
given back along a smooth field that leaves the held parts where they are.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import igl
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu

from .elementwise import chunks, cross_rows
from .errors import EStopError
from .meshcheck import as_faces, as_vertices, bounding_box_diagonal
from .metrics import vertex_areas
from .ordering import nested_dissection_order

# Relative size below which a triangle counts as degenerate (its normal and
# affine map are numerically meaningless), measured against diagonal**2.
_DEGENERATE_AREA = 1e-14
# Stillness: a vertex moving d between the key poses is held in place with weight
# exp(-(d / (STILL_SCALE * diagonal))^2): 0.78 at 0.1 % of the figure's size, 0.02 at 0.4 %.
STILL_SCALE = 0.002
STILL_FLOOR = 1e-3  # relative weight every vertex keeps: with nothing still, the area-weighted centroid
# Held exactly, not solved: vertices stiller than 1 - STILL_EXACT (a move under 3 % of STILL_SCALE)
# with all of their neighbours STILL_DEPTH rings out
STILL_EXACT = 1e-3
STILL_DEPTH = 4
STILL_PIN = 0.5  # how hard a still vertex is held, against the Laplacian's mean diagonal (from 0.2
# to 2 every case of bench_arap's still-parts table stays within 0.03 %)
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
    ``interpolator.many(ts)`` several poses with one batched solve. ``keep_still``: what does not
    move between the key poses stays in place (else each part follows its centroid, the
    baseline the benchmark compares with). ``keep_area``: each in-between's total area is the
    key poses' blend, (1 - t) A0 + t A1, which the least-squares fit alone falls a little short of.
    """

    def __init__(self, source_vertices, target_vertices, faces, keep_still=True, keep_area=True):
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

        # Translation. What stays in place between the key poses (planted feet, a body while
        # only an arm moves) stays in place in the in-betweens: those vertices are pinned in
        # the solve, and each component is shifted so that its vertices, weighted by area and
        # stillness, keep their place on the linear path. Where nothing is still the weights
        # are the areas: the component follows its interpolated centroid. A component without
        # still vertices holds one vertex as a gauge during the solve (the shift afterwards
        # makes the result independent of which). Vertices in no face move linearly.
        referenced = np.zeros(n, dtype=bool)
        referenced[Fw.ravel()] = True
        stillness = np.exp(-(np.linalg.norm(V1[keep] - V0[keep], axis=1) / (STILL_SCALE * diagonal)) ** 2)
        stillness *= keep_still
        # no stiller than its neighbourhood: a lone vertex that happens to be back in its place is no anchor
        ring = (adjacency + adjacency.T + sp.eye(n)).tocsr()
        stillness = np.minimum(stillness, (ring @ stillness) / np.asarray(ring.sum(axis=1)).ravel())
        pinned = np.bincount(component, weights=stillness * referenced, minlength=n_comp) >= 1.0
        gauge = np.full(n_comp, -1)
        candidates = np.flatnonzero(referenced & ~pinned[component])[::-1]
        gauge[component[candidates]] = candidates
        is_known = ~referenced
        is_known[gauge[gauge >= 0]] = True
        # Deep inside a held part the correction dies out within a few rings of its edge (the pin
        # screens it), so vertices that far in are held exactly, not solved: on the bench's figures
        # at 100k vertices the system is a third smaller, on a figure raising one arm a fifth the size.
        deep = referenced & pinned[component] & (stillness > 1.0 - STILL_EXACT)
        for _ in range(STILL_DEPTH):
            deep &= (ring @ ~deep) == 0
        is_known |= deep
        known, unknown = np.flatnonzero(is_known), np.flatnonzero(~is_known)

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

        # Only the unknowns' rows of the right-hand side are solved for, and only the faces that touch
        # an unknown reach them: with the faces sorted by their first vertex, a leading run of them.
        m = self._n_unknown
        self._solved_faces = int(np.searchsorted(Fs.min(axis=1), m)) if len(Fs) else 0
        stillness = stillness[order]
        pin_weight = np.where(pinned[component], stillness, 0.0)
        # The system is built and factored on the second core while the rotations, and then the
        # right-hand sides at the Chebyshev nodes, are found on this one: scipy's sparse products and
        # SuperLU release the GIL.
        with ThreadPoolExecutor(max_workers=1) as pool:
            system = pool.submit(self._poisson_system, Fs, edges, pin_weight)
            factor = pool.submit(lambda: splu(system.result(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                                              options={"SymmetricMode": True}) if m else None)
            # only where a solve reaches: the faces of the exactly held parts do not turn
            solved = Fs[:self._solved_faces]
            principal, stretch = _face_rotations_and_stretches(W0, W1, solved)
            rotation = _consistent_branches(principal, solved)
            angle = np.linalg.norm(rotation, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                self._axis = np.ascontiguousarray(np.where(angle[:, None] > 0, rotation / angle[:, None], 0.0).T)
            self._angle = np.zeros(len(Fs))
            self._angle[:self._solved_faces] = angle
            self._stretch_columns = stretch  # [column d, coordinate, face]
            # Chebyshev nodes for the in-betweens (see many), fixed by the key poses
            self._nodes = _chebyshev_nodes(self._angle, self._area)
            # the right-hand sides at the nodes, one by one while the factor is not done (many does the rest)
            system.result()
            inner = self._nodes[1:-1] if self._nodes is not None else np.zeros(0)
            self._node_rhs = np.empty((m, 3 * len(inner)), order="F")
            self._node_rhs_done = 0
            while self._node_rhs_done < len(inner) and not factor.done():
                self._right_hand_sides(inner, self._node_rhs, [self._node_rhs_done], threads=1)
                self._node_rhs_done += 1
            self._lu = factor.result()

        mass = vertex_areas(W0, Fw) + vertex_areas(W1, Fw)
        comp_mass = np.bincount(component, weights=mass, minlength=n_comp)
        mass = np.where(comp_mass[component] > 0, mass, 1.0)  # all-degenerate parts: plain mean
        self._anchor = mass * (stillness + STILL_FLOOR)  # the shift's weights (see Translation above)
        self._component, self._n_comp = component, n_comp
        self._comp_anchor = np.bincount(component, weights=self._anchor, minlength=n_comp)

        self._Fs = Fs
        self._keep_area = keep_area and m > 0 and len(Fs) > 0
        # for the area step, how far most of the surface turns (a sliver turned further is no part)
        if self._keep_area:
            self._total_area = self._area.sum(), 0.5 * igl.doublearea(W1, Fs).sum()
            by_angle = np.argsort(self._angle)
            self._turned = self._angle[by_angle][np.searchsorted(np.cumsum(self._area[by_angle]), 0.99 * self._total_area[0])]

    def _poisson_system(self, Fs, edges, pin_weight):
        """Builds what the right-hand sides need and returns the system on the unknowns.

        ``pin_weight``: each vertex's stillness where its part is held, else 0."""
        W0, W1, m = self._W0, self._W1, self._n_unknown
        n = len(W0)
        # Area-weighted Poisson system: L = G^T M G is the cotangent Laplacian; its unknowns' rows
        # need only the faces that touch an unknown.
        solved = Fs[:self._solved_faces]
        if len(solved):
            G = igl.grad(W0, solved)
            self._GtM = (G.T @ sp.diags(np.tile(self._area[:len(solved)], 3))).tocsr()[:m]
            L = self._GtM @ G
            # its mean diagonal over all vertices, the sum over faces of |e|^2 / (4 area), sets the scale
            scale = (igl.squared_edge_lengths(W0, Fs).sum(axis=1) / (4.0 * self._area)).sum() / n
        else:
            self._GtM, L, scale = sp.csr_matrix((m, 0)), sp.csr_matrix((m, n)), 1.0
        # L X_lin(t) = (1 - t) L W0 + t L W1: two products now instead of one per step.
        self._L_W0, self._L_W1 = L @ W0, L @ W1
        adjacency = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        adjacency = (adjacency + adjacency.T).tocsr()
        uniform = sp.diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency
        # Still vertices are pinned to their place (the correction to the linear path pulled to
        # zero there), so the solve cannot bend what the key poses keep still. SPD, already in a
        # fill-reducing order: the caller factors it as a Cholesky factorisation in LU form.
        return (L[:, :m] + (_REGULARISATION * scale * uniform + sp.diags(STILL_PIN * scale * pin_weight))[:m, :m]).tocsc()

    def _right_hand_sides(self, ts, rhs, which, threads=2):
        """Fills columns 3 i to 3 i + 2 of ``rhs`` (unknowns, 3 len(ts)), for each i in ``which``, with
        the corrections' right-hand side at ts[i], x y z."""

        def right_hand_side(i):
            full = self._GtM @ self._interpolated_gradients(ts[i])
            full -= (1.0 - ts[i]) * self._L_W0
            full -= ts[i] * self._L_W1
            rhs[:, 3 * i:3 * i + 3] = full

        # numpy's and scipy.sparse's loops release the GIL: two times at once on two cores
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(right_hand_side, which))
        return rhs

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
        # The correction to the linear interpolation is linear in the interpolated gradients,
        # which are smooth in t (rotations by t * angle, stretches linear in t): many in-betweens
        # are solved at a few Chebyshev nodes and interpolated in t (see _chebyshev_nodes for how
        # close that is to solving each).
        # Its right-hand side vanishes at t = 0 and t = 1 (so the endpoints are exact, and the
        # end nodes need no solve).
        nodes = self._nodes
        interpolated = nodes is not None and len(nodes) - 2 < len(ts)
        solve_at = nodes[1:-1] if interpolated else ts
        if interpolated:  # at the nodes: those the constructor did not find while it waited for the factor
            rhs = self._right_hand_sides(solve_at, self._node_rhs, range(self._node_rhs_done, len(solve_at)))
            self._node_rhs_done = len(solve_at)
        else:
            rhs = self._right_hand_sides(solve_at, np.empty((m, 3 * len(solve_at)), order="F"), range(len(solve_at)))
        solution = self._solve(rhs) if m else rhs
        # The corrections at the solved times, known vertices zero: (solved, n, 3)
        corrections = np.zeros((len(solve_at), n, 3))
        corrections[:, :m] = solution.reshape(m, len(solve_at), 3).transpose(1, 0, 2)
        if self._keep_area:
            self._restore_area(solve_at, corrections)
        # Each component is shifted so its anchor vertices (the still ones, weighted) keep their
        # place on the linear path, the correction's anchor-weighted mean made zero. The shift and
        # the mixing in t are linear (the weights sum to one), so both act on the few solved times,
        # and the vertices are put back in the caller's order there too, not once per in-between.
        if self._n_comp == 1:
            corrections -= (np.einsum("n,knc->kc", self._anchor, corrections) / self._comp_anchor[0])[:, None, :]
        else:
            for k in range(len(solve_at)):
                shift = np.stack([np.bincount(self._component, weights=self._anchor * corrections[k, :, c],
                                              minlength=self._n_comp) for c in range(3)], axis=1)
                corrections[k] -= (shift / self._comp_anchor[:, None])[self._component]
        corrections = corrections[:, self._to_internal].reshape(len(solve_at), -1)
        if interpolated:
            # (in-betweens, 3N) in one matrix product: the solved times' corrections mixed in t, plus the linear path
            weights = np.hstack([_lagrange_weights(nodes, ts)[:, 1:-1], (1.0 - ts)[:, None], ts[:, None]])
            basis = np.vstack([corrections, self.source_vertices.reshape(1, -1), self.target_vertices.reshape(1, -1)])
            return (weights @ basis).reshape((len(ts),) + self.source_vertices.shape)
        out = corrections.reshape((len(ts),) + self.source_vertices.shape)
        out += (1.0 - ts)[:, None, None] * self.source_vertices
        out += ts[:, None, None] * self.target_vertices
        return out

    def _solve(self, columns):
        """The factor's back-substitution, half the columns on each core: SuperLU releases the GIL,
        and its solve is bound by reading the factor, which two cores read a little faster."""
        half = columns.shape[1] // 2
        if half == 0:
            return self._lu.solve(columns)
        with ThreadPoolExecutor(max_workers=2) as pool:
            return np.hstack(list(pool.map(self._lu.solve, (columns[:, :half], columns[:, half:]))))

    def _restore_area(self, ts, corrections):
        """Gives the solved poses the key poses' blended total area.

        The least-squares fit of interpolated maps that do not fit together exactly shrinks a
        little, and where still parts are held the moving part takes all of it (the body of a
        figure raising an arm no longer absorbs the shoulder's share). Each pose is moved along
        the smoothest field that grows its area (the area gradient through the solve's own
        factor, so held vertices stay put) by the amount that restores it: a Newton step, then a
        secant step. The fields come from a few poses, more where parts turn far (the field turns
        with them), and the moves are interpolated in t between them (zero at both ends).
        """
        m, n = self._n_unknown, len(self._W0)
        # the moves reach only the faces that touch an unknown; the rest keep their area
        F, held_faces = self._Fs[:self._solved_faces], self._Fs[self._solved_faces:]
        inside = np.flatnonzero((ts > 0.0) & (ts < 1.0))
        if len(inside) == 0:
            return
        count = min(len(inside), max(3, int(np.ceil(self._turned / (0.4 * np.pi)))))  # a field every 72 degrees
        samples = np.unique(inside[np.abs(ts[inside][:, None] - (np.arange(count) + 0.5) / count).argmin(axis=0)])
        gradients = np.empty((m, 3 * len(samples)), order="F")
        areas, shortfalls, poses = np.empty(len(samples)), np.empty(len(samples)), []
        for k, i in enumerate(samples):
            t = ts[i]
            X = (1.0 - t) * self._W0 + t * self._W1 + corrections[i]
            poses.append(X)
            areas[k], gradient = _area_and_gradient(X, F)
            gradients[:, 3 * k:3 * k + 3] = gradient[:m]
            held_area = 0.5 * igl.doublearea(X, held_faces).sum() if len(held_faces) else 0.0
            shortfalls[k] = (1.0 - t) * self._total_area[0] + t * self._total_area[1] - areas[k] - held_area
        fields = self._solve(gradients)
        reach = (gradients * fields).reshape(m, len(samples), 3).sum(axis=(0, 2))  # area gained per unit move
        amounts = np.divide(shortfalls, reach, out=np.zeros_like(reach), where=reach > 0)
        moves = np.zeros((len(samples) + 2, n, 3))  # at t = 0, the samples, t = 1
        moves[1:-1, :m] = (fields * np.repeat(amounts, 3)).reshape(m, len(samples), 3).transpose(1, 0, 2)
        # then one secant step on each amount: the Newton step is exact for small shortfalls only
        for k, X in enumerate(poses):
            gained = 0.5 * igl.doublearea(X + moves[k + 1], F).sum() - areas[k]
            if gained != 0.0:
                moves[k + 1] *= shortfalls[k] / gained
        knots = np.concatenate([[0.0], ts[samples], [1.0]])
        corrections += np.tensordot(_lagrange_weights(knots, ts), moves, axes=1)

    def _interpolated_gradients(self, t):
        """Per-face target gradients of the x, y, z coordinate functions at t, on the faces that touch
        an unknown: (3 * those faces, 3).

        Column d of A(t) = R(t) S(t) is R(t) applied to column d of
        S(t) = (1 - t) I + t S, by Rodrigues' formula on component-major arrays:
        a few dozen flat numpy operations instead of stacks of 3x3 products.
        """
        out = np.empty((3, self._solved_faces, 3))  # [column d, face, coordinate]
        for part in chunks(self._solved_faces):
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


def _area_and_gradient(X, F):
    """The surface's total area and its gradient, (N, 3): at each corner, half the opposite edge
    turned a quarter in the face's plane, summed per vertex (the cotangent form, L X, is infinite
    where a face has collapsed)."""
    P, FT = np.ascontiguousarray(X.T), np.ascontiguousarray(F.T)
    corners = np.empty((3, 3, len(F)))  # [coordinate, corner, face]
    total = 0.0
    for part in chunks(len(F)):
        a, b, c = (P[:, FT[j, part]] for j in range(3))  # component-major corners
        normal = cross_rows(b - a, c - a)
        length = np.sqrt((normal * normal).sum(axis=0))
        total += length.sum()
        unit = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
        corners[:, 0, part] = cross_rows(b - c, unit)
        corners[:, 1, part] = cross_rows(c - a, unit)
        corners[:, 2, part] = cross_rows(a - b, unit)
    vertex = FT.ravel()
    gradient = np.stack([np.bincount(vertex, weights=corners[d].ravel(), minlength=len(X)) for d in range(3)], axis=1)
    return 0.5 * total, 0.5 * gradient


def _chebyshev_nodes(angles, areas, tolerance=3e-6):
    """Chebyshev-Lobatto nodes on [0, 1] enough to interpolate the in-betweens' gradients in t.

    A face's gradient is (a + b t) rotated by t * angle; its n-th derivative is at most about
    (angle + 1)^n, so its interpolation error is below 2 ((angle + 1) / 4)^n / n!. The fit is a
    projection in the area-weighted norm, so what reaches the vertices is that bound's area-weighted
    RMS, not its worst face (a sliver turned by 240 degrees needs no extra solves). On the bench's
    curls (45 to 700 degrees), characters and one-arm poses the in-betweens then agree with solving
    each t to 3e-8 of the size or better, below a float32 shape key's resolution. None when more
    than 40 nodes would be needed (rotations of many turns): then every t is solved.
    """
    if len(angles) == 0:
        angles, areas = np.zeros(1), np.ones(1)
    # the faces binned by angle (upper edges: the bound only grows), each bin by its area
    edges = np.linspace(0.0, float(angles.max()), 257)[1:]
    weight = np.bincount(np.minimum(np.searchsorted(edges, angles), 255), weights=areas, minlength=256)
    weight /= max(weight.sum(), np.finfo(float).tiny)
    log_growth = 2.0 * np.log((edges + 1.0) / 4.0)  # of each bin's squared bound, per node
    log_square = np.full(256, np.log(4.0))
    for n in range(1, 41):
        log_square += log_growth - 2.0 * np.log(n)
        if np.sqrt((weight * np.exp(log_square)).sum()) < tolerance:
            return 0.5 - 0.5 * np.cos(np.pi * np.arange(n + 1) / n)
    return None


def _lagrange_weights(nodes, ts):
    """(len(ts), len(nodes)) weights of the polynomial through the nodes, barycentric form."""
    w = np.array([1.0 / np.prod(x - np.delete(nodes, k)) for k, x in enumerate(nodes)])
    diff = ts[:, None] - nodes[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-15)
    with np.errstate(divide="ignore", invalid="ignore"):  # a t on a node: its row is set below
        terms = w / diff
        weights = terms / terms.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    weights[hit] = exact[hit].astype(np.float64)
    return weights


def _face_rotations_and_stretches(V0, V1, F):
    """Polar decomposition A = R S (det R = +1) of each face's source-to-target map, in closed form.

    A maps the source triangle and its unit normal n onto the target triangle and
    its unit normal m. In orthonormal frames U = [u1 u2 n] and W = [w1 w2 m] of
    the two triangles, A = W blockdiag(B, 1) U^T with B the 2x2 map between the
    triangles' plane coordinates, so the polar decomposition of A is that of B:
    a rotation by atan2(b21 - b12, b11 + b22) (the closest rotation, also for a
    flipped triangle) and the symmetric rest. Returns rotation vectors and the
    stretches S as [column, coordinate, face] arrays.
    """
    count = len(F)
    if count == 0:
        return np.zeros((0, 3)), np.zeros((3, 3, 0))
    R = np.empty((count, 3, 3))
    S = np.empty((3, 3, count))
    for part in chunks(count):
        e1, e2 = _edges(V0, F[part])
        f1, f2 = _edges(V1, F[part])
        n = cross_rows(e1, e2)
        double_area = np.sqrt((n * n).sum(axis=0))
        n = n / double_area
        m = cross_rows(f1, f2)
        length = np.sqrt((m * m).sum(axis=0))
        # A collapsed target triangle has no normal of its own: take the source's,
        # made perpendicular to the segment the target collapsed to.
        collapsed = ~(length > 1e-300)
        m = np.where(collapsed, n, m / np.where(collapsed, 1.0, length))
        if collapsed.any():
            longer = np.where((f1 * f1).sum(axis=0) >= (f2 * f2).sum(axis=0), f1, f2)[:, collapsed]
            seg_length = np.sqrt((longer * longer).sum(axis=0))
            segment = seg_length > 0
            cols = np.flatnonzero(collapsed)[segment]
            direction = longer[:, segment] / seg_length[segment]
            m[:, cols] = _unit_in_plane(direction, [n[:, cols]])
        e1_length = np.sqrt((e1 * e1).sum(axis=0))
        u1 = e1 / e1_length
        u2 = cross_rows(n, u1)
        w1 = _unit_in_plane(m, [f1, f2, u1, u2])
        w2 = cross_rows(m, w1)
        # Plane coordinates: source corners (0,0), (|e1|, 0), (x, y); B maps them onto the target's.
        x, y = (e2 * u1).sum(axis=0), double_area / e1_length
        p1, q1 = (f1 * w1).sum(axis=0), (f1 * w2).sum(axis=0)
        p2, q2 = (f2 * w1).sum(axis=0), (f2 * w2).sum(axis=0)
        b11, b21 = p1 / e1_length, q1 / e1_length
        b12, b22 = (p2 - b11 * x) / y, (q2 - b21 * x) / y
        phi = np.arctan2(b21 - b12, b11 + b22)
        c, s = np.cos(phi), np.sin(phi)
        # S2 = R2^T B, symmetrised (it is symmetric up to rounding).
        s11, s22 = c * b11 + s * b21, c * b22 - s * b12
        s12 = 0.5 * ((c * b12 + s * b22) + (c * b21 - s * b11))
        # R = (R u1) u1^T + (R u2) u2^T + m n^T with R u1 = c w1 + s w2, R u2 = c w2 - s w1.
        r1, r2 = c * w1 + s * w2, c * w2 - s * w1
        R[part] = (r1[:, None, :] * u1[None, :, :] + r2[:, None, :] * u2[None, :, :]
                   + m[:, None, :] * n[None, :, :]).transpose(2, 0, 1)
        for d in range(3):  # column d of S = U blockdiag(S2, 1) U^T
            S[d, :, part] = u1 * (s11 * u1[d] + s12 * u2[d]) + u2 * (s12 * u1[d] + s22 * u2[d]) + n * n[d]
    return rotation_vectors(R), S


def _edges(V, F):
    """Component-major (3, m) edge vectors v1 - v0 and v2 - v0 of the faces."""
    a = V[F[:, 0]].T
    return V[F[:, 1]].T - a, V[F[:, 2]].T - a


def _unit_in_plane(normal, candidates):
    """Per column, the first candidate with a usable part perpendicular to ``normal``, normalised."""
    out = np.zeros_like(normal)
    found = np.zeros(normal.shape[1], dtype=bool)
    for v in candidates:
        v = v - normal * (v * normal).sum(axis=0)
        length = np.sqrt((v * v).sum(axis=0))
        use = ~found & (length > 1e-12 * max(length.max(initial=0.0), 1e-300))
        out[:, use] = v[:, use] / length[use]
        found |= use
    if not found.all():  # nothing usable: any unit vector perpendicular to the normal
        rest = ~found
        helper = np.where(np.abs(normal[0, rest]) < 0.9, [[1.0], [0.0], [0.0]], [[0.0], [1.0], [0.0]])
        v = cross_rows(normal[:, rest], helper)
        out[:, rest] = v / np.sqrt((v * v).sum(axis=0))
    return out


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

    Quality-guided, as in phase unwrapping: the branch is carried along a minimum spanning tree of
    the face graph whose edge weights are the neighbours' relative rotation, so it never passes
    through a noisy region (faces near a half turn, whose axes flip) when a smoother way round
    exists, from each connected part's least-rotated region. Along a tree edge the signed angle
    about the face's axis is its parent's (its axis turned the same way or flipped) plus the
    principal difference of the two: an affine map per edge, so every face's angle is the
    composition of the maps on its path from the seed, found for all faces at once by pointer
    jumping (a dozen numpy steps where walking the tree's layers took thousands).
    """
    r = rotation_vectors.copy()
    m = len(r)
    if m < 2:
        return r
    angle = np.linalg.norm(r, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(angle[:, None] > 1e-12, r / angle[:, None], 0.0)
    # faces across each edge (one per edge where it is non-manifold), each pair once
    across = igl.triangle_triangle_adjacency(faces)[0].ravel()
    face = np.repeat(np.arange(m), 3)
    keep = across > face
    adjacency = sp.coo_matrix((np.ones(keep.sum()), (face[keep], across[keep])), shape=(m, m)).tocsr().tocoo()
    i, j = adjacency.row, adjacency.col
    quaternion = np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axis], axis=1)
    # 1 - |q_i . q_j| grows with the angle of R_i^T R_j; the offset keeps every edge in the graph.
    relative = 1.0 - np.abs(np.einsum("ij,ij->i", quaternion[i], quaternion[j])) + 1e-9
    tree = csgraph.minimum_spanning_tree(sp.coo_matrix((relative, (i, j)), shape=(m, m)).tocsr())
    tree = (tree + tree.T).tocsr()
    n_parts, part = csgraph.connected_components(tree, directed=False)
    # Seed at the least-rotated region, not at one noisy face: smooth the angle once.
    ones = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(m, m)).tocsr()
    smoothed = (ones @ angle + angle) / (np.asarray(ones.sum(axis=1)).ravel() + 1.0)
    seeds = np.empty(n_parts, dtype=np.int64)
    by_angle = np.argsort(smoothed)[::-1]
    seeds[part[by_angle]] = by_angle  # the last write per part is its least-rotated face
    # The tree's parents, from a virtual root (index m) joined to every seed; a seed is its own parent.
    root_row = sp.csr_matrix((np.ones(n_parts), (np.zeros(n_parts, dtype=np.int64), seeds)), shape=(1, m))
    graph = sp.bmat([[tree, sp.csr_matrix((m, 1))], [root_row, sp.csr_matrix((1, 1))]], format="csr")
    _, predecessor = csgraph.breadth_first_order(graph, m, directed=True, return_predecessors=True)
    parent = predecessor[:m].copy()
    parent[seeds] = seeds
    # theta = sign * theta_parent + offset, sign = +-1 as the axes agree, offset in (-pi, pi]; a seed
    # keeps its principal angle (sign 1, offset 0). Pointer jumping composes the maps up to the seeds.
    sign = np.where(np.einsum("ij,ij->i", axis, axis[parent]) < 0, -1.0, 1.0)
    difference = angle - sign * angle[parent]
    offset = difference - 2 * np.pi * np.rint(difference / (2 * np.pi))
    sign[seeds], offset[seeds] = 1.0, 0.0
    ancestor = parent
    while not (parent[ancestor] == ancestor).all():
        offset = offset + sign * offset[ancestor]
        sign = sign * sign[ancestor]
        ancestor = ancestor[ancestor]
    return axis * (sign * angle[ancestor] + offset)[:, None]
