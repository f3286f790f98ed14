"""Depth images: a 16-bit single-channel PNG (or TIFF) of millimetres along the optical
axis, aligned to the photo, 0 where the sensor has no reading (the RealSense D435's
format, and what ``cepb-annotate synth`` writes).

>>> import cv2, numpy as np
>>> ok, buf = cv2.imencode(".png", np.full((2, 3), 600, np.uint16))
>>> read_depth(buf.tobytes()).shape
(2, 3)
"""

from __future__ import annotations

import cv2
import numpy as np

from cepb_annotate.core.errors import FormatError
from cepb_annotate.formats.images import MAX_PIXELS


def read_depth(data: bytes, *, name: str = "depth image", max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """The depth image as an (H, W) uint16 array of mm; :class:`FormatError` when it is no
    16-bit single-channel image."""
    if len(data) < 8 or not (data.startswith(b"\x89PNG") or data[:4] in (b"II*\x00", b"MM\x00*")):
        raise FormatError(name, "", "a depth image is a 16-bit PNG or TIFF of millimetres")
    if data.startswith(b"\x89PNG") and len(data) >= 24:
        w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        if w * h > max_pixels:  # checked before decoding: a small file can claim a huge image
            raise FormatError(name, "", f"the depth image has {w * h:,} pixels, more than the limit of {max_pixels:,}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FormatError(name, "", "the depth image could not be decoded")
    if img.shape[0] * img.shape[1] > max_pixels:
        raise FormatError(name, "", f"the depth image has {img.shape[0] * img.shape[1]:,} pixels, more than the limit of {max_pixels:,}")
    if img.ndim != 2:
        raise FormatError(name, "", f"a depth image has one channel, this one has {img.shape[2]}")
    if img.dtype != np.uint16:
        raise FormatError(name, "", f"a depth image has 16 bits per pixel (mm), this one is {img.dtype}")
    return img
