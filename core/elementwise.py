"""Helpers for elementwise numpy work on large per-face arrays."""

import numpy as np


def chunks(n, size=8192):
    """Slices of ``range(n)``. Elementwise work on blocks this small stays in the
    CPU cache and reuses freed memory: several times faster than on whole arrays."""
    return [slice(start, min(start + size, n)) for start in range(0, n, size)]


def cross_rows(a, b):
    """Cross products of component-major ``(3, n)`` arrays."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
