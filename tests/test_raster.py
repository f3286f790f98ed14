"""The pixel-centre rasteriser (cepb_annotate.core.raster): masks against shapely's own
point-in-polygon test at every pixel centre, and several geometries rasterised in one
pass against one at a time."""

from __future__ import annotations

import doctest

import numpy as np
import shapely

import cepb_annotate.core.raster as raster
from cepb_annotate.core.raster import geometry_mask, geometry_masks, window_of

SHAPE = (60, 80)


def _shapes() -> list:
    rng = np.random.default_rng(7)
    out = [shapely.Polygon(), shapely.box(10.3, 3.2, 30.7, 9.9), shapely.box(-5, -5, 100, 100)]
    for _ in range(25):
        pts = rng.uniform(-10, 90, (9, 2)) * [1.0, 0.7]
        hull = shapely.convex_hull(shapely.multipoints(pts))
        hole = shapely.Point(pts.mean(axis=0)).buffer(rng.uniform(1, 12))
        other = shapely.box(*(rng.uniform(0, 50, 2) + 0.01), *(rng.uniform(0, 50, 2) + 15.01))
        out.append(hull.difference(hole).union(other))
        # two polygons that overlap (a MultiPolygon's parts may, after a clip)
        out.append(shapely.MultiPolygon([hull, other]) if hull.geom_type == "Polygon" else hull)
    return out


def _reference(geom, shape: tuple[int, int]) -> np.ndarray:
    """Inside when shapely says the pixel centre is, parts counted even-odd and joined."""
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    x, y = cols.ravel() + 0.5, rows.ravel() + 0.5
    inside = np.zeros(x.shape, bool)
    for poly in getattr(geom, "geoms", [geom]):
        if not poly.is_empty:
            inside |= shapely.contains_xy(poly, x, y)
    return inside.reshape(shape)


def test_a_mask_holds_the_pixels_whose_centres_are_inside():
    for geom in _shapes():
        assert np.array_equal(geometry_mask(geom, SHAPE), _reference(geom, SHAPE))


def test_several_geometries_in_one_pass_are_the_masks_of_each_alone():
    geoms = _shapes()
    windows = [window_of(g, SHAPE) for g in geoms]
    windows[5] = (3, 2, 0, 10)  # an empty window
    windows[6] = (70, 50, 10, 10)  # a window at the photo's corner
    for geom, window, mask in zip(geoms, windows, geometry_masks(geoms, windows)):
        alone = geometry_mask(geom, SHAPE, window)
        assert mask.shape == (window[3], window[2]) and np.array_equal(mask, alone)
        x0, y0, w, h = window
        assert np.array_equal(alone, geometry_mask(geom, SHAPE)[y0:y0 + h, x0:x0 + w])


def test_doctests():
    assert doctest.testmod(raster).failed == 0
