"""A key pose's photos: which files, whether they can be used together, and reading them."""

import os
import re
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from .dependencies import require
from .errors import EStopError, listed

PHOTO_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
MIN_PHOTOS = 3


def srgb_to_linear(srgb, dtype=np.float64):
    """sRGB-encoded values (0..1, as photos and image files hold them) to linear light, in which
    colours mix."""
    c = np.clip(np.asarray(srgb, dtype=dtype), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear, dtype=np.float64):
    c = np.clip(np.asarray(linear, dtype=dtype), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def _natural_key(name):
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def photo_files(folder_or_files):
    """The photos of a folder (or a list of files), in natural order (view2 before view10)."""
    if isinstance(folder_or_files, (str, os.PathLike)):
        folder = os.fspath(folder_or_files)
        if not os.path.isdir(folder):
            raise EStopError(f"The photo folder '{folder}' does not exist: choose the folder with the key pose's photos.")
        paths = [os.path.join(folder, name) for name in os.listdir(folder)
                 if name.lower().endswith(PHOTO_EXTENSIONS) and not name.startswith(".")]
        if not paths:
            raise EStopError(f"'{folder}' holds no photos ({', '.join(PHOTO_EXTENSIONS)}): "
                             "choose the folder the camera wrote to.")
    else:
        paths = [os.fspath(p) for p in folder_or_files]
    return sorted(paths, key=lambda p: _natural_key(os.path.basename(p)))


def read_photo(path):
    """RGB uint8 (H, W, 3), or None when the file is not a readable image."""
    pycolmap = require("pycolmap", "Reading photos")

    if not os.path.isfile(path):
        return None
    bitmap = pycolmap.Bitmap.read(str(path), True)
    if bitmap is None or bitmap.is_empty:
        return None
    return np.asarray(bitmap.to_array(), dtype=np.uint8).reshape(bitmap.height, bitmap.width, 3)


@dataclass(frozen=True)
class PhotoSet:
    paths: list
    width: int
    height: int
    focal_px: float | None  # from EXIF when every photo has it, in pixels


def check_photos(paths, minimum=MIN_PHOTOS):
    """The photos as one usable set, or an EStopError naming the files that are not."""
    pycolmap = require("pycolmap", "Reading photos")

    if len(paths) < minimum:
        raise EStopError(f"{len(paths)} photo{'s' if len(paths) != 1 else ''} of this key pose: "
                         f"a reconstruction needs at least {minimum}, better 20-40 all around the figure.")
    sizes, unreadable, damaged, focals = {}, [], [], []
    for path in paths:
        bitmap = pycolmap.Bitmap.read(str(path), False) if os.path.isfile(path) else None
        if bitmap is None or bitmap.is_empty:
            unreadable.append(os.path.basename(path))
            continue
        if not image_is_complete(path):
            damaged.append(os.path.basename(path))
        sizes.setdefault((bitmap.width, bitmap.height), []).append(os.path.basename(path))
        focal = bitmap.exif_focal_length
        focals.append(focal() if callable(focal) else focal)
    if unreadable:
        raise EStopError(f"Not readable as images: {listed(unreadable)}. Remove them from the photo folder.")
    if damaged:
        raise EStopError(f"Damaged or cut-off image files: {listed(damaged)} (they would read as partly black). "
                         "Copy them from the camera again, or remove them.")
    if len(sizes) > 1:
        common = max(sizes, key=lambda size: len(sizes[size]))
        odd = [name for size, names in sizes.items() if size != common for name in names]
        raise EStopError(f"Photos of another size than {common[0]}x{common[1]}: {listed(odd)}. "
                         "Use photos from one camera setting (same size and zoom).")
    (width, height), = sizes
    focal_px = _exif_focal_px(focals, width, height)
    return PhotoSet(list(paths), width, height, focal_px)


def image_is_complete(path):
    """False when a PNG or JPEG file is cut off or corrupt (decoders fill the missing part with black)."""
    with open(path, "rb") as f:
        data = f.read()
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return _png_is_complete(data)
    if data.startswith(b"\xff\xd8"):
        return data.rfind(b"\xff\xd9") > data.find(b"\xff\xda") > 0  # the end marker after the scan data
    return True  # other formats: trust the decoder


def _png_is_complete(data):
    offset, pixels = 8, []
    while offset + 12 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, offset)
        if offset + 12 + length > len(data):
            return False  # cut off inside this chunk or its checksum
        chunk = data[offset + 8:offset + 8 + length]
        if zlib.crc32(kind + chunk) != struct.unpack_from(">I", data, offset + 8 + length)[0]:
            return False
        if kind == b"IDAT":
            pixels.append(chunk)
        if kind == b"IEND":
            try:
                decoder = zlib.decompressobj()
                decoder.decompress(b"".join(pixels))
                return decoder.eof
            except zlib.error:
                return False
        offset += 12 + length
    return False


def _exif_focal_px(focals, width, height):
    """COLMAP reads EXIF focal lengths as pixels (None, or a value, per photo); one for the set or None."""
    values = [f for f in focals if isinstance(f, (int, float)) and f > 0]
    if len(values) != len(focals) or not values:
        return None
    return float(np.median(values))
