"""A printable turntable mat: a pattern rich in features that gives feature matching something to
hold on to under a plain clay figure.

Plasticine of one colour gives SIFT almost nothing, so Free mode solves no camera and Turntable
mode has to fit its rings to the silhouettes. With the figure standing on this mat, the mat turns
with it and every photo sees hundreds of distinct features around its feet. The mat lies on the
ground plane, so the reconstruction takes it away with the ground (``reconstruct.ground_pixels``).

The pattern is blobs at several scales (so it matches at any distance and zoom), in colours and
shapes that never repeat (so no two places on it look alike), with hard edges (corners and blobs for
the detector), cut to a disc with a white margin to place on the turntable.
"""

import numpy as np

from .errors import EStopError

PALETTE = np.array([(0.05, 0.05, 0.05), (0.85, 0.15, 0.1), (0.1, 0.3, 0.8), (0.95, 0.8, 0.1),
                    (0.1, 0.6, 0.3), (0.95, 0.95, 0.95), (0.55, 0.2, 0.6)])


def turntable_mat(size=2400, seed=0):
    """The mat as an RGB uint8 image (size, size, 3): the pattern inside a disc of 0.96 of the
    image's width, white outside it. At 300 dpi the default prints 20 cm wide."""
    if not 64 <= size <= 12000:
        raise EStopError(f"A turntable mat of {size} pixels cannot be printed usefully: give 64 to 12000 pixels.")
    rng = np.random.default_rng(seed)
    # band-passed noise, one field per colour, summed over four octaves: at each pixel the colour
    # whose field is highest wins, so regions of every size meet at sharp, irregular borders. The
    # fields are drawn at up to 1200 pixels and their winner enlarged: finer than a print shows
    factor = -(-size // 1200)
    n = -(-size // factor)
    f2 = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.rfftfreq(n)[None, :] ** 2
    # each octave a Gaussian blur of white noise, scaled to unit spread (2 sqrt(pi) sigma), then
    # weighted down by 1.6 per octave
    sigmas = n / 40 / 2.0 ** np.arange(4)
    transfer = sum(2 * np.sqrt(np.pi) * s * np.exp(-2 * (np.pi * s) ** 2 * f2) / 1.6 ** o for o, s in enumerate(sigmas))
    fields = [np.fft.irfft2(np.fft.rfft2(rng.standard_normal((n, n))) * transfer, s=(n, n)) for _ in PALETTE]
    winner = np.argmax(fields, axis=0).repeat(factor, axis=0).repeat(factor, axis=1)[:size, :size]
    image = PALETTE[winner]
    y, x = np.mgrid[0:size, 0:size]
    outside = np.hypot(x + 0.5 - size / 2, y + 0.5 - size / 2) > 0.48 * size
    image[outside] = 1.0
    return np.rint(255 * image).astype(np.uint8)
