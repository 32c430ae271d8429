"""A key pose's photo set: EXIF focal lengths and the checks that name the files at fault."""

import struct

import numpy as np
import pytest

from core.errors import EStopError
from core.photos import check_photos


def write_jpeg(path, focal_35mm=None, size=(48, 64)):
    """A JPEG, with an EXIF block holding only FocalLengthIn35mmFilm when ``focal_35mm`` is given."""
    import pycolmap

    image = (np.random.default_rng(0).random((*size, 3)) * 255).astype(np.uint8)
    pycolmap.Bitmap.from_array(image).write(str(path))
    if focal_35mm is None:
        return
    data = path.read_bytes()

    def ifd(tag, kind, value):
        return struct.pack("<HHHI", 1, tag, kind, 1) + value + struct.pack("<I", 0)

    # TIFF header, IFD0 at 8 pointing to the Exif IFD at 26 (8 + 2 + 12 + 4)
    tiff = b"II*\x00" + struct.pack("<I", 8) + ifd(0x8769, 4, struct.pack("<I", 26)) \
        + ifd(0xA405, 3, struct.pack("<HH", focal_35mm, 0))
    app1 = b"Exif\x00\x00" + tiff
    path.write_bytes(data[:2] + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + data[2:])


def test_the_exif_focal_length_is_taken_when_every_photo_has_it(tmp_path):
    paths = [tmp_path / f"view{i}.jpg" for i in range(3)]
    for path in paths:
        write_jpeg(path, focal_35mm=50)
    photos = check_photos(paths)
    # a 35 mm equivalent focal length relates the diagonals: 36x24 mm film, 64x48 px photo
    assert photos.focal_px == pytest.approx(50 * np.hypot(64, 48) / np.hypot(36, 24), rel=1e-3)
    assert (photos.width, photos.height) == (64, 48)

    write_jpeg(paths[1])  # one photo without EXIF: no focal length for the set, the solver finds it
    assert check_photos(paths).focal_px is None


def test_too_few_or_unreadable_photos_are_named(tmp_path):
    write_jpeg(tmp_path / "a.jpg")
    with pytest.raises(EStopError, match="1 photo of this key pose"):
        check_photos([tmp_path / "a.jpg"])
    (tmp_path / "notes.jpg").write_text("shot list")
    with pytest.raises(EStopError, match="Not readable as images: notes.jpg"):
        check_photos([tmp_path / "a.jpg", tmp_path / "notes.jpg", tmp_path / "missing.jpg"])
