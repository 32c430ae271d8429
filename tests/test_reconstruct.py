"""Reconstruction pieces that need no renders: silhouettes, turntable pairing, the real Middlebury rings."""

import numpy as np

from core.reconstruct import silhouette, turntable_pairs


def disc_photo(centre, radius, figure_rgb, backdrop_rgb, size=(240, 320), supersample=4):
    """An anti-aliased disc (the exact area is pi r^2) as an 8-bit photo."""
    h, w = size
    ys, xs = np.mgrid[0:h * supersample, 0:w * supersample]
    inside = np.hypot((xs + 0.5) / supersample - centre[0], (ys + 0.5) / supersample - centre[1]) < radius
    coverage = inside.reshape(h, supersample, w, supersample).mean(axis=(1, 3))[..., None]
    return np.rint(255 * (coverage * figure_rgb + (1 - coverage) * np.asarray(backdrop_rgb))).astype(np.uint8)


def test_silhouettes_keep_the_outline_even_when_the_figure_is_close_to_the_backdrop():
    for figure in ((0.95, 0.88, 0.67), (0.55, 0.2, 0.1)):  # cream on grey is barely above the threshold
        photo = disc_photo((150.3, 110.7), 62.4, np.array(figure), (0.81, 0.84, 0.86))
        mask = silhouette(photo, 0.12)
        area = np.pi * 62.4 ** 2
        assert abs(mask.sum() - area) < 0.005 * area


def test_silhouettes_fill_holes_and_drop_specks():
    photo = disc_photo((150, 110), 60, np.array((0.6, 0.3, 0.1)), (0.1, 0.4, 0.1))
    photo[100:110, 140:150] = photo[5, 5]        # a patch of backdrop colour inside the figure
    photo[20:22, 300:302] = (200, 50, 50)        # dust on the backdrop
    mask = silhouette(photo, 0.12)
    assert mask[105, 145] and not mask[21, 301]


def test_turntable_pairs_wrap_around_and_link_the_rings():
    pairs = set(turntable_pairs(36, 18))
    assert (0, 17) in pairs and (0, 1) in pairs and (18, 35) in pairs  # the ring closes on itself
    assert (0, 18) in pairs and (17, 35) in pairs                      # the two heights are matched
    assert (0, 9) not in pairs and len(pairs) < 36 * 35 // 2 // 3  # exhaustive: 630
