"""Outlines as pixels: which photo pixels a shapely (Multi)Polygon covers, in numpy alone.

Pixel ``(row, col)`` is inside when its centre ``(col + 0.5, row + 0.5)`` is (even-odd
over all rings, so holes stay open). Unbiased, unlike a boundary-inclusive fill, so pixel
counts estimate areas. A *window* ``(x0, y0, width, height)`` limits the work to the
pixels an object can touch: the mask's pixel ``(r, c)`` is the photo's ``(y0 + r, x0 + c)``.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry.base import BaseGeometry

Window = tuple[int, int, int, int]
"""``(x0, y0, width, height)`` in photo pixels."""


def window_of(geom: BaseGeometry, shape: tuple[int, int], margin: int = 0) -> Window:
    """The pixels of a photo of ``shape`` (height, width) that ``geom``'s box (grown by
    ``margin``) touches; width or height 0 when it lies outside the photo."""
    h, w = shape
    if geom.is_empty:
        return (0, 0, 0, 0)
    minx, miny, maxx, maxy = geom.bounds
    x0 = min(w, max(0, math.floor(minx) - margin))
    y0 = min(h, max(0, math.floor(miny) - margin))
    x1 = min(w, max(0, math.ceil(maxx) + margin))
    y1 = min(h, max(0, math.ceil(maxy) + margin))
    return (x0, y0, max(0, x1 - x0), max(0, y1 - y0))


def union_window(a: Window, b: Window) -> Window:
    if a[2] == 0 or a[3] == 0:
        return b
    if b[2] == 0 or b[3] == 0:
        return a
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0)


def geometry_mask(geom: BaseGeometry, shape: tuple[int, int], window: Window | None = None) -> np.ndarray:
    """The pixels ``geom`` covers: a bool array of ``shape`` (height, width), or of the
    window's size when a window is given.

    >>> from shapely.geometry import box
    >>> int(geometry_mask(box(1, 1, 3, 2), (4, 4)).sum())
    2
    >>> geometry_mask(box(1, 1, 3, 2), (4, 4), (1, 1, 2, 1)).tolist()
    [[True, True]]
    """
    h, w = shape
    c0, r0, ww, wh = window if window is not None else (0, 0, w, h)
    r1, c1 = r0 + wh, c0 + ww
    # Computed in photo coordinates and clipped to the window: a window's mask is the
    # whole photo's mask there, bit for bit.
    starts: list[tuple[np.ndarray, np.ndarray]] = []
    ends: list[tuple[np.ndarray, np.ndarray]] = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        rows_all, xs_all = [], []
        for ring in (poly.exterior, *poly.interiors):
            pts = np.asarray(ring.coords)
            x0, y0, x1, y1 = pts[:-1, 0], pts[:-1, 1], pts[1:, 0], pts[1:, 1]
            lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
            first = np.clip(np.ceil(lo - 0.5), r0, r1).astype(int)
            last = np.clip(np.ceil(hi - 0.5), r0, r1).astype(int)  # rows with lo <= centre < hi
            count = last - first
            keep = count > 0
            if not keep.any():
                continue
            edge = np.repeat(np.nonzero(keep)[0], count[keep])
            offs = np.arange(len(edge)) - np.repeat(np.cumsum(count[keep]) - count[keep], count[keep])
            rows = first[edge] + offs
            t = (rows + 0.5 - y0[edge]) / (y1[edge] - y0[edge])
            rows_all.append(rows)
            xs_all.append(x0[edge] + t * (x1[edge] - x0[edge]))
        if not rows_all:
            continue
        rows, xs = np.concatenate(rows_all), np.concatenate(xs_all)
        order = np.lexsort((xs, rows))
        rows, xs = rows[order], xs[order]
        cols = np.clip(np.ceil(xs - 0.5), c0, c1).astype(int) - c0
        # Consecutive crossings on a row pair up (even-odd): fill [start, end).
        starts.append((rows[0::2] - r0, cols[0::2]))
        ends.append((rows[1::2] - r0, cols[1::2]))
    # A running count along each row of the spans open there; every span ends on its own
    # row (in the extra last column at the latest), so one running sum over the rows laid
    # end to end restarts at 0 on each row. At most one span per crossing pair is open,
    # so a small integer type holds the count when there are few.
    spans = sum(len(r) for r, _ in starts)
    diff = np.zeros((max(r1 - r0, 0), max(c1 - c0, 0) + 1), np.int8 if spans < 127 else np.int32)
    for (rs, cs), (re, ce) in zip(starts, ends):
        np.add.at(diff, (rs, cs), 1)
        np.add.at(diff, (re, ce), -1)
    return np.cumsum(diff.ravel(), dtype=diff.dtype).reshape(diff.shape)[:, : max(c1 - c0, 0)] > 0
