"""The photo texture's layout: every triangle in its own half cell, with a gutter (no photos needed;
the baked colours are measured against the rendered figure in tests/blender/test_reconstruction.py)."""

import numpy as np
import pytest

from core.errors import EStopError
from core.texture import MAX_FACES, bake_texture, texture_layout


def test_each_triangle_has_its_own_part_of_the_texture_with_a_gutter():
    faces, cell = 1001, 24
    per_side, column, row, upper, corners = texture_layout(faces, cell)
    assert per_side == 23 and per_side ** 2 * 2 >= faces
    uv = (np.stack([column, row], axis=1)[:, None, :] + corners) / per_side
    assert uv.min() > 0 and uv.max() < 1
    cells = column * per_side + row
    assert np.bincount(cells).max() == 2 and len(set(zip(cells, upper))) == faces  # two halves per cell, no overlap
    # in texels: the legs keep 1.5 texels from the cell's border, the hypotenuse from the other half
    local = corners * cell
    lower, higher = local[~upper], local[upper]
    assert np.allclose(lower.min(axis=1), 1.5) and np.allclose(higher.max(axis=1), cell - 1.5)
    assert np.allclose((lower.sum(axis=2).max(axis=1) - cell) / np.sqrt(2), -1.5)
    assert np.allclose((higher.sum(axis=2).min(axis=1) - cell) / np.sqrt(2), 1.5)


def test_meshes_that_cannot_be_textured_say_what_to_do():
    with pytest.raises(EStopError, match="no faces"):
        bake_texture(np.zeros((3, 3)), np.zeros((0, 3), int), [], [])
    with pytest.raises(EStopError, match="clean the mesh first"):
        bake_texture(np.zeros((3, 3)), np.zeros((MAX_FACES + 1, 3), int), [], [])
