"""Outlines as pixels: which photo pixels a shapely (Multi)Polygon covers, in numpy alone.

Pixel ``(row, col)`` is inside when its centre ``(col + 0.5, row + 0.5)`` is (even-odd
over all rings, so holes stay open). Unbiased, unlike a boundary-inclusive fill, so pixel
counts estimate areas. A *window* ``(x0, y0, width, height)`` limits the work to the
pixels an object can touch: the mask's pixel ``(r, c)`` is the photo's ``(y0 + r, x0 + c)``.
"""

from __future__ import annotations

import math
from typing import Sequence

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
    return geometry_masks((geom,), (window if window is not None else (0, 0, w, h),))[0]


def geometry_masks(geoms: Sequence[BaseGeometry], windows: Sequence[Window]) -> list[np.ndarray]:
    """:func:`geometry_mask` of several geometries, each in its own window of the same
    photo: the same masks, bit for bit, computed in one pass (a scene's silhouettes
    cost one call's overhead, not one per object).

    >>> from shapely.geometry import box
    >>> [m.tolist() for m in geometry_masks([box(1, 1, 3, 2), box(0, 0, 1, 1)], [(1, 1, 2, 1), (0, 0, 2, 1)])]
    [[[True, True]], [[True, False]]]
    """
    # Computed in photo coordinates and clipped to each window: a window's mask is the
    # whole photo's mask there, bit for bit. Every ring's edges are listed with their
    # geometry and their polygon: crossings pair up within their polygon.
    segments: list[np.ndarray] = []
    ring_geom: list[int] = []
    ring_poly: list[int] = []
    polygons = 0
    for k, geom in enumerate(geoms):
        for poly in getattr(geom, "geoms", [geom]):
            if poly.is_empty or poly.geom_type != "Polygon":
                continue
            for ring in (poly.exterior, *poly.interiors):
                pts = np.asarray(ring.coords)[:, :2]
                segments.append(np.concatenate((pts[:-1], pts[1:]), axis=1))
                ring_geom.append(k)
                ring_poly.append(polygons)
            polygons += 1
    win = np.asarray(windows, dtype=np.int64).reshape(-1, 4)
    c0, r0 = win[:, 0], win[:, 1]
    width, height = np.maximum(win[:, 2], 0), np.maximum(win[:, 3], 0)
    c1, r1 = c0 + width, r0 + height
    # The windows' rows laid end to end in one flat buffer; a span [start, end) of a row
    # is a range of it (an end at the row's last column + 1 is the next row's start).
    start = np.concatenate(([0], np.cumsum(height * width)))
    starts = ends = np.zeros(0, np.int64)
    if segments:
        lengths = [len(s) for s in segments]
        seg = np.concatenate(segments)
        geom_of = np.repeat(np.asarray(ring_geom), lengths)
        poly_of = np.repeat(np.asarray(ring_poly), lengths)
        x0, y0, x1, y1 = seg[:, 0], seg[:, 1], seg[:, 2], seg[:, 3]
        lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
        first = np.clip(np.ceil(lo - 0.5), r0[geom_of], r1[geom_of]).astype(np.int64)
        last = np.clip(np.ceil(hi - 0.5), r0[geom_of], r1[geom_of]).astype(np.int64)  # rows with lo <= centre < hi
        count = last - first
        keep = count > 0
        edge = np.repeat(np.nonzero(keep)[0], count[keep])
        offs = np.arange(len(edge)) - np.repeat(np.cumsum(count[keep]) - count[keep], count[keep])
        rows = first[edge] + offs
        t = (rows + 0.5 - y0[edge]) / (y1[edge] - y0[edge])
        xs = x0[edge] + t * (x1[edge] - x0[edge])
        order = np.lexsort((xs, rows, poly_of[edge]))
        rows, xs, owner = rows[order], xs[order], geom_of[edge][order]
        cols = np.clip(np.ceil(xs - 0.5), c0[owner], c1[owner]).astype(np.int64) - c0[owner]
        # Consecutive crossings on a row of a polygon pair up (even-odd): [start, end).
        at = start[owner] + (rows - r0[owner]) * width[owner] + cols
        starts, ends = at[0::2], at[1::2]
        full = ends > starts
        starts, ends = starts[full], ends[full]
    # A pixel is in when a span covers it (the spans of a geometry's polygons may
    # overlap): merge the spans, then lay the runs out.
    order = np.argsort(starts, kind="stable")
    starts, ends = starts[order], ends[order]
    reach = np.maximum.accumulate(ends) if len(ends) else ends
    new = np.ones(len(starts), bool)
    new[1:] = starts[1:] > reach[:-1]
    closing = np.append(new[1:], True)[:len(new)]
    bounds = np.column_stack((starts[new], reach[closing])).ravel()
    runs = np.diff(np.concatenate(([0], bounds, [start[-1]])))
    flat = np.repeat(np.resize(np.array([False, True]), len(runs)), runs)
    return [flat[start[k]:start[k + 1]].reshape(int(height[k]), int(width[k])) for k in range(len(win))]
