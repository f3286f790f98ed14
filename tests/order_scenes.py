"""Constructed pictures with a known depth order, for the order tests: outlines of
rectangles, textured colours painted back to front, a depth image with holes."""

from __future__ import annotations

import numpy as np

from cepb_annotate.core.model import Instance
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.core.raster import geometry_mask

H, W = 120, 160


def rect(x0: float, y0: float, x1: float, y1: float) -> tuple:
    return ((((x0, y0), (x1, y0), (x1, y1), (x0, y1)),),)


def inst(uid: str, box: tuple[float, float, float, float], depth: int = 1, catalog_id: int | None = None) -> Instance:
    return Instance(uid, f"object {uid}", rect(*box), depth=depth, catalog_id=catalog_id)


def mask(box: tuple[float, float, float, float]) -> np.ndarray:
    return geometry_mask(outline_to_geometry(rect(*box)), (H, W))


def texture(colour: tuple[int, int, int], seed: int, amount: float = 18.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(np.array(colour, float) + rng.normal(0, amount, (H, W, 1)), 0, 255)


A = (20.0, 20.0, 90.0, 80.0)
B = (60.0, 40.0, 140.0, 100.0)


def two_objects(front: str, *, photo: bool = True, depth: bool = True) -> tuple[list[Instance], np.ndarray | None,
                                                                                 np.ndarray | None]:
    """A red textured object and a blue one overlapping; ``front`` is painted over the other."""
    order = ("b", "a") if front == "a" else ("a", "b")  # back first
    boxes = {"a": A, "b": B}
    rgb = np.full((H, W, 3), 128.0)
    dep = np.full((H, W), 1000.0)
    looks = {"a": texture((200, 40, 40), 1), "b": texture((40, 60, 200), 2)}
    heights = {"a": 40.0, "b": 40.0}
    base = 0.0
    for uid in order:
        m = mask(boxes[uid])
        rgb[m] = looks[uid][m]
        # each object lies on what is under it: the front one higher
        base += heights[uid]
        dep[m] = 1000.0 - base
    dep[::7, ::5] = 0  # D435-style holes
    return ([inst("a", A), inst("b", B)], rgb.astype(np.uint8) if photo else None, dep if depth else None)
