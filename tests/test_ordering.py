import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from core.ordering import nested_dissection_order


def sphere(levels):
    V, F = igl.icosahedron()
    for _ in range(levels):
        V, F = igl.loop(V, F)
    return V / np.linalg.norm(V, axis=1)[:, None], F


def test_is_a_permutation_and_cuts_fill_on_a_character_like_mesh():
    V, F = sphere(5)
    n = len(V)
    order = nested_dissection_order(V, igl.edges(F), leaf_size=32)
    assert np.array_equal(np.sort(order), np.arange(n))
    L = (-igl.cotmatrix(V, F) + 1e-8 * sp.eye(n)).tocsc()
    options = dict(diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    natural = splu(L, permc_spec="NATURAL", **options).L.nnz
    dissected = splu(L[order][:, order].tocsc(), permc_spec="NATURAL", **options).L.nnz
    colamd = splu(L, permc_spec="COLAMD", **options).L.nnz
    assert dissected < 0.5 * natural and dissected < 0.75 * colamd


def test_degenerate_inputs():
    assert len(nested_dissection_order(np.zeros((0, 3)), np.zeros((0, 2), dtype=int))) == 0
    # all points equal and no edges: still a permutation
    order = nested_dissection_order(np.zeros((500, 3)), np.zeros((0, 2), dtype=int), leaf_size=8)
    assert np.array_equal(np.sort(order), np.arange(500))
