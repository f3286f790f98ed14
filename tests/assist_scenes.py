"""Small constructed photos for the assist tests: objects of the shape table, placed by
hand where the test says, painted in flat colours on a speckled floor, with the depth
image a top-view camera would measure (each object's top, the floor 600 mm away).

The truth is each object's projected silhouette; which of them the assist should
recover, and how well, is up to each test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.assist.camera import Intrinsics, Placement, silhouette
from cepb_annotate.core.model import Outline
from cepb_annotate.core.outlines import geometry_to_outline
from cepb_annotate.core.shape_table import load_shape_table

WIDTH, HEIGHT = 320, 240
CAMERA = Intrinsics(227.5, 227.5, 160.0, 120.0)
"""The D435's colour camera at a quarter of 1280 x 720's width (a 4:3 crop)."""
FLOOR_MM = 600.0


@dataclass(frozen=True)
class Placed:
    catalog_id: int
    pose: str
    centre: tuple[float, float]
    """Photo pixels."""
    angle_deg: float
    base_mm: float
    colour: tuple[int, int, int]
    squash: tuple[float, float] = (1.0, 1.0)
    tilt: tuple[float, ...] | None = None
    """Resting on a floor tilted this way (:attr:`Placement.tilt`); None: facing the camera."""

    @property
    def placement(self) -> Placement:
        pose = load_shape_table().shape(self.catalog_id).pose(self.pose)
        return Placement(pose, self.centre, math.radians(self.angle_deg), self.base_mm, self.squash, self.tilt)

    @property
    def geometry(self) -> BaseGeometry:
        return silhouette(CAMERA, self.placement).intersection(shapely.box(0, 0, WIDTH, HEIGHT))

    @property
    def outline(self) -> Outline:
        return geometry_to_outline(self.geometry, digits=3)

    @property
    def top_mm(self) -> float:
        return self.base_mm - self.placement.pose.height


def fill(img: np.ndarray, geom: BaseGeometry, value: object) -> None:
    for poly in shapely.get_parts(geom):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        pts = np.round((np.asarray(poly.exterior.coords) - 0.5) * 16).astype(np.int32)
        cv2.fillPoly(img, [pts], value, lineType=cv2.LINE_8, shift=4)  # type: ignore[call-overload]


def render(objects: list[Placed], *, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(photo, depth in mm): objects painted back to front, the first listed on top."""
    rng = np.random.default_rng(seed)
    rgb = np.clip(rng.normal(140, 6, (HEIGHT, WIDTH, 3)), 0, 255).astype(np.uint8)
    depth = np.full((HEIGHT, WIDTH), FLOOR_MM, np.float32)
    for obj in reversed(objects):
        mask = np.zeros((HEIGHT, WIDTH), np.uint8)
        fill(mask, obj.geometry, 1)
        sel = mask.astype(bool)
        shade = rng.normal(0, 5, (HEIGHT, WIDTH, 1))
        rgb[sel] = np.clip(np.array(obj.colour, float) + shade[sel], 0, 255).astype(np.uint8)
        depth[sel] = obj.top_mm
    depth += rng.normal(0, 1.5, depth.shape).astype(np.float32)
    return rgb, np.round(depth).astype(np.uint16)


def degrade(rgb: np.ndarray, depth: np.ndarray, *, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A worse camera: uneven light, blur, sensor noise, JPEG at quality 60; noisier depth with holes."""
    rng = np.random.default_rng(seed)
    img = rgb.astype(np.float32) / 255
    xx = np.linspace(0.7, 1.2, WIDTH, dtype=np.float32)[None, :, None]
    img = cv2.GaussianBlur(img * xx, (0, 0), 1.2)
    img += rng.normal(0, 0.03, img.shape).astype(np.float32)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, 60])
    assert ok
    out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    z = depth.astype(np.float32) + rng.normal(0, 3.0, depth.shape).astype(np.float32)
    z[rng.random(depth.shape) < 0.08] = 0
    return out, np.clip(np.round(z), 0, 65535).astype(np.uint16)


def iou(a: BaseGeometry, b: BaseGeometry) -> float:
    union = a.union(b).area
    return a.intersection(b).area / union if union else 0.0


def deepest(geom: BaseGeometry) -> tuple[float, float]:
    """The point of a region farthest from its edge (where a user would click)."""
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    fill(mask, geom, 1)
    d = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(j) + 0.5, float(i) + 0.5
