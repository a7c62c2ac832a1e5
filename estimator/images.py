"""Images are bounded before they are decoded: the size comes from the file's header (Pillow's lazy
``Image.open`` reads only that), and an image above the limit is refused naming the file, so that
decoding memory stays proportional to the limit (a 20,000 × 20,000 PNG is 2.3 MB on disk and 1.2 GB
decoded; ``cv2.imread`` decodes everything first)."""
from __future__ import annotations

import struct
import warnings
from pathlib import Path

from PIL import Image

from warehouse.errors import UserError

MAX_SIDE = 16384            # pixels per image side
MAX_PIXELS = 4096 * 4096    # width × height: every map of a run is H×W float32


def image_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` from ``path``'s header, or a :class:`UserError` naming the file when it is not a
    readable image or is larger than ``MAX_SIDE`` a side or ``MAX_PIXELS`` in all."""
    limit = f"the limit of {MAX_SIDE:,} px a side and {MAX_PIXELS:,} pixels in all"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as img:        # the header only: nothing is decoded here
                width, height = img.size
    except Image.DecompressionBombError:          # past Pillow's own limit: PNG says its size in a fixed place
        width, height = _png_size(path) or (None, None)
        if width is None:
            raise UserError(f"Image {path} has far more pixels than {limit}.") from None
    except (OSError, SyntaxError, ValueError):
        raise UserError(f"{path} is not a readable image.") from None
    if max(width, height) > MAX_SIDE or width * height > MAX_PIXELS:
        raise UserError(f"Image {path} is {width:,} x {height:,} pixels, above {limit}.")
    return width, height


def _png_size(path: Path) -> tuple[int, int] | None:
    """A PNG's ``(width, height)`` from its IHDR chunk (bytes 16–24), None for anything else."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", head[16:24])
