"""Fill-reducing ordering for the sparse Cholesky-like factorisations of mesh Laplacians."""

import numpy as np


def nested_dissection_order(vertices, edges, leaf_size=64, max_depth=30):
    """A permutation of the vertices by geometric nested dissection.

    Each part is split at its mean along its axis of largest spread; the
    vertices of one side that touch the other form the separator, which is
    numbered after both halves. All parts of one level are split at once with
    bincounts, so this costs a few passes over the vertices per level. On
    character-like meshes it gives markedly less fill than the minimum-degree
    orderings in SuperLU and Eigen (see scripts/bench_arap.py).
    """
    X = np.asarray(vertices, dtype=np.float64)
    n = len(X)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    coordinates = np.ascontiguousarray(X.T)  # (3, n): each coordinate's bincounts read one contiguous row
    u, v = np.asarray(edges, dtype=np.int64).T if len(edges) else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    part = np.zeros(n, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    key = np.zeros(n, dtype=np.int64)  # base-3 path: 0 left half, 1 right half, 2 separator
    digits = np.zeros(n, dtype=np.int64)
    separator = np.zeros(n, dtype=bool)
    for _ in range(max_depth):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        p = part[idx]
        k = int(p.max()) + 1
        count = np.bincount(p, minlength=k)
        big = count[p] > leaf_size
        active[idx[~big]] = False
        idx, p = idx[big], p[big]
        if len(idx) == 0:
            break
        P = coordinates[:, idx]
        mean = np.stack([np.bincount(p, P[a], k) for a in range(3)]) / np.maximum(count, 1)
        spread = np.stack([np.bincount(p, (P[a] - mean[a, p]) ** 2, k) for a in range(3)])
        axis = np.argmax(spread, axis=0)[p]
        side = (P[axis, np.arange(len(idx))] > mean[axis, p]).astype(np.int64)
        child = np.full(n, -1, dtype=np.int32)
        child[idx] = 2 * p + side
        cu, cv = child[u], child[v]
        # the two halves of one part differ in the last bit only (and -1, not split, pairs with no part)
        crossing = np.flatnonzero((cu ^ cv) == 1)
        on_sep = np.zeros(n, dtype=bool)
        on_sep[np.where((cu[crossing] & 1) == 0, u[crossing], v[crossing])] = True
        cut = on_sep[idx]
        key[idx] = 3 * key[idx] + np.where(cut, 2, side)
        digits[idx] += 1
        separator[idx[cut]] = True
        active[idx[cut]] = False
        rest = idx[~cut]
        used = np.zeros(2 * k, dtype=bool)
        used[child[rest]] = True
        part[rest] = (np.cumsum(used) - 1)[child[rest]]  # compact part numbers
    # Pad every path to one length: separators with 2s (after their halves), leaves with 0s.
    pad = 3 ** (digits.max() - digits)
    return np.argsort(key * pad + np.where(separator, pad - 1, 0), kind="stable")
