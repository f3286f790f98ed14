"""The part of the photo the assist works on, resampled to a working scale.

A window is a rectangle of the photo (it may reach past the photo's edges) seen at
``scale`` working pixels per photo pixel. Continuous coordinates map exactly:
``work = (photo - origin) * scale``, with pixel ``i`` spanning ``[i, i + 1)`` in both,
so a polygon projected in photo pixels and filled on the working grid lands where the
resampled photo shows it. Outside the photo the window is empty (:attr:`inside` False).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

_SHIFT = 4  # cv2 fixed-point bits for sub-pixel polygon filling


@dataclass(frozen=True)
class Window:
    x0: float
    y0: float
    width: int
    """Working pixels across."""
    height: int
    scale: float
    """Working pixels per photo pixel (<= 1)."""
    photo_size: tuple[int, int]
    """(width, height) of the full photo."""

    @staticmethod
    def around(cx: float, cy: float, half: float, scale: float, photo_size: tuple[int, int]) -> Window:
        """A square of half-side ``half`` photo pixels centred on (cx, cy)."""
        n = max(8, int(math.ceil(2 * half * scale)))
        return Window(cx - n / scale / 2, cy - n / scale / 2, n, n, scale, photo_size)

    def to_work(self, pts: np.ndarray) -> np.ndarray:
        return (np.asarray(pts, float) - (self.x0, self.y0)) * self.scale

    def to_photo(self, pts: np.ndarray) -> np.ndarray:
        return np.asarray(pts, float) / self.scale + (self.x0, self.y0)

    @cached_property
    def inside(self) -> np.ndarray:
        """(height, width) bool: working pixels whose centre lies in the photo."""
        w, h = self.photo_size
        xs = self.x0 + (np.arange(self.width) + 0.5) / self.scale
        ys = self.y0 + (np.arange(self.height) + 0.5) / self.scale
        return (ys[:, None] >= 0) & (ys[:, None] < h) & (xs[None, :] >= 0) & (xs[None, :] < w)

    def _crop(self) -> tuple[int, int, int, int]:
        w, h = self.photo_size
        pad = int(math.ceil(2 / self.scale)) + 2
        cx0 = max(0, int(math.floor(self.x0)) - pad)
        cy0 = max(0, int(math.floor(self.y0)) - pad)
        cx1 = min(w, int(math.ceil(self.x0 + self.width / self.scale)) + pad)
        cy1 = min(h, int(math.ceil(self.y0 + self.height / self.scale)) + pad)
        return cx0, cy0, max(cx1, cx0 + 1), max(cy1, cy0 + 1)

    def _warp(self, src: np.ndarray, interpolation: int) -> np.ndarray:
        cx0, cy0, _, _ = self._crop()
        inv = 1.0 / self.scale
        m = np.array([[inv, 0.0, self.x0 - cx0 - 0.5 + 0.5 * inv], [0.0, inv, self.y0 - cy0 - 0.5 + 0.5 * inv]])
        return cv2.warpAffine(src, m, (self.width, self.height), flags=interpolation | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def _smoothed(self, src: np.ndarray) -> np.ndarray:
        if self.scale >= 0.8:
            return src
        return cv2.GaussianBlur(src, (0, 0), 0.45 / self.scale)

    def image(self, rgb: np.ndarray) -> np.ndarray:
        """The photo resampled onto the window (uint8, 3 channels; black outside the photo)."""
        cx0, cy0, cx1, cy1 = self._crop()
        crop = self._smoothed(np.ascontiguousarray(rgb[cy0:cy1, cx0:cx1]))
        return self._warp(crop, cv2.INTER_LINEAR)

    def depth(self, depth_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The depth image on the window: (mm as float32, 0 where unknown; bool valid).

        Readings of 0 (none) are left out of the average, so holes at edges shrink
        rather than pull the depth towards the camera."""
        cx0, cy0, cx1, cy1 = self._crop()
        crop = depth_mm[cy0:cy1, cx0:cx1].astype(np.float32)
        valid = (crop > 0).astype(np.float32)
        num = self._warp(self._smoothed(crop * valid), cv2.INTER_LINEAR)
        den = self._warp(self._smoothed(valid), cv2.INTER_LINEAR)
        ok = den > 0.35
        out = np.where(ok, num / np.maximum(den, 1e-6), 0.0).astype(np.float32)
        return out, ok

    def fill(self, polygons: list[np.ndarray], shape: tuple[int, int] | None = None) -> np.ndarray:
        """A bool mask of the window (or of ``shape``) with these work-coordinate polygons filled."""
        out = np.zeros(shape or (self.height, self.width), np.uint8)
        fill_work(out, polygons)
        return out.astype(bool)

    def photo_polygons(self, geom_rings: list[np.ndarray]) -> list[np.ndarray]:
        return [self.to_work(r) for r in geom_rings]


def fill_work(img: np.ndarray, polygons: list[np.ndarray], value: int = 1) -> None:
    """Fill polygons given in continuous working coordinates (pixel centres at i + 0.5)."""
    if not polygons:
        return
    fixed = [np.round((np.asarray(p, float) - 0.5) * (1 << _SHIFT)).astype(np.int32) for p in polygons if len(p) >= 3]
    if fixed:
        cv2.fillPoly(img, fixed, value, lineType=cv2.LINE_8, shift=_SHIFT)
