"""The camera: pinhole intrinsics, and the projected silhouettes of an object's poses.

The default camera is the RealSense D435's colour camera at 1280 x 720 (fx = fy = 910 px,
principal point at the photo's centre), the camera of the benchmark's set-up; for a
photo of another size the same field of view is assumed (the intrinsics scale with the
width). A depth image is in millimetres along the optical axis, aligned to the photo.

A pose's silhouette is projected as the camera sees it: the object's footprint centre
at pixel ``centre`` on its base plane, which lies ``base_mm`` from the camera, turned by
``angle`` about the vertical, optionally foreshortened along one of its own axes (an
object resting tilted on another), on a base plane facing the camera or tilted like
the box's floor (:attr:`Placement.tilt`); every layer of every part goes through the pinhole
and each part's silhouette is the convex hull of its projected layers (the shape
table's model, :mod:`cepb_annotate.core.shape_table`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.shape_table import Pose

D435_WIDTH = 1280
D435_FOCAL_PX = 910.0
"""The D435 colour camera's focal length in pixels at 1280 x 720 (a 70 degree field of view)."""


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: focal lengths and principal point, photo pixels (pixel ``i``
    spans ``[i, i + 1)``, so the centre of a 1280-wide photo is at x = 640)."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise CepbError(f"intrinsics must be finite numbers, got {values}")
        if self.fx <= 0 or self.fy <= 0:
            raise CepbError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")


def default_intrinsics(width: int, height: int) -> Intrinsics:
    """The D435 colour camera, scaled to a photo of this size."""
    f = D435_FOCAL_PX * width / D435_WIDTH
    return Intrinsics(f, f, width / 2, height / 2)


def parse_intrinsics(text: str) -> Intrinsics:
    """``FX,FY,CX,CY`` (pixels); :class:`CepbError` saying what is wrong."""
    parts = text.split(",")
    if len(parts) != 4:
        raise CepbError(f"intrinsics are FX,FY,CX,CY (four numbers), got {text!r}")
    try:
        fx, fy, cx, cy = (float(p) for p in parts)
    except ValueError:
        raise CepbError(f"intrinsics are FX,FY,CX,CY (four numbers), got {text!r}") from None
    return Intrinsics(fx, fy, cx, cy)


@dataclass(frozen=True)
class Placement:
    """Where an object in one pose is, as the camera sees it."""

    pose: Pose
    centre: tuple[float, float]
    """Photo pixel of the object frame's origin (its footprint's centre) on its base plane."""
    angle: float
    """Turn about the vertical, radians (from the photo's x axis towards its y axis, which points down)."""
    base_mm: float
    """Distance from the camera to the object's base plane along the optical axis."""
    squash: tuple[float, float] = (1.0, 1.0)
    """Foreshortening along the object's own x and y (1 = lying flat)."""
    tilt: tuple[float, ...] | None = None
    """The surface the object rests on, when it does not face the camera: the rotation
    (row major, 3 x 3) from that surface's frame (x, y in it, z up) to the camera's; the
    base plane then passes through the footprint centre's point at ``base_mm`` with that
    tilt (the box's floor marked by its corners, :mod:`~cepb_annotate.assist.floor`).
    None: the surface faces the camera."""


def part_pixels(camera: Intrinsics, placement: Placement) -> list[np.ndarray]:
    """Per part of the pose: its layers' points projected to photo pixels, shape (n, 2)."""
    out = []
    for part in placement.pose.parts:
        pts = part.solid_points.reshape(-1, 3)
        out.append(_project(camera, placement, pts[:, :2] * placement.squash, pts[:, 2]))
    return out


def _project(camera: Intrinsics, placement: Placement, local: np.ndarray, z: np.ndarray | float) -> np.ndarray:
    """Points of the object's frame (``local`` x, y on its base, ``z`` up) to photo pixels."""
    c, s = math.cos(placement.angle), math.sin(placement.angle)
    u0, v0 = placement.centre
    zb = placement.base_mm
    # The footprint centre on the base plane, in camera mm.
    x0 = (u0 - camera.cx) * zb / camera.fx
    y0 = (v0 - camera.cy) * zb / camera.fy
    lx = local[:, 0] * c - local[:, 1] * s
    ly = local[:, 0] * s + local[:, 1] * c
    up = z if isinstance(z, np.ndarray) and z.dtype == np.float64 and z.shape == lx.shape else np.broadcast_to(np.asarray(z, float), lx.shape)
    if placement.tilt is None:
        x, y, depth = x0 + lx, y0 + ly, zb - up
    else:
        r = np.asarray(placement.tilt, float).reshape(3, 3)
        cam = np.array([x0, y0, zb])[:, None] + r @ np.vstack((lx, ly, up))
        x, y, depth = cam[0], cam[1], cam[2]
    depth = np.maximum(depth, 1.0)
    out = np.empty((lx.shape[0], 2))
    out[:, 0] = camera.cx + camera.fx * x / depth
    out[:, 1] = camera.cy + camera.fy * y / depth
    return out


def silhouette(camera: Intrinsics, placement: Placement) -> BaseGeometry:
    """The projected silhouette (photo pixels): the union of the parts' hulls minus the
    pose's through-holes where they show through."""
    hulls = [shapely.MultiPoint(p).convex_hull for p in part_pixels(camera, placement)]
    geom = shapely.union_all(hulls)
    pose = placement.pose
    if pose.holes:
        for hole in pose.holes:
            ring = np.asarray(hole, float) * placement.squash
            low = _project(camera, placement, ring, 0.0)
            high = _project(camera, placement, ring, pose.height)
            geom = geom.difference(shapely.Polygon(low).intersection(shapely.Polygon(high)))
    return geom
